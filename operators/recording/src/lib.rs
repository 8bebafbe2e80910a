//! MCAP sessions of the 3D Foresight graph: one file per session, written so that
//! it opens in Foxglove and rerun, replays losslessly, and survives a killed writer.
//!
//! Each recorded input becomes two kinds of channel:
//! - a **lossless** channel (topic = the recorder's input id, message encoding
//!   [`LOSSLESS_ENCODING`]): the exact Arrow payload (IPC stream) and metadata
//!   ([`payload`]), which the replay camera sends back into the graph unchanged;
//! - for camera frames, **Foxglove** channels `/<camera>/rgb` and `/<camera>/depth`
//!   (`foxglove.RawImage`, protobuf) and `/<camera>/calibration`
//!   (`foxglove.CameraCalibration`), which viewers understand.
//!
//! Episode boundaries, task, instruction, success and camera intrinsics are MCAP
//! metadata records ([`SessionInfo`]); they are written outside chunks as they
//! happen, so a file whose writer was killed still has them up to that point.
//! [`Session::open`] reads every complete chunk of a damaged file and reports where
//! the damage starts instead of failing.

mod error;
mod foxglove_conv;
pub mod payload;
mod reader;
mod session_info;
mod writer;

pub use error::RecordingError;
pub use payload::LOSSLESS_ENCODING;
pub use reader::{Damage, RecordedMessage, Session};
pub use session_info::{EpisodeSummary, SessionInfo};
pub use writer::{SessionWriter, WriteStats, WriterOptions};
