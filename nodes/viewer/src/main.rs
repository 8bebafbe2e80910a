//! `viewer`: writes what flows through the graph to a rerun recording (`.rrd`).
//!
//! Inputs (all optional): `frames` (CameraFrame: RGB, depth with its pinhole, and
//! the camera pose), `tracks` (Tracks, drawn as 2-D strips on the image and 3-D
//! strips in the camera frame), `action` (ActionChunk: row 0 as scalars per
//! dimension), `proprio` (Proprio as scalars), `episode` (EpisodeEvent as text),
//! and `foresight_frames` / `foresight_tracks` (the policy's `--foresight`
//! predictions: frames and tracks of cameras named `<camera>_now`/`_future`).
//! Timelines: `frame` (a running count of distinct steps) and `step` (within the
//! episode). Open the file with `rerun out/session.rrd`. Bad input is reported and
//! skipped.

mod log;

use std::path::PathBuf;

use clap::Parser;
use dora_node_api::{DoraNode, Event};
use eyre::Context;
use foresight_node_kit::{Timings, decode, within_episodes};

#[derive(Debug, Parser)]
#[command(
    name = "viewer",
    about = "rerun recording node of the 3D Foresight graph"
)]
struct Args {
    /// The .rrd file to write (its folder is created).
    #[arg(long, default_value = "out/session.rrd")]
    out: PathBuf,
    /// Log depth images too (doubles the file size).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    depth: bool,
    /// Log only the first N episodes (by each message's `episode`; default: all).
    #[arg(long)]
    episodes: Option<i64>,
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .wrap_err_with(|| format!("viewer: cannot create {}", dir.display()))?;
    }
    let rec = rerun::RecordingStreamBuilder::new("foresight")
        .save(&args.out)
        .wrap_err_with(|| {
            format!(
                "viewer: cannot write {}; pass another --out",
                args.out.display()
            )
        })?;
    let mut logger = log::Logger::new(rec, args.depth);
    let (node, mut events) = DoraNode::init_from_env()?;
    let mut timings = Timings::default();
    let mut skipped = 0u64;
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        if !within_episodes(&metadata.parameters, args.episodes) {
            continue;
        }
        timings.hop(id.as_str(), &metadata);
        let started = std::time::Instant::now();
        let result = match id.as_str() {
            "frames" | "foresight_frames" => {
                decode(&id, &metadata.parameters, &data).map(|f| logger.frame(&f))
            }
            "tracks" | "foresight_tracks" => {
                decode(&id, &metadata.parameters, &data).map(|t| logger.tracks(&t))
            }
            "action" => decode(&id, &metadata.parameters, &data).map(|a| logger.action(&a)),
            "proprio" => decode(&id, &metadata.parameters, &data).map(|p| logger.proprio(&p)),
            "episode" => decode(&id, &metadata.parameters, &data).map(|e| logger.episode(&e)),
            _ => Ok(Ok(())),
        };
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                skipped += 1;
                node.log_warn(&format!("viewer: could not log `{id}`: {e}"));
            }
            Err(e) => {
                skipped += 1;
                node.log_warn(&format!("viewer: skipped bad input: {e}"));
            }
        }
        timings.add("busy", started.elapsed());
    }
    logger.finish()?;
    println!(
        "viewer: wrote {} ({skipped} inputs skipped)",
        args.out.display()
    );
    timings.print("viewer");
    Ok(())
}
