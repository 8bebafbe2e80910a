//! [`Session`]: every readable message of a session file, tolerant of a killed writer.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use arrow::array::ArrayRef;
use foresight_msgs::Meta;
use mcap::records::Record;

use crate::payload::{self, LOSSLESS_ENCODING};
use crate::{RecordingError, SessionInfo};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// Channel topic (the recorder's input id, or `/<camera>/rgb` ...).
    pub topic: String,
    /// Channel message encoding ([`LOSSLESS_ENCODING`] or `protobuf`).
    pub encoding: String,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// When the recorder received it, ns.
    pub log_time_ns: u64,
    /// The message's own stamp, ns.
    pub publish_time_ns: u64,
    /// The message bytes.
    pub data: Vec<u8>,
}

impl RecordedMessage {
    /// Whether this is a lossless payload the replay can send.
    pub fn is_lossless(&self) -> bool {
        self.encoding == LOSSLESS_ENCODING
    }

    /// Decode a lossless payload into the Arrow array and metadata that were sent.
    pub fn decode(&self) -> Result<(ArrayRef, Meta), RecordingError> {
        if !self.is_lossless() {
            return Err(RecordingError::Payload {
                topic: self.topic.clone(),
                reason: format!("encoding `{}` is not {LOSSLESS_ENCODING}", self.encoding),
            });
        }
        payload::decode(&self.data).map_err(|reason| RecordingError::Payload {
            topic: self.topic.clone(),
            reason,
        })
    }
}

/// Where a damaged file stops being readable.
#[derive(Debug, Clone, PartialEq)]
pub struct Damage {
    /// Byte offset of the first unreadable record.
    pub offset: u64,
    /// What was found there.
    pub reason: String,
}

/// A session read into memory.
#[derive(Debug, Clone)]
pub struct Session {
    /// The file it came from.
    pub path: PathBuf,
    /// Messages in file order.
    pub messages: Vec<RecordedMessage>,
    /// Episodes and cameras from the metadata records.
    pub info: SessionInfo,
    /// Set when the file ends early or has a corrupt record.
    pub damage: Option<Damage>,
    /// Whether the summary section (written at a clean finish) was reached.
    pub finished: bool,
}

impl Session {
    /// Read a session file. A truncated or corrupt file is not an error: the
    /// messages before the damage are returned and [`Session::damage`] says where
    /// it is. Only an unreadable or non-MCAP file is an error.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, RecordingError> {
        let path = path.as_ref().to_path_buf();
        let bytes = std::fs::read(&path).map_err(|source| RecordingError::Io {
            path: path.clone(),
            source,
        })?;
        Self::from_bytes(path, &bytes)
    }

    /// Like [`Session::open`], but damage is an error.
    pub fn open_intact(path: impl AsRef<Path>) -> Result<Self, RecordingError> {
        let s = Self::open(path)?;
        s.require_intact()?;
        Ok(s)
    }

    /// `Err(Damaged)` if the file was damaged.
    pub fn require_intact(&self) -> Result<(), RecordingError> {
        match &self.damage {
            None => Ok(()),
            Some(d) => Err(RecordingError::Damaged {
                path: self.path.clone(),
                offset: d.offset,
                reason: d.reason.clone(),
                messages: self.messages.len(),
            }),
        }
    }

    /// Lossless messages of one topic, in order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a RecordedMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// Parse a session from memory (see [`Session::open`]).
    pub fn from_bytes(path: PathBuf, bytes: &[u8]) -> Result<Self, RecordingError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(RecordingError::NotMcap {
                path,
                reason: format!("the first bytes are {:02x?}", &bytes[..bytes.len().min(8)]),
            });
        }
        let mut scan = Scan::default();
        // The record framing is walked here rather than with mcap's LinearReader
        // because a damaged file needs the byte offset where reading stopped, and
        // LinearReader does not expose it. Records themselves are parsed by mcap.
        let mut offset = MAGIC.len();
        let mut damage = None;
        while offset < bytes.len() {
            let rest = &bytes[offset..];
            if rest.len() < 9 {
                damage = Some(Damage {
                    offset: offset as u64,
                    reason: format!(
                        "file ends inside a record header ({} bytes left)",
                        rest.len()
                    ),
                });
                break;
            }
            let op = rest[0];
            let len = u64::from_le_bytes(rest[1..9].try_into().unwrap_or([0; 8]));
            if len > (rest.len() - 9) as u64 {
                damage = Some(Damage {
                    offset: offset as u64,
                    reason: format!(
                        "file ends inside a record (opcode 0x{op:02x}: {len} bytes announced, {} present)",
                        rest.len() - 9
                    ),
                });
                break;
            }
            let body = &rest[9..9 + len as usize];
            match mcap::parse_record(op, body).and_then(|r| scan.record(r)) {
                Ok(Flow::Continue) => {}
                Ok(Flow::Footer) => {
                    scan.finished = true;
                    break;
                }
                Err(e) => {
                    damage = Some(Damage {
                        offset: offset as u64,
                        reason: format!("corrupt record (opcode 0x{op:02x}): {e}"),
                    });
                    break;
                }
            }
            offset += 9 + len as usize;
        }
        if damage.is_none() && !scan.finished {
            damage = Some(Damage {
                offset: offset as u64,
                reason: "no footer: the writer did not finish (killed or still running)".into(),
            });
        }
        let info = SessionInfo::from_records(&scan.metadata);
        Ok(Self {
            path,
            messages: scan.messages,
            info,
            damage,
            finished: scan.finished,
        })
    }
}

enum Flow {
    Continue,
    Footer,
}

#[derive(Default)]
struct Scan {
    channels: HashMap<u16, (String, String)>,
    messages: Vec<RecordedMessage>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    finished: bool,
}

impl Scan {
    fn record(&mut self, record: Record<'_>) -> mcap::McapResult<Flow> {
        match record {
            Record::Channel(c) => {
                self.channels.insert(c.id, (c.topic, c.message_encoding));
            }
            Record::Message { header, data } => {
                let (topic, encoding) = self.channels.get(&header.channel_id).cloned().ok_or(
                    mcap::McapError::UnknownChannel(header.sequence, header.channel_id),
                )?;
                self.messages.push(RecordedMessage {
                    topic,
                    encoding,
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    data: data.into_owned(),
                });
            }
            Record::Chunk { header, data } => {
                // Collect the chunk whole first, so a corrupt chunk adds nothing.
                let mut inner = Scan {
                    channels: self.channels.clone(),
                    ..Scan::default()
                };
                for r in mcap::read::ChunkReader::new(header, &data)? {
                    inner.record(r?)?;
                }
                self.channels = inner.channels;
                self.messages.extend(inner.messages);
            }
            Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
            Record::Footer(_) => return Ok(Flow::Footer),
            _ => {}
        }
        Ok(Flow::Continue)
    }
}
