//! Library side of the `foresight` command: running the project's dataflows
//! programmatically (used by `foresight bench`, `collect`, `eval` and by the
//! end-to-end tests), and the closed-loop evaluation's report.

pub mod collect;
pub mod dataflow;
pub mod eval;
pub mod eval_plot;
pub mod eval_report;
pub mod tasks;
