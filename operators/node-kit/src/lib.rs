//! What every 3D Foresight dora node shares: typed messages in and out of dora,
//! metadata conversion, and the settings convention.
//!
//! This is the only crate under `operators/` that links dora: the operators
//! themselves stay free of it and are tested without a daemon.
//!
//! Settings: every Rust node takes its settings as command-line flags (`args:` in
//! the dataflow YAML), parsed with clap, so a misspelt or unknown setting stops the
//! node with an error that lists the accepted ones (`<node> --help` prints them).

mod stats;

pub use stats::Timings;

use dora_node_api::arrow_v59::array::ArrayRef;
use dora_node_api::dora_core::config::DataId;
use dora_node_api::{DoraArray, DoraNode, Event, EventStream, MetadataParameters, Parameter};
use foresight_msgs::{Message, Meta, MetaValue, MsgError};

/// dora's metadata → ours. dora-internal keys are dropped; timestamps become RFC 3339 strings.
pub fn meta_from_params(params: &MetadataParameters) -> Meta {
    let mut params = params.clone();
    dora_node_api::metadata::strip_internal_parameters(&mut params);
    params
        .into_iter()
        .map(|(k, v)| {
            let v = match v {
                Parameter::Bool(b) => MetaValue::Bool(b),
                Parameter::Integer(i) => MetaValue::Int(i),
                Parameter::String(s) => MetaValue::Str(s),
                Parameter::ListInt(l) => MetaValue::ListInt(l),
                Parameter::Float(f) => MetaValue::Float(f),
                Parameter::ListFloat(l) => MetaValue::ListFloat(l),
                Parameter::ListString(l) => MetaValue::ListStr(l),
                Parameter::Timestamp(t) => MetaValue::Str(t.to_rfc3339()),
            };
            (k, v)
        })
        .collect()
}

/// Whether a message belongs to the first `limit` episodes (by its `episode`
/// metadata; `None`: no limit). A message without an episode (a timer tick, an
/// ack) always does: a recorder or viewer limited to the first episodes of an
/// evaluation keeps everything that is not of a later one.
pub fn within_episodes(params: &MetadataParameters, limit: Option<i64>) -> bool {
    match (limit, params.get("episode")) {
        (Some(limit), Some(Parameter::Integer(e))) => *e < limit,
        _ => true,
    }
}

/// Our metadata → dora's.
pub fn params_from_meta(meta: &Meta) -> MetadataParameters {
    meta.iter()
        .map(|(k, v)| {
            let p = match v {
                MetaValue::Bool(b) => Parameter::Bool(*b),
                MetaValue::Int(i) => Parameter::Integer(*i),
                MetaValue::Float(f) => Parameter::Float(*f),
                MetaValue::Str(s) => Parameter::String(s.clone()),
                MetaValue::ListInt(l) => Parameter::ListInt(l.clone()),
                MetaValue::ListFloat(l) => Parameter::ListFloat(l.clone()),
                MetaValue::ListStr(l) => Parameter::ListString(l.clone()),
            };
            (k.clone(), p)
        })
        .collect()
}

/// Decode an input as message `M`; the error names the input and the field.
pub fn decode<M: Message>(
    input: &DataId,
    params: &MetadataParameters,
    data: &DoraArray,
) -> Result<M, InputError> {
    M::from_arrow(data.as_array(), &meta_from_params(params)).map_err(|source| InputError {
        input: input.to_string(),
        source,
    })
}

/// A malformed input: which input, and what is wrong with it.
#[derive(Debug)]
pub struct InputError {
    /// The input id.
    pub input: String,
    /// The decoding error.
    pub source: MsgError,
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "input `{}`: {}", self.input, self.source)
    }
}

impl std::error::Error for InputError {}

/// Send a typed message on `output`.
pub fn send<M: Message>(node: &mut DoraNode, output: &str, message: &M) -> eyre::Result<()> {
    let (array, meta) = message.to_arrow();
    send_array(node, output, array, &meta)
}

/// Send an Arrow array with metadata on `output` (one copy, into shared memory above 4 KiB).
pub fn send_array(
    node: &mut DoraNode,
    output: &str,
    array: ArrayRef,
    meta: &Meta,
) -> eyre::Result<()> {
    node.send_output(
        DataId::from(output.to_string()),
        params_from_meta(meta),
        DoraArray::from(array),
    )
    .map_err(|e| eyre::eyre!("sending on `{output}`: {e}"))
}

/// Move the event stream to its own thread and hand events over a std channel.
///
/// For nodes that must wait with a timeout: dora's `recv_timeout` and `try_recv`
/// abandon the pending receive when they give up, and under load an event that
/// was in flight at that moment can be lost (seen here with the replay's acks).
/// A thread that only ever blocks in `recv` loses nothing; the std channel's
/// `recv_timeout` is cancellation-safe. The channel closes when the stream ends.
pub fn event_channel(mut events: EventStream) -> std::sync::mpsc::Receiver<Event> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        while let Some(event) = events.recv() {
            if tx.send(event).is_err() {
                break;
            }
        }
    });
    rx
}

/// Log a warning through dora (shown by `dora run` and `dora logs`).
pub fn warn(node: &DoraNode, message: &str) {
    node.log_warn(message);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_roundtrips_through_dora_parameters() {
        let mut meta = Meta::new();
        meta.insert("a".into(), MetaValue::Int(-3));
        meta.insert("b".into(), MetaValue::Float(0.1));
        meta.insert("c".into(), MetaValue::Str("corner".into()));
        meta.insert("d".into(), MetaValue::ListFloat(vec![1.0, 2.5]));
        meta.insert("e".into(), MetaValue::ListStr(vec!["obj".into()]));
        meta.insert("f".into(), MetaValue::Bool(true));
        meta.insert("g".into(), MetaValue::ListInt(vec![4, 5]));
        assert_eq!(meta_from_params(&params_from_meta(&meta)), meta);
    }
}
