//! Training the 3D Foresight policy on recorded sessions.
//!
//! - [`prepare`]: sessions → images at the model's side, proprio, actions, main-view
//!   tracks (recorded, or made with the LK tracker), one sentence embedding per
//!   instruction, and the frozen encoder's tokens of every frame per shift;
//! - [`shift`]: the random-shift augmentation, one shift per sample;
//! - [`batch`]: a batch of inputs and every target of the paper's loss;
//! - [`optim`]: AdamW with a state that resume reads back;
//! - [`trainer`]: the loop (warm-up + cosine, clipping, seed, progress bar,
//!   `losses.csv`/`losses.png`, checkpoints, resume);
//! - [`plot`]: the loss-curve PNG.

pub mod batch;
pub mod optim;
pub mod plot;
pub mod prepare;
pub mod shift;
pub mod trainer;

use std::path::{Path, PathBuf};

pub use prepare::{DataSpec, Prepared, prepare};
pub use trainer::{TrainOptions, TrainReport, action_error, loss_terms, schedule, train};

/// Why training cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The sessions cannot be turned into samples.
    #[error("{0}")]
    Data(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] foresight_model::checkpoint::CheckpointError),
    /// candle failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

impl TrainError {
    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
