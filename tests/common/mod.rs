//! Running real dataflows from tests: find the dora CLI, rewrite a dataflow for a
//! temporary output, run it, and report its log on failure.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_yaml::Value;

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
        return venv;
    }
    PathBuf::from("dora")
}

/// Node binaries must exist: `dora run` here runs without the `build:` lines,
/// because a nested cargo would wait on the lock of the `cargo test` running us.
pub fn require_binaries(names: &[&str]) {
    for n in names {
        let p = root().join("target/release").join(n);
        assert!(
            p.exists(),
            "{} is missing: run `cargo build --release --workspace` before `cargo test --release --workspace` (README, Tests)",
            p.display()
        );
    }
}

/// Load `dataflow` (relative to the repo root), drop `build:` lines, make node
/// paths absolute, and apply `edit` to each node (id, node mapping).
pub fn rewrite(dataflow: &str, mut edit: impl FnMut(&str, &mut serde_yaml::Mapping)) -> Value {
    let path = root().join(dataflow);
    let dir = path.parent().expect("dataflow has a folder").to_path_buf();
    let text = std::fs::read_to_string(&path).expect("dataflow readable");
    let mut doc: Value = serde_yaml::from_str(&text).expect("dataflow is YAML");
    let nodes = doc
        .get_mut("nodes")
        .and_then(Value::as_sequence_mut)
        .expect("nodes list");
    for node in nodes {
        let map = node.as_mapping_mut().expect("node mapping");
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
    doc
}

/// Replace `from` by `to` in a node's `args` string.
pub fn replace_arg(map: &mut serde_yaml::Mapping, from: &str, to: &str) {
    if let Some(Value::String(args)) = map.get_mut("args") {
        *args = args.replace(from, to);
    }
}

/// Set an env value of a node.
pub fn set_env(map: &mut serde_yaml::Mapping, key: &str, value: &str) {
    let env = map
        .entry(Value::from("env"))
        .or_insert_with(|| Value::Mapping(Default::default()));
    if let Value::Mapping(env) = env {
        env.insert(Value::from(key), Value::from(value));
    }
}

/// Run a dataflow with `dora run` in `dir`; returns its combined output, or
/// panics with it when dora fails or runs past `limit`.
pub fn run(doc: &Value, dir: &Path, limit: Duration) -> String {
    let yaml = dir.join("dataflow.yml");
    std::fs::write(&yaml, serde_yaml::to_string(doc).expect("serialises")).expect("write yaml");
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
    let out = cmd
        .arg("run")
        .arg(&yaml)
        .arg("--stop-after")
        .arg(format!("{}s", limit.as_secs()))
        .current_dir(dir)
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start `{}`: {e}; install the dora CLI (README, Setup)",
                dora().display()
            )
        });
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "dora run failed ({}):\n{log}",
        out.status
    );
    assert!(
        started.elapsed() < limit,
        "dora run hit the {limit:?} limit:\n{log}"
    );
    log
}
