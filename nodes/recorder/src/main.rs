//! `recorder`: every input is written to one MCAP session under a topic named
//! like the input id (see `foresight-recording` for the layout). Output `ack`
//! carries the number of `--ack-input` messages written so far (UInt64), which the
//! replay camera uses to send as fast as the recorder keeps up without drops.
//!
//! The file is finished (summary written) when all inputs close or on stop; a
//! recorder that is killed leaves a file readable up to its last complete chunk.

use std::path::PathBuf;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use clap::Parser;
use dora_node_api::dora_core::config::DataId;
use dora_node_api::{DoraNode, Event, MetadataParameters};
use eyre::Context;
use foresight_node_kit::{Timings, meta_from_params, within_episodes};
use foresight_recording::{SessionWriter, WriterOptions};

#[derive(Debug, Parser)]
#[command(
    name = "recorder",
    about = "MCAP recorder node of the 3D Foresight graph"
)]
struct Args {
    /// The session file to write (its folder is created).
    #[arg(long, default_value = "out/session.mcap")]
    out: PathBuf,
    /// Input whose messages are counted on the `ack` output.
    #[arg(long, default_value = "frames")]
    ack_input: String,
    /// Uncompressed bytes per MCAP chunk (what a killed recorder can lose).
    #[arg(long, default_value_t = 1 << 20)]
    chunk_size_bytes: u64,
    /// Skip the Foxglove RawImage channels (lossless payloads only).
    #[arg(long)]
    no_foxglove_images: bool,
    /// Record only the first N episodes (by each message's `episode`; default: all).
    /// Messages of later episodes are still acknowledged, so a paced source never waits.
    #[arg(long)]
    episodes: Option<i64>,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    let options = WriterOptions {
        chunk_size_bytes: args.chunk_size_bytes,
        foxglove_images: !args.no_foxglove_images,
        ..WriterOptions::default()
    };
    let mut writer = SessionWriter::create(&args.out, options).wrap_err_with(|| {
        format!(
            "recorder: cannot write {}; pass another --out",
            args.out.display()
        )
    })?;
    let (mut node, mut events) = DoraNode::init_from_env()?;
    let ack = DataId::from("ack".to_string());
    let started = Instant::now();
    let (mut acked, mut failed) = (0u64, 0u64);
    let mut timings = Timings::default();
    let mut dropped: std::collections::BTreeMap<String, u64> = Default::default();
    while let Some(event) = events.recv() {
        for (id, n) in events.drain_drop_counts() {
            *dropped.entry(id.to_string()).or_default() += n;
        }
        match event {
            Event::Input { id, metadata, data } => {
                timings.hop(id.as_str(), &metadata);
                let started = Instant::now();
                let written = if within_episodes(&metadata.parameters, args.episodes) {
                    let meta = meta_from_params(&metadata.parameters);
                    writer.write(id.as_str(), data.as_array(), &meta, now_ns())
                } else {
                    Ok(())
                };
                timings.add("busy", started.elapsed());
                match written {
                    Ok(()) => {}
                    Err(e) => {
                        // A message that cannot be encoded is reported, not fatal:
                        // everything else keeps being recorded.
                        failed += 1;
                        node.log_warn(&format!("recorder: message on `{id}` not written: {e}"));
                    }
                }
                if id.as_str() == args.ack_input {
                    acked += 1;
                    node.send_output(ack.clone(), MetadataParameters::default(), vec![acked])
                        .map_err(|e| eyre::eyre!("sending ack: {e}"))?;
                }
            }
            // After a stop, dora still yields the inputs it had queued, then ends
            // the stream: keep reading so none of them is lost.
            Event::Stop(_) => {}
            _ => {}
        }
    }
    for (id, n) in events.drain_drop_counts() {
        *dropped.entry(id.to_string()).or_default() += n;
    }
    if dropped.values().any(|n| *n > 0) {
        eprintln!(
            "recorder: dora dropped inputs before they reached the recorder: {dropped:?}; raise their queue_size"
        );
    }
    let stats = writer.finish()?;
    let secs = started.elapsed().as_secs_f64();
    println!(
        "recorder: wrote {} messages ({:.1} MB raw, {:.1} MB on disk, compression {:.2}x, {:.1} MB/s) to {}; {failed} not written",
        stats.messages,
        stats.message_bytes as f64 / 1e6,
        stats.file_bytes as f64 / 1e6,
        stats.compression_ratio(),
        stats.message_bytes as f64 / 1e6 / secs.max(1e-9),
        args.out.display()
    );
    timings.print("recorder");
    Ok(())
}
