//! Errors of recording and reading sessions; each names the file or message at fault.

use std::path::PathBuf;

/// What went wrong with a session file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The session file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP layer refused the data.
    #[error("{path}: MCAP error: {source}")]
    Mcap {
        /// The session file.
        path: PathBuf,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// The file does not start like an MCAP file at all.
    #[error("{path}: not an MCAP file ({reason}); record sessions with the recorder node")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// The file is damaged; `messages` messages before the damage are readable.
    #[error(
        "{path}: damaged at byte {offset} ({reason}); {messages} messages before it are readable \
         (`foresight inspect {path}` shows them)"
    )]
    Damaged {
        /// The file.
        path: PathBuf,
        /// Byte offset of the first unreadable record.
        offset: u64,
        /// What the reader found there.
        reason: String,
        /// Messages read before the damage.
        messages: usize,
    },
    /// A lossless payload could not be encoded or decoded.
    #[error("payload on `{topic}`: {reason}")]
    Payload {
        /// The channel topic.
        topic: String,
        /// What is wrong with it.
        reason: String,
    },
}
