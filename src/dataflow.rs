//! Run a dataflow YAML with the dora CLI: rewrite it for a temporary output, run
//! it without its `build:` lines, and hand back its log.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use eyre::{Context, bail, eyre};
use serde_yaml::{Mapping, Value};

/// The repository root (where `dataflow.yml` lives).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The dora CLI: `$DORA`, the project's venv, or `dora` on PATH.
pub fn dora() -> PathBuf {
    if let Ok(p) = std::env::var("DORA") {
        return PathBuf::from(p);
    }
    let venv = root().join(".venv/bin/dora");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("dora")
    }
}

/// Error unless the node binaries exist (`dora run` here skips `build:` lines,
/// so that a run from inside `cargo test` does not wait on cargo's lock).
pub fn require_binaries(names: &[&str]) -> eyre::Result<()> {
    for n in names {
        let p = root().join("target/release").join(n);
        if !p.exists() {
            bail!(
                "{} is missing: run `cargo build --release --workspace` first",
                p.display()
            );
        }
    }
    Ok(())
}

/// Load `dataflow` (relative to the repo root), drop `build:` lines, make node
/// paths absolute, and apply `edit` to each node (id, node mapping).
pub fn rewrite(dataflow: &str, mut edit: impl FnMut(&str, &mut Mapping)) -> eyre::Result<Value> {
    let path = root().join(dataflow);
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_else(root);
    let text =
        std::fs::read_to_string(&path).wrap_err_with(|| format!("reading {}", path.display()))?;
    let mut doc: Value =
        serde_yaml::from_str(&text).wrap_err_with(|| format!("parsing {}", path.display()))?;
    let nodes = doc
        .get_mut("nodes")
        .and_then(Value::as_sequence_mut)
        .ok_or_else(|| eyre!("{}: no `nodes:` list", path.display()))?;
    for node in nodes {
        let Some(map) = node.as_mapping_mut() else {
            continue;
        };
        map.remove("build");
        if let Some(Value::String(p)) = map.get_mut("path")
            && !p.starts_with('/')
        {
            *p = dir.join(&*p).to_string_lossy().into_owned();
        }
        let id = map
            .get("id")
            .and_then(Value::as_str)
            .unwrap_or_default()
            .to_string();
        edit(&id, map);
    }
    Ok(doc)
}

/// Replace `from` by `to` in a node's `args` string.
pub fn replace_arg(map: &mut Mapping, from: &str, to: &str) {
    if let Some(Value::String(args)) = map.get_mut("args") {
        *args = args.replace(from, to);
    }
}

/// A line above a progress bar, or on stderr when the bar is hidden (output
/// to a file or pipe, as in a background run): the log keeps it either way.
pub fn say(bar: &indicatif::ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// Append `extra` to a node's `args` string.
pub fn append_args(map: &mut Mapping, extra: &str) {
    let args = map
        .entry(Value::from("args"))
        .or_insert_with(|| Value::from(""));
    if let Value::String(args) = args {
        args.push(' ');
        args.push_str(extra);
    }
}

/// Point the `policy` node of `dataflow.yml` at the repository's checkpoint and
/// encoders from any working directory, and its offline-error report at `report`.
pub fn point_policy(map: &mut Mapping, report: &Path) {
    let root = root();
    replace_arg(
        map,
        "recordings/",
        &format!("{}/recordings/", root.display()),
    );
    replace_arg(
        map,
        "--models models",
        &format!("--models {}/models", root.display()),
    );
    replace_arg(map, "out/policy.json", &report.to_string_lossy());
}

/// Remove node `id` from a rewritten dataflow, and every input fed by it.
pub fn without_node(doc: &mut Value, id: &str) {
    let prefix = format!("{id}/");
    if let Some(Value::Sequence(nodes)) = doc.get_mut("nodes") {
        nodes.retain(|n| n.get("id").and_then(Value::as_str) != Some(id));
        for node in nodes.iter_mut() {
            if let Some(Value::Mapping(inputs)) = node.get_mut("inputs") {
                inputs.retain(|_, v| {
                    let source = match v {
                        Value::String(s) => Some(s.as_str()),
                        Value::Mapping(m) => m.get("source").and_then(Value::as_str),
                        _ => None,
                    };
                    !source.is_some_and(|s| s.starts_with(&prefix))
                });
            }
        }
    }
}

/// Set an env value of a node.
pub fn set_env(map: &mut Mapping, key: &str, value: &str) {
    let env = map
        .entry(Value::from("env"))
        .or_insert_with(|| Value::Mapping(Mapping::new()));
    if let Value::Mapping(env) = env {
        env.insert(Value::from(key), Value::from(value));
    }
}

/// Run a dataflow with `dora run` in `dir`, at most `limit`; returns the combined
/// log, or an error holding it when dora fails or runs past the limit.
pub fn run(doc: &Value, dir: &Path, limit: Duration) -> eyre::Result<String> {
    run_polling(doc, dir, limit, || {})
}

/// [`run`], calling `poll` about twice a second while dora runs (to move a
/// progress bar from what the graph writes). The log goes to `dir/dora.log`.
pub fn run_polling(
    doc: &Value,
    dir: &Path,
    limit: Duration,
    mut poll: impl FnMut(),
) -> eyre::Result<String> {
    let yaml = dir.join("dataflow.yml");
    std::fs::write(&yaml, serde_yaml::to_string(doc)?)
        .wrap_err_with(|| format!("writing {}", yaml.display()))?;
    let log_path = dir.join("dora.log");
    let log_file = std::fs::File::create(&log_path)
        .wrap_err_with(|| format!("writing {}", log_path.display()))?;
    let started = Instant::now();
    let mut cmd = Command::new(dora());
    // Python nodes run with the `python` on PATH: make it the venv's, as
    // `source .venv/bin/activate` does.
    if let Some(bin) = dora().parent().filter(|b| b.join("python").exists()) {
        let path = std::env::var("PATH").unwrap_or_default();
        cmd.env("PATH", format!("{}:{path}", bin.display()));
        if let Some(venv) = bin.parent() {
            cmd.env("VIRTUAL_ENV", venv);
        }
    }
    let mut child = cmd
        .arg("run")
        .arg(&yaml)
        .arg("--stop-after")
        .arg(format!("{}s", limit.as_secs()))
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(log_file.try_clone()?)
        .stderr(log_file)
        .spawn()
        .wrap_err_with(|| {
            format!(
                "cannot start `{}`; run scripts/setup.sh (README, Setup)",
                dora().display()
            )
        })?;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        poll();
        if started.elapsed() > limit + Duration::from_secs(60) {
            // dora's own --stop-after did not end it: do not hang the caller.
            let _ = child.kill();
            break child.wait()?;
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    poll();
    let log = std::fs::read_to_string(&log_path).unwrap_or_default();
    if !status.success() {
        bail!("dora run failed ({status}):\n{log}");
    }
    if started.elapsed() >= limit {
        bail!("dora run hit the {limit:?} limit:\n{log}");
    }
    Ok(log)
}
