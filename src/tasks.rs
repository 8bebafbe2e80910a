//! Meta-World task names, checked against the installed Meta-World (the venv's),
//! so a typo is an error that lists the valid names before any graph starts.

use std::process::Command;

use eyre::{Result, WrapErr, bail};

use crate::dataflow::root;

/// Which episodes a command runs: tasks, episodes per task, first seed.
#[derive(Debug, Clone, clap::Args)]
pub struct Selection {
    /// Meta-World v3 tasks, comma separated (default: the eight dev tasks).
    #[arg(long, value_delimiter = ',')]
    pub tasks: Vec<String>,
    /// Episodes per task (for `collect`: successful demonstrations).
    #[arg(long, default_value_t = 20)]
    pub episodes: usize,
    /// First seed within the seed stream (episode i is placed by seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The dev task set of the evaluation (easy, medium, hard, very hard).
pub const DEV_TASKS: [&str; 8] = [
    "drawer-open-v3",
    "door-open-v3",
    "window-open-v3",
    "faucet-open-v3",
    "basketball-v3",
    "hammer-v3",
    "pick-place-v3",
    "shelf-place-v3",
];

/// Every Meta-World v3 task that has a scripted expert, from the venv's Meta-World.
pub fn available() -> Result<Vec<String>> {
    let python = root().join(".venv/bin/python");
    let out = Command::new(&python)
        .args([
            "-c",
            "from metaworld.policies import ENV_POLICY_MAP as P; print('\\n'.join(sorted(P)))",
        ])
        .output()
        .wrap_err_with(|| format!("cannot run {}; run scripts/setup.sh", python.display()))?;
    if !out.status.success() {
        bail!(
            "listing Meta-World's tasks failed (run scripts/setup.sh):\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect())
}

/// `tasks` as given, or `DEV_TASKS` when empty; an error names any unknown task
/// and lists the valid ones.
pub fn resolve(tasks: &[String]) -> Result<Vec<String>> {
    let tasks: Vec<String> = if tasks.is_empty() {
        DEV_TASKS.iter().map(|t| t.to_string()).collect()
    } else {
        tasks.to_vec()
    };
    let valid = available()?;
    let unknown: Vec<&String> = tasks.iter().filter(|t| !valid.contains(t)).collect();
    if !unknown.is_empty() {
        bail!(
            "unknown Meta-World task(s) {unknown:?}; valid names: {}",
            valid.join(", ")
        );
    }
    Ok(tasks)
}
