//! 3-D point tracks for the 3D Foresight flow targets (τ ∈ R^{L×P×3}: pixel u, v and
//! metric depth over L frames).
//!
//! - [`LkTracker`]: pyramidal Lucas–Kanade (the `optical-flow-lk` crate, with its
//!   forward–backward check) on the RGB stream, lifted to 3-D with the frame's depth.
//! - [`GtTracker`]: ground truth from simulator body poses and depth: grid points are
//!   unprojected, attached to the nearest body, moved with it and projected back.
//! - [`sample_points`]: the paper's training-time sampling, a fixed share of moving
//!   points and the rest static.
//!
//! Both trackers emit a track of L frames once its last frame has arrived, so tracks
//! lag the camera by L−1 frames, and never track across an episode boundary.

mod grid;
mod gt;
mod lk;
mod sample;

pub use grid::grid_points;
pub use gt::{GtConfig, GtTracker};
pub use lk::{LkConfig, LkTracker};
pub use sample::sample_points;

/// Why a frame could not be tracked.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrackError {
    /// The image size changed within an episode.
    #[error("camera `{camera}`: frame is {got:?} px but the episode started at {expected:?} px")]
    SizeChanged {
        /// The camera.
        camera: String,
        /// Width and height of this frame.
        got: (u32, u32),
        /// Width and height of the first frame.
        expected: (u32, u32),
    },
    /// The frame's buffers do not match its size.
    #[error("camera `{camera}`: {reason}")]
    BadFrame {
        /// The camera.
        camera: String,
        /// What does not match.
        reason: String,
    },
    /// A setting is out of range.
    #[error("tracker setting `{name}`: {reason}")]
    BadSetting {
        /// Setting name.
        name: &'static str,
        /// What is allowed.
        reason: String,
    },
}
