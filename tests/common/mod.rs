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

pub fn run(doc: &serde_yaml::Value, dir: &Path, limit: Duration) -> String {
    foresight::dataflow::run(doc, dir, limit).unwrap_or_else(|e| panic!("{e}"))
}
