//! Library side of the `foresight` command: running the project's dataflows
//! programmatically (used by `foresight bench` and by the end-to-end tests).

pub mod dataflow;
