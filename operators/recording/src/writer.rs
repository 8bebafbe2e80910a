//! [`SessionWriter`]: appends messages to one MCAP session file.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow::array::{Array, ArrayRef, StructArray};
use foresight_msgs::{CameraFrame, EpisodeEvent, Message, Meta};
use foxglove::messages::{CameraCalibration, RawImage};
use mcap::records::{MessageHeader, Metadata};

use crate::RecordingError;
use crate::foxglove_conv;
use crate::payload::{self, LOSSLESS_ENCODING};
use crate::session_info::{camera_record, episode_record};

/// How the session is written.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Uncompressed bytes per chunk: what a killed writer can lose at most.
    pub chunk_size_bytes: u64,
    /// zstd-compress chunks.
    pub compress: bool,
    /// Also write Foxglove RawImage/CameraCalibration channels for camera frames.
    pub foxglove_images: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size_bytes: 1 << 20,
            compress: true,
            foxglove_images: true,
        }
    }
}

/// Totals of a finished session.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WriteStats {
    /// Messages written (all channels).
    pub messages: u64,
    /// Message bytes before compression.
    pub message_bytes: u64,
    /// Size of the file on disk.
    pub file_bytes: u64,
}

impl WriteStats {
    /// Uncompressed over compressed size.
    pub fn compression_ratio(&self) -> f64 {
        self.message_bytes as f64 / self.file_bytes.max(1) as f64
    }
}

/// Writes one session; call [`SessionWriter::finish`] to write the summary.
///
/// Unfinished files (a crash, `kill -9`) stay readable up to the last complete chunk.
pub struct SessionWriter {
    path: PathBuf,
    mcap: mcap::Writer<File>,
    options: WriterOptions,
    channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    cameras_seen: BTreeSet<String>,
    stats: WriteStats,
}

impl SessionWriter {
    /// Create (or truncate) the session file at `path`.
    pub fn create(path: impl AsRef<Path>, options: WriterOptions) -> Result<Self, RecordingError> {
        let path = path.as_ref().to_path_buf();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        // Unbuffered on purpose: the mcap writer hands over whole chunks, and a
        // BufWriter would keep the tail of the last complete chunk from the disk.
        let file = File::create(&path).map_err(|source| RecordingError::Io {
            path: path.clone(),
            source,
        })?;
        let compression = options.compress.then_some(mcap::Compression::Zstd);
        let mcap = mcap::WriteOptions::new()
            .profile("foresight")
            .compression(compression)
            .compression_threads(1)
            .chunk_size(Some(options.chunk_size_bytes))
            .create(file)
            .map_err(|source| RecordingError::Mcap {
                path: path.clone(),
                source,
            })?;
        Ok(Self {
            path,
            mcap,
            options,
            channels: HashMap::new(),
            sequences: HashMap::new(),
            cameras_seen: BTreeSet::new(),
            stats: WriteStats::default(),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn channel(
        &mut self,
        topic: &str,
        encoding: &str,
        schema: Option<(String, String, Vec<u8>)>,
    ) -> Result<u16, RecordingError> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema_id = match schema {
            Some((name, enc, data)) => self
                .mcap
                .add_schema(&name, &enc, &data)
                .map_err(|e| self.mcap_err(e))?,
            None => 0,
        };
        let id = self
            .mcap
            .add_channel(schema_id, topic, encoding, &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn put(
        &mut self,
        channel_id: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let seq = self.sequences.entry(channel_id).or_insert(0);
        *seq += 1;
        let header = MessageHeader {
            channel_id,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| self.mcap_err(e))?;
        self.stats.messages += 1;
        self.stats.message_bytes += data.len() as u64;
        Ok(())
    }

    fn metadata(
        &mut self,
        (name, metadata): (String, BTreeMap<String, String>),
    ) -> Result<(), RecordingError> {
        self.mcap
            .write_metadata(&Metadata { name, metadata })
            .map_err(|e| self.mcap_err(e))
    }

    /// Record one message received on `topic` at `log_time_ns`.
    ///
    /// The payload is stored losslessly; camera frames also go to Foxglove
    /// channels and episode events to metadata records.
    pub fn write(
        &mut self,
        topic: &str,
        array: &ArrayRef,
        meta: &Meta,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let bytes = payload::encode(array, meta).map_err(|reason| RecordingError::Payload {
            topic: topic.to_string(),
            reason,
        })?;
        let stamp_ns = match meta.get("stamp_ns") {
            Some(foresight_msgs::MetaValue::Int(v)) => (*v).max(0) as u64,
            _ => log_time_ns,
        };
        self.write_encoded(topic, &bytes, log_time_ns, stamp_ns)?;
        if meta.contains_key("encoding") {
            if let Ok(frame) = CameraFrame::from_arrow(array, meta) {
                self.write_foxglove(&frame, log_time_ns)?;
            }
        } else if is_episode_event(array)
            && let Ok(event) = EpisodeEvent::from_arrow(array, meta)
        {
            self.metadata(episode_record(&event))?;
        }
        Ok(())
    }

    /// Record an already-encoded lossless payload (see [`payload`]).
    pub fn write_encoded(
        &mut self,
        topic: &str,
        bytes: &[u8],
        log_time_ns: u64,
        publish_time_ns: u64,
    ) -> Result<(), RecordingError> {
        let id = self.channel(topic, LOSSLESS_ENCODING, None)?;
        self.put(id, log_time_ns, publish_time_ns, bytes)
    }

    fn write_foxglove(
        &mut self,
        frame: &CameraFrame,
        log_time_ns: u64,
    ) -> Result<(), RecordingError> {
        if self.cameras_seen.insert(frame.camera.clone()) {
            self.metadata(camera_record(frame))?;
        }
        if !self.options.foxglove_images {
            return Ok(());
        }
        let stamp = frame.header.stamp_ns.max(0) as u64;
        let cam = &frame.camera;
        let id = self.channel(
            &format!("/{cam}/rgb"),
            "protobuf",
            Some(foxglove_conv::schema_of::<RawImage>()),
        )?;
        self.put(id, log_time_ns, stamp, &foxglove_conv::rgb(frame))?;
        if let Some(depth) = foxglove_conv::depth(frame) {
            let id = self.channel(
                &format!("/{cam}/depth"),
                "protobuf",
                Some(foxglove_conv::schema_of::<RawImage>()),
            )?;
            self.put(id, log_time_ns, stamp, &depth)?;
        }
        let id = self.channel(
            &format!("/{cam}/calibration"),
            "protobuf",
            Some(foxglove_conv::schema_of::<CameraCalibration>()),
        )?;
        self.put(id, log_time_ns, stamp, &foxglove_conv::calibration(frame))
    }

    /// Write the summary and close the file.
    pub fn finish(mut self) -> Result<WriteStats, RecordingError> {
        self.mcap.finish().map_err(|e| self.mcap_err(e))?;
        let file = self.mcap.into_inner();
        file.sync_all().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.stats.file_bytes = std::fs::metadata(&self.path)
            .map_err(|source| RecordingError::Io {
                path: self.path.clone(),
                source,
            })?
            .len();
        Ok(self.stats)
    }
}

fn is_episode_event(array: &ArrayRef) -> bool {
    array
        .as_any()
        .downcast_ref::<StructArray>()
        .is_some_and(|s| s.column_by_name("kind").is_some() && s.len() == 1)
}
