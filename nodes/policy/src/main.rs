//! `policy`: the 3D Foresight policy as a dora node.
//!
//! Inputs: `frames` (CameraFrame of every `--cameras` view), `proprio` (Proprio),
//! `episode` (EpisodeEvent: the instruction, embedded once per episode), and, on
//! replays, `recorded_action` (ActionChunk) for the offline action error.
//! Outputs: `action` (ActionChunk of one step: the action to execute now) and
//! `action_chunk` (the K-step chunk), both with the header of the step they answer.
//! With `--foresight` also `foresight_frames` (CameraFrame) and `foresight_tracks`
//! (Tracks): the aux heads' predictions, for the viewer (see `foresight.rs`).
//! Malformed input is reported and dropped; the node never stops on it.

mod foresight;
mod offline;
mod runner;

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use dora_node_api::{DoraNode, Event};
use foresight_actuation::{ChunkExecutor, Execution};
use foresight_msgs::{ActionChunk, CameraFrame, EpisodeEvent, Proprio};
use foresight_node_kit::{Timings, decode, send};

use crate::offline::OfflineError;
use crate::runner::{Answer, Runner};

#[derive(Debug, Parser)]
#[command(name = "policy", about = "3D Foresight policy node (candle, CPU)")]
struct Args {
    /// Checkpoint folder (model.safetensors, config.yaml, normalization.json).
    #[arg(long, default_value = "recordings/policy-small")]
    checkpoint: PathBuf,
    /// Folder of the frozen encoders' weights (made by scripts/setup.sh).
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Cameras, main view first, as the checkpoint was trained.
    #[arg(long, value_delimiter = ',', default_value = "corner,gripperPOV")]
    cameras: Vec<String>,
    /// Use candle's fused layer norm and softmax: faster for paper-sized models,
    /// slower for `small` (README, Benchmarks).
    #[arg(long)]
    fused_kernels: bool,
    /// Run the aux heads (current depth, future RGB-D, flow) at every step and send
    /// their predictions on `foresight_frames` and `foresight_tracks`, for viewing.
    /// The actions do not change; a policy step takes 2.5× (small) to 5× (paper) as long.
    #[arg(long)]
    foresight: bool,
    /// Write the offline action error as JSON here at the end.
    #[arg(long)]
    report: Option<PathBuf>,
    /// What `action` carries: `receding` (row 0 of the newest chunk) or `ensemble`
    /// (ACT's temporal ensemble of every chunk covering the step).
    #[arg(long, default_value = "receding", value_parser = ["receding", "ensemble"])]
    execution: String,
    /// The ensemble's decay m: weights exp(-m·i), i = 0 for the oldest chunk.
    #[arg(long, default_value_t = 0.01)]
    ensemble_m: f32,
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    // Inference only, so candle's fused layer norm and softmax may run.
    foresight_model::nn::fused_kernels(args.fused_kernels);
    let mut runner = Runner::load(&args.checkpoint, &args.models, args.cameras.clone())?;
    runner.set_foresight(args.foresight);
    let c = runner.config();
    println!(
        "policy: {} (T={}, K={}, {}², variant {:?}, {:?} + {:?})",
        args.checkpoint.display(),
        c.history,
        c.action_chunk,
        c.image_size,
        c.variant,
        c.vision,
        c.language
    );
    let (mut node, mut events) = DoraNode::init_from_env()?;
    let mut offline = OfflineError::default();
    let mut executor = ChunkExecutor::new(match args.execution.as_str() {
        "ensemble" => Execution::Ensemble { m: args.ensemble_m },
        _ => Execution::Receding,
    });
    let mut timings = Timings::default();
    let (mut sent, mut dropped) = (0u64, 0u64);
    while let Some(event) = events.recv() {
        let result: eyre::Result<Vec<Answer>> = match event {
            Event::Input { id, metadata, data } => {
                let params = &metadata.parameters;
                match id.as_str() {
                    "frames" => {
                        timings.hop("frames", &metadata);
                        let t0 = Instant::now();
                        let r = decode::<CameraFrame>(&id, params, &data)
                            .map_err(eyre::Report::from)
                            .and_then(|f| runner.frame(&f));
                        timings.add("busy", t0.elapsed());
                        r
                    }
                    "proprio" => {
                        let t0 = Instant::now();
                        let r = decode::<Proprio>(&id, params, &data)
                            .map_err(eyre::Report::from)
                            .and_then(|p| runner.proprio(&p));
                        timings.add("busy", t0.elapsed());
                        r
                    }
                    "episode" => decode::<EpisodeEvent>(&id, params, &data)
                        .map_err(eyre::Report::from)
                        .and_then(|e| runner.episode(&e)),
                    "recorded_action" => decode::<ActionChunk>(&id, params, &data)
                        .map(|a| {
                            offline.recorded(&a);
                            Vec::new()
                        })
                        .map_err(eyre::Report::from),
                    other => Err(eyre::eyre!("unknown input `{other}`")),
                }
            }
            // Keep reading after a stop: dora still yields the queued inputs.
            _ => Ok(Vec::new()),
        };
        match result {
            Ok(answers) => {
                for a in answers {
                    let action = executor.next(&a.chunk);
                    send(&mut node, "action_chunk", &a.chunk)?;
                    send(&mut node, "action", &action)?;
                    if let Some(f) = &a.foresight {
                        for frame in &f.frames {
                            send(&mut node, "foresight_frames", frame)?;
                        }
                        if let Some(t) = &f.tracks {
                            send(&mut node, "foresight_tracks", t)?;
                        }
                    }
                    offline.ours(&action);
                    sent += 1;
                }
            }
            Err(e) => {
                dropped += 1;
                node.log_warn(&format!("policy: dropped input: {e:#}"));
            }
        }
    }
    println!("policy: {sent} actions sent, {dropped} inputs dropped");
    let s = offline.summary();
    if s.steps > 0 {
        println!(
            "policy: offline action error over {} steps: arm MAE {:.4} (per dim {:?}; all-zero actions: {:.4}), gripper agreement {:.1} %",
            s.steps,
            s.arm_mae_mean,
            s.arm_mae
                .iter()
                .map(|v| (v * 1e4).round() / 1e4)
                .collect::<Vec<_>>(),
            s.zero_action_mae_mean,
            s.gripper_agreement * 100.0
        );
    }
    if let Some(path) = &args.report {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(path, serde_json::to_string_pretty(&s)?)?;
    }
    timings.print("policy");
    Ok(())
}
