//! The lossless message encoding: exact metadata plus the Arrow array as an IPC stream.
//!
//! Layout: `b"FSA1"`, metadata length (u32 little-endian), metadata as JSON
//! ([`Meta`] with typed values, keys sorted), then an Arrow IPC stream holding one
//! record batch with one column, `payload`. Encoding is deterministic, so the same
//! message always gives the same bytes: that is what the replay test compares.

use std::sync::Arc;

use arrow::array::{ArrayRef, RecordBatch};
use arrow::datatypes::{Field, Schema};
use arrow::ipc::reader::StreamReader;
use arrow::ipc::writer::StreamWriter;
use foresight_msgs::Meta;

/// The MCAP `message_encoding` of lossless channels.
pub const LOSSLESS_ENCODING: &str = "foresight-arrow-ipc";

const MAGIC: &[u8; 4] = b"FSA1";

/// Encode one message; `Err` holds the reason.
pub fn encode(array: &ArrayRef, meta: &Meta) -> Result<Vec<u8>, String> {
    let meta_json = serde_json::to_vec(meta).map_err(|e| format!("metadata: {e}"))?;
    let meta_len = u32::try_from(meta_json.len()).map_err(|_| "metadata over 4 GiB".to_string())?;
    let mut out = Vec::with_capacity(8 + meta_json.len() + array.get_array_memory_size() + 512);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&meta_len.to_le_bytes());
    out.extend_from_slice(&meta_json);
    let schema = Arc::new(Schema::new(vec![Field::new(
        "payload",
        array.data_type().clone(),
        true,
    )]));
    let batch =
        RecordBatch::try_new(schema.clone(), vec![array.clone()]).map_err(|e| e.to_string())?;
    let mut writer = StreamWriter::try_new(&mut out, &schema).map_err(|e| e.to_string())?;
    writer.write(&batch).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    drop(writer);
    Ok(out)
}

/// Decode one message written by [`encode`].
pub fn decode(bytes: &[u8]) -> Result<(ArrayRef, Meta), String> {
    if bytes.len() < 8 || &bytes[..4] != MAGIC {
        return Err("does not start with the FSA1 header".into());
    }
    let meta_len = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]) as usize;
    let rest = &bytes[8..];
    if rest.len() < meta_len {
        return Err(format!(
            "metadata of {meta_len} bytes, only {} present",
            rest.len()
        ));
    }
    let meta: Meta =
        serde_json::from_slice(&rest[..meta_len]).map_err(|e| format!("metadata: {e}"))?;
    let mut reader =
        StreamReader::try_new(&rest[meta_len..], None).map_err(|e| format!("arrow: {e}"))?;
    let batch = reader
        .next()
        .ok_or_else(|| "arrow stream holds no batch".to_string())?
        .map_err(|e| format!("arrow: {e}"))?;
    if batch.num_columns() != 1 {
        return Err(format!("{} columns, expected 1", batch.num_columns()));
    }
    Ok((batch.column(0).clone(), meta))
}
