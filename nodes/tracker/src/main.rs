//! `tracker`: input `frames` (CameraFrame with depth; only `--camera` is tracked)
//! and, for `--mode gt`, `object_poses`; output `tracks` (Tracks, L×P×3: u px, v px,
//! z m). A track leaves once its L-th frame has arrived. Malformed input is
//! reported and dropped.

use std::collections::BTreeMap;

use clap::{Parser, ValueEnum};
use dora_node_api::{DoraNode, Event};
use foresight_msgs::{CameraFrame, ObjectPoses, Tracks};
use foresight_node_kit::{Timings, decode, send};
use foresight_tracking::{GtConfig, GtTracker, LkConfig, LkTracker};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Pyramidal Lucas-Kanade on RGB, lifted with depth.
    Lk,
    /// Ground truth from the simulator's body poses.
    Gt,
}

#[derive(Debug, Parser)]
#[command(
    name = "tracker",
    about = "3-D point tracker node of the 3D Foresight graph"
)]
struct Args {
    /// Tracking method.
    #[arg(long, value_enum, default_value = "lk")]
    mode: Mode,
    /// The camera to track.
    #[arg(long, default_value = "corner")]
    camera: String,
    /// L, frames per track.
    #[arg(long, default_value_t = 6)]
    steps: usize,
    /// Query grid spacing, px.
    #[arg(long, default_value_t = 8)]
    grid_step_px: u32,
    /// LK window, px (odd).
    #[arg(long, default_value_t = 15)]
    window_px: usize,
    /// LK pyramid levels.
    #[arg(long, default_value_t = 3)]
    levels: usize,
    /// gt: points this close to a body's origin move with it, metres.
    #[arg(long, default_value_t = 0.05)]
    attach_radius_m: f32,
}

enum Tracker {
    Lk(Box<LkTracker>),
    Gt(
        GtTracker,
        BTreeMap<(i64, i64), CameraFrame>,
        BTreeMap<(i64, i64), ObjectPoses>,
    ),
}

impl Tracker {
    fn frame(&mut self, f: CameraFrame) -> Result<Option<Tracks>, String> {
        match self {
            Self::Lk(t) => t.push(&f).map_err(|e| e.to_string()),
            Self::Gt(_, frames, _) => {
                frames.insert((f.header.episode, f.header.step), f);
                self.match_gt()
            }
        }
    }

    fn poses(&mut self, p: ObjectPoses) -> Result<Option<Tracks>, String> {
        if let Self::Gt(_, _, poses) = self {
            poses.insert((p.header.episode, p.header.step), p);
        }
        self.match_gt()
    }

    /// Pair frames and poses of the same step (they arrive on separate inputs).
    fn match_gt(&mut self) -> Result<Option<Tracks>, String> {
        let Self::Gt(t, frames, poses) = self else {
            return Ok(None);
        };
        let Some(key) = frames.keys().find(|k| poses.contains_key(k)).copied() else {
            // Bound the waiting room: a step whose partner never comes is dropped.
            while frames.len() > 64 {
                frames.pop_first();
            }
            while poses.len() > 64 {
                poses.pop_first();
            }
            return Ok(None);
        };
        // Steps older than the matched one will never be paired now.
        frames.retain(|k, _| *k >= key);
        poses.retain(|k, _| *k >= key);
        match (frames.remove(&key), poses.remove(&key)) {
            (Some(f), Some(p)) => t.push(&f, &p).map_err(|e| e.to_string()),
            _ => Ok(None),
        }
    }
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    let mut tracker = match args.mode {
        Mode::Lk => Tracker::Lk(Box::new(LkTracker::new(LkConfig {
            steps: args.steps,
            grid_step_px: args.grid_step_px,
            window_px: args.window_px,
            levels: args.levels,
            ..LkConfig::default()
        })?)),
        Mode::Gt => Tracker::Gt(
            GtTracker::new(GtConfig {
                steps: args.steps,
                grid_step_px: args.grid_step_px,
                attach_radius_m: args.attach_radius_m,
                ..GtConfig::default()
            })?,
            BTreeMap::new(),
            BTreeMap::new(),
        ),
    };
    let (mut node, mut events) = DoraNode::init_from_env()?;
    let (mut emitted, mut dropped) = (0u64, 0u64);
    let mut timings = Timings::default();
    while let Some(event) = events.recv() {
        let result = match event {
            Event::Input { id, metadata, data } if id.as_str() == "frames" => {
                timings.hop("frames", &metadata);
                match decode::<CameraFrame>(&id, &metadata.parameters, &data) {
                    Ok(f) if f.camera == args.camera => timings.busy("busy", || tracker.frame(f)),
                    Ok(_) => Ok(None),
                    Err(e) => Err(e.to_string()),
                }
            }
            Event::Input { id, metadata, data } if id.as_str() == "object_poses" => {
                decode::<ObjectPoses>(&id, &metadata.parameters, &data)
                    .map_err(|e| e.to_string())
                    .and_then(|p| tracker.poses(p))
            }
            // After a stop, dora still yields the inputs it had queued, then ends
            // the stream: keep reading so none of them is lost.
            Event::Stop(_) => Ok(None),
            _ => Ok(None),
        };
        match result {
            Ok(Some(tracks)) => {
                send(&mut node, "tracks", &tracks)?;
                emitted += 1;
            }
            Ok(None) => {}
            Err(e) => {
                dropped += 1;
                node.log_warn(&format!("tracker: dropped input: {e}"));
            }
        }
    }
    println!(
        "tracker: {emitted} tracks of camera `{}` emitted, {dropped} inputs dropped",
        args.camera
    );
    timings.print("tracker");
    Ok(())
}
