//! `depth-annotator`: input `frames` (CameraFrame), output `frames` with cleaned
//! metric depth. `--mode sensor` keeps the camera's depth and marks every pixel
//! outside [--min-m, --max-m] or not finite as invalid (0). A malformed frame is
//! reported and dropped; the node never stops on bad input. A frame that needs no
//! fix is forwarded as received (same Arrow payload and metadata, no re-encoding).

use clap::{Parser, ValueEnum};
use dora_node_api::{DoraNode, Event};
use foresight_depth::SensorDepth;
use foresight_msgs::CameraFrame;
use foresight_node_kit::{Timings, decode, meta_from_params, send, send_array};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Pass the sensor's depth through, cleaned.
    Sensor,
}

#[derive(Debug, Parser)]
#[command(
    name = "depth-annotator",
    about = "Depth annotator node of the 3D Foresight graph"
)]
struct Args {
    /// Where depth comes from.
    #[arg(long, value_enum, default_value = "sensor")]
    mode: Mode,
    /// Nearest valid depth, metres.
    #[arg(long, default_value_t = 0.01)]
    min_m: f32,
    /// Farthest valid depth, metres.
    #[arg(long, default_value_t = 10.0)]
    max_m: f32,
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    let Mode::Sensor = args.mode;
    let annotator = SensorDepth::new(args.min_m, args.max_m)?;
    let (mut node, mut events) = DoraNode::init_from_env()?;
    let (mut frames, mut dropped, mut invalid_px, mut total_px) = (0u64, 0u64, 0u64, 0u64);
    let mut timings = Timings::default();
    while let Some(event) = events.recv() {
        match event {
            Event::Input { id, metadata, data } if id.as_str() == "frames" => {
                timings.hop("frames", &metadata);
                let started = std::time::Instant::now();
                let result = decode::<CameraFrame>(&id, &metadata.parameters, &data)
                    .map_err(|e| e.to_string())
                    .and_then(|mut f| {
                        annotator
                            .annotate(&mut f)
                            .map(|s| (f, s))
                            .map_err(|e| e.to_string())
                    });
                match result {
                    Ok((frame, stats)) => {
                        if stats.rewritten_px == 0 {
                            // Nothing to fix: forward the very payload and metadata
                            // (no re-encoding, and a replay stays byte-identical).
                            send_array(
                                &mut node,
                                "frames",
                                data.into_inner(),
                                &meta_from_params(&metadata.parameters),
                            )?;
                        } else {
                            send(&mut node, "frames", &frame)?;
                        }
                        frames += 1;
                        invalid_px += stats.invalid_px as u64;
                        total_px += stats.total_px as u64;
                    }
                    Err(e) => {
                        dropped += 1;
                        node.log_warn(&format!("depth-annotator: dropped a frame: {e}"));
                    }
                }
                timings.add("busy", started.elapsed());
            }
            // After a stop, dora still yields the inputs it had queued, then ends
            // the stream: keep reading so none of them is lost.
            Event::Stop(_) => {}
            _ => {}
        }
    }
    println!(
        "depth-annotator: {frames} frames, {dropped} dropped, {:.2} % of pixels without valid depth",
        100.0 * invalid_px as f64 / total_px.max(1) as f64
    );
    timings.print("depth-annotator");
    Ok(())
}
