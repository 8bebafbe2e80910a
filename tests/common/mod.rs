//! Shared by the end-to-end tests: the library's dataflow runner, with panics.

#![allow(dead_code, unused_imports)]

use std::path::{Path, PathBuf};
use std::time::Duration;

pub use foresight::dataflow::{point_policy, replace_arg, set_env};

pub fn root() -> PathBuf {
    foresight::dataflow::root()
}

pub fn require_binaries(names: &[&str]) {
    if let Err(e) = foresight::dataflow::require_binaries(names) {
        panic!("{e} (README, Tests)");
    }
}

pub fn rewrite(
    dataflow: &str,
    edit: impl FnMut(&str, &mut serde_yaml::Mapping),
) -> serde_yaml::Value {
    foresight::dataflow::rewrite(dataflow, edit).unwrap()
}

/// The node binaries `dataflow.yml` runs.
pub const DEFAULT_GRAPH_NODES: [&str; 6] = [
    "camera",
    "depth-annotator",
    "tracker",
    "recorder",
    "viewer",
    "policy",
];

/// `dataflow.yml` runnable from any folder: the bundled session and the shipped
/// policy by absolute path, the session written to `out`, the rerun recording to
/// `rrd` and the policy's offline report to `report`.
pub fn default_graph(out: &Path, rrd: &Path, report: &Path) -> serde_yaml::Value {
    let root = root();
    rewrite("dataflow.yml", |id, node| match id {
        "policy" => point_policy(node, report),
        "camera" => replace_arg(
            node,
            "recordings/",
            &format!("{}/recordings/", root.display()),
        ),
        "recorder" => replace_arg(node, "out/annotated.mcap", &out.to_string_lossy()),
        "viewer" => replace_arg(node, "out/session.rrd", &rrd.to_string_lossy()),
        _ => {}
    })
}

/// Run the venv's Python on `script` with `args` in `dir` (relative to the repo
/// root); returns its stdout, panicking with its stderr when it fails.
pub fn venv_python(dir: &str, script: &str, args: &[&str]) -> Vec<u8> {
    let python = root().join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run scripts/setup.sh",
        python.display()
    );
    let out = std::process::Command::new(&python)
        .arg(script)
        .args(args)
        .current_dir(root().join(dir))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

pub fn run(doc: &serde_yaml::Value, dir: &Path, limit: Duration) -> String {
    foresight::dataflow::run(doc, dir, limit).unwrap_or_else(|e| panic!("{e}"))
}

/// The viewer's recording loads in rerun (the CLI that scripts/setup.sh installs)
/// and holds images of every frame.
pub fn check_rrd(rrd: &std::path::Path) {
    check_rrd_size(rrd, 1_000_000);
}

/// [`check_rrd`] for a recording of at least `min_bytes`.
pub fn check_rrd_size(rrd: &std::path::Path, min_bytes: u64) {
    let size = std::fs::metadata(rrd).map(|m| m.len()).unwrap_or(0);
    assert!(size > min_bytes, "{} is {size} bytes", rrd.display());
    let rerun = root().join(".venv/bin/rerun");
    // An unchecked viewer output is a failure, not a pass.
    assert!(
        rerun.exists(),
        "{} is missing, so {} cannot be verified: run scripts/setup.sh",
        rerun.display(),
        rrd.display()
    );
    let out = std::process::Command::new(&rerun)
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rerun rrd verify {}:\n{}{}",
        rrd.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every message of `topic` in a session, decoded as `M`.
pub fn decode_topic<M: foresight_msgs::Message>(
    s: &foresight_recording::Session,
    topic: &str,
) -> Vec<M> {
    s.topic(topic)
        .map(|m| {
            let (array, meta) = m.decode().unwrap();
            M::from_arrow(&array, &meta).unwrap()
        })
        .collect()
}

/// The policy's offline-error report: every one of `steps` answered, and an arm
/// error below half that of all-zero actions.
pub fn assert_policy_report(report: &Path, steps: usize) {
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    assert_eq!(r["steps"], steps, "{r}");
    let (ours, zero) = (
        r["arm_mae_mean"].as_f64().unwrap(),
        r["zero_action_mae_mean"].as_f64().unwrap(),
    );
    assert!(
        ours < 0.5 * zero,
        "offline arm MAE {ours} vs all-zero {zero}"
    );
}
