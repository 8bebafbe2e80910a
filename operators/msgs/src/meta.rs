//! Flat message metadata, mirroring dora's `Parameter` without depending on dora.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::MsgError;

/// One metadata value; the variants are exactly those dora can carry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum MetaValue {
    /// A boolean.
    Bool(bool),
    /// A signed integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// A list of integers.
    ListInt(Vec<i64>),
    /// A list of floats.
    ListFloat(Vec<f64>),
    /// A list of strings.
    ListStr(Vec<String>),
}

/// Metadata of one message, ordered by key (so its JSON form is deterministic).
pub type Meta = BTreeMap<String, MetaValue>;

/// Typed reads from a [`Meta`] with errors that name the message and key.
pub(crate) struct MetaReader<'a> {
    pub msg: &'static str,
    pub meta: &'a Meta,
}

impl<'a> MetaReader<'a> {
    fn get(&self, key: &str) -> Result<&'a MetaValue, MsgError> {
        self.meta.get(key).ok_or_else(|| MsgError::Missing {
            msg: self.msg,
            field: key.to_string(),
        })
    }

    fn wrong(&self, key: &str, expected: &str, found: &MetaValue) -> MsgError {
        MsgError::WrongType {
            msg: self.msg,
            field: key.to_string(),
            expected: expected.to_string(),
            found: format!("{found:?}"),
        }
    }

    pub fn int(&self, key: &str) -> Result<i64, MsgError> {
        match self.get(key)? {
            MetaValue::Int(v) => Ok(*v),
            other => Err(self.wrong(key, "Int", other)),
        }
    }

    /// A non-negative integer used as a size.
    pub fn size(&self, key: &str) -> Result<usize, MsgError> {
        let v = self.int(key)?;
        usize::try_from(v).map_err(|_| MsgError::Invalid {
            msg: self.msg,
            field: key.to_string(),
            reason: format!("{v} is negative"),
        })
    }

    pub fn float(&self, key: &str) -> Result<f64, MsgError> {
        match self.get(key)? {
            MetaValue::Float(v) => Ok(*v),
            // Python senders write whole numbers as ints; accept them as floats.
            MetaValue::Int(v) => Ok(*v as f64),
            other => Err(self.wrong(key, "Float", other)),
        }
    }

    pub fn str(&self, key: &str) -> Result<&'a str, MsgError> {
        match self.get(key)? {
            MetaValue::Str(v) => Ok(v),
            other => Err(self.wrong(key, "Str", other)),
        }
    }

    pub fn floats(&self, key: &str, len: usize) -> Result<Vec<f64>, MsgError> {
        let values: Vec<f64> = match self.get(key)? {
            MetaValue::ListFloat(v) => v.clone(),
            MetaValue::ListInt(v) => v.iter().map(|x| *x as f64).collect(),
            other => return Err(self.wrong(key, "ListFloat", other)),
        };
        if values.len() != len {
            return Err(MsgError::WrongLength {
                msg: self.msg,
                field: key.to_string(),
                expected: len,
                found: values.len(),
            });
        }
        Ok(values)
    }

    /// `key` when present: keys that older sessions lack are optional.
    pub fn has(&self, key: &str) -> bool {
        self.meta.contains_key(key)
    }

    pub fn strings(&self, key: &str) -> Result<Vec<String>, MsgError> {
        match self.get(key)? {
            MetaValue::ListStr(v) => Ok(v.clone()),
            other => Err(self.wrong(key, "ListStr", other)),
        }
    }
}

/// What every message carries: when, in which episode, at which step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// Sensor or simulation time in nanoseconds.
    pub stamp_ns: i64,
    /// Episode index within the session.
    pub episode: i64,
    /// Step index within the episode.
    pub step: i64,
}

impl Header {
    pub(crate) fn write(&self, meta: &mut Meta) {
        meta.insert(
            "schema_version".into(),
            MetaValue::Int(crate::SCHEMA_VERSION),
        );
        meta.insert("stamp_ns".into(), MetaValue::Int(self.stamp_ns));
        meta.insert("episode".into(), MetaValue::Int(self.episode));
        meta.insert("step".into(), MetaValue::Int(self.step));
    }

    pub(crate) fn read(r: &MetaReader<'_>) -> Result<Self, MsgError> {
        let version = r.int("schema_version")?;
        if version != crate::SCHEMA_VERSION {
            return Err(MsgError::Invalid {
                msg: r.msg,
                field: "schema_version".into(),
                reason: format!(
                    "version {version} is not the supported {}; re-record the session with this build",
                    crate::SCHEMA_VERSION
                ),
            });
        }
        Ok(Self {
            stamp_ns: r.int("stamp_ns")?,
            episode: r.int("episode")?,
            step: r.int("step")?,
        })
    }
}
