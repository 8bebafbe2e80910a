//! The one error type of message decoding: every variant names the message and field.

/// Why a message could not be decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MsgError {
    /// A metadata key or struct field is absent.
    #[error("{msg}: missing field `{field}`")]
    Missing {
        /// Message name.
        msg: &'static str,
        /// Field name.
        field: String,
    },
    /// A field has the wrong Arrow or metadata type.
    #[error("{msg}: field `{field}` has type {found}, expected {expected}")]
    WrongType {
        /// Message name.
        msg: &'static str,
        /// Field name.
        field: String,
        /// What the encoding requires.
        expected: String,
        /// What arrived.
        found: String,
    },
    /// A field has the wrong number of elements.
    #[error("{msg}: field `{field}` has {found} elements, expected {expected}")]
    WrongLength {
        /// Message name.
        msg: &'static str,
        /// Field name.
        field: String,
        /// What the shape metadata implies.
        expected: usize,
        /// What arrived.
        found: usize,
    },
    /// A field's value is not allowed (an unknown encoding, a negative size, a NaN pose).
    #[error("{msg}: field `{field}` is invalid: {reason}")]
    Invalid {
        /// Message name.
        msg: &'static str,
        /// Field name.
        field: String,
        /// What is wrong and what is accepted.
        reason: String,
    },
}
