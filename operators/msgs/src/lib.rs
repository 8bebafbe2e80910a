//! Typed messages of the 3D Foresight dora graph and their Arrow encoding.
//!
//! Every message that crosses a node boundary is one Arrow array plus a flat
//! metadata map ([`Meta`]). This crate owns both sides of that contract and
//! nothing else: no dora, no I/O. The node glue (`foresight-node-kit`) turns
//! [`Meta`] into dora's `MetadataParameters`; the recorder stores both halves
//! verbatim, so a replay reproduces the recorded bytes.
//!
//! | message | Arrow payload | key metadata |
//! |---|---|---|
//! | [`CameraFrame`] | `Struct{rgb: List<UInt8>, depth_m: List<Float32>?}`, 1 row | `width`, `height`, `encoding=rgb8`, `depth_encoding=32FC1`, `camera`, `fx_px` `fy_px` `cx_px` `cy_px`, `world_from_camera` |
//! | [`Proprio`] | `Float32[arm_dims + 1]` (pose, then gripper) | `arm_dims` |
//! | [`ActionChunk`] | `Float32[steps * (arm_dims + 1)]`, row-major | `steps`, `arm_dims` |
//! | [`Tracks`] | `Struct{uvz: List<Float32>, visible: List<Boolean>}`, 1 row | `steps` (L), `points` (P), `camera` |
//! | [`ObjectPoses`] | `Float32[n * 7]` (x y z qw qx qy qz) | `names` |
//! | [`EpisodeEvent`] | `Struct{kind, episode, task, instruction, success}`, 1 row | — |
//!
//! All messages carry `schema_version`, `stamp_ns` (simulation or sensor time,
//! nanoseconds), `episode` and `step` in their metadata.

mod action;
mod camera;
mod episode;
mod error;
mod meta;
mod poses;
mod proprio;
mod tracks;
mod util;

pub use action::ActionChunk;
pub use camera::{CameraFrame, Intrinsics};
pub use episode::{EpisodeEvent, EpisodeEventKind, Placement};
pub use error::MsgError;
pub use meta::{Header, Meta, MetaValue};
pub use poses::ObjectPoses;
pub use proprio::Proprio;
pub use tracks::Tracks;

/// The version of the encoding in this crate; bumped on any breaking change.
pub const SCHEMA_VERSION: i64 = 1;

/// One message type of the graph: its Arrow encoding and back.
pub trait Message: Sized {
    /// Name used in errors and as the MCAP schema name.
    const NAME: &'static str;
    /// Encode as one Arrow array plus metadata.
    fn to_arrow(&self) -> (arrow::array::ArrayRef, Meta);
    /// Decode; every malformed field is an error that names it.
    fn from_arrow(array: &arrow::array::ArrayRef, meta: &Meta) -> Result<Self, MsgError>;
}
