//! `camera`: the source of the graph. With `--source replay` it plays a recorded
//! session back: every lossless message goes out on the output named like its
//! recorded topic (`frames`, `proprio`, `episode`, ...), with its original payload,
//! metadata and timestamps.
//!
//! Pacing: `recorded` keeps the recorded inter-message timing (scaled by `--speed`);
//! `ack` sends as fast as the graph takes it, never more than `--window` frames
//! ahead of the `ack` input (the recorder's count of frames written), so nothing is
//! dropped; `max` sends without waiting (slow consumers may drop messages).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use std::sync::mpsc::{Receiver, RecvTimeoutError};

use dora_node_api::{DoraNode, Event};
use eyre::{Context, bail};
use foresight_node_kit::{event_channel, send_array};
use foresight_recording::Session;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Source {
    /// Play an MCAP session.
    Replay,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Pace {
    /// Recorded timing, scaled by --speed.
    Recorded,
    /// As fast as the `ack` input allows.
    Ack,
    /// No waiting at all.
    Max,
}

/// Settings (the `args:` of the node in the dataflow YAML).
#[derive(Debug, Parser)]
#[command(
    name = "camera",
    about = "Camera source node of the 3D Foresight graph"
)]
struct Args {
    /// Where frames come from.
    #[arg(long, value_enum, default_value = "replay")]
    source: Source,
    /// The session to replay.
    #[arg(long, default_value = "recordings/pick-place-v3.mcap")]
    session: PathBuf,
    /// How to pace the replay.
    #[arg(long, value_enum, default_value = "ack")]
    pace: Pace,
    /// Playback speed factor for `--pace recorded`.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Frames in flight for `--pace ack`.
    #[arg(long, default_value_t = 4)]
    window: u64,
    /// The topic whose messages count as frames for `--pace ack`.
    #[arg(long, default_value = "frames")]
    frame_topic: String,
    /// Replay only these topics (comma separated; default: every lossless topic).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Seconds to wait for the last acks before giving up.
    #[arg(long, default_value_t = 30.0)]
    ack_timeout_s: f64,
}

/// What the event loop saw while waiting.
enum Wait {
    Ready,
    Stopped,
}

struct Acks {
    acked: u64,
    events: Receiver<Event>,
}

impl Acks {
    /// Handle events for up to `timeout`; `Stopped` on a stop or a closed stream.
    fn poll(&mut self, timeout: Duration) -> Wait {
        match self.events.recv_timeout(timeout) {
            Ok(Event::Input { id, data, .. }) if id.as_str() == "ack" => {
                if let Some(n) = dora_node_api::into_vec::<u64>(&data)
                    .ok()
                    .and_then(|v| v.last().copied())
                {
                    self.acked = self.acked.max(n);
                }
                Wait::Ready
            }
            Ok(Event::Stop(_)) | Err(RecvTimeoutError::Disconnected) => Wait::Stopped,
            Ok(_) | Err(RecvTimeoutError::Timeout) => Wait::Ready,
        }
    }

    /// Handle every event already waiting, without blocking.
    fn drain(&mut self) -> Wait {
        while let Ok(event) = self.events.try_recv() {
            match event {
                Event::Input { id, data, .. } if id.as_str() == "ack" => {
                    if let Some(n) = dora_node_api::into_vec::<u64>(&data)
                        .ok()
                        .and_then(|v| v.last().copied())
                    {
                        self.acked = self.acked.max(n);
                    }
                }
                Event::Stop(_) => return Wait::Stopped,
                _ => {}
            }
        }
        Wait::Ready
    }
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    if !(args.speed > 0.0 && args.speed.is_finite()) {
        bail!("--speed {} must be a positive number", args.speed);
    }
    let session = Session::open(&args.session).wrap_err_with(|| {
        format!(
            "camera: cannot replay {}; record one with `dora run dataflows/collect.yml`",
            args.session.display()
        )
    })?;
    if let Some(d) = &session.damage {
        eprintln!(
            "camera: warning: {} is damaged at byte {} ({}); replaying the {} messages before it",
            args.session.display(),
            d.offset,
            d.reason,
            session.messages.len()
        );
    }
    let messages: Vec<_> = session
        .messages
        .iter()
        .filter(|m| m.is_lossless() && (args.topics.is_empty() || args.topics.contains(&m.topic)))
        .collect();
    if messages.is_empty() {
        bail!(
            "{}: no lossless messages to replay (topics filter: {:?})",
            args.session.display(),
            args.topics
        );
    }
    let (mut node, events) = DoraNode::init_from_env()?;
    if args.pace == Pace::Ack
        && !node
            .node_config()
            .inputs
            .keys()
            .any(|k| k.as_str() == "ack")
    {
        bail!(
            "camera: --pace ack needs an input `ack` wired to the recorder (`ack: recorder/ack`); \
             add it to the dataflow or use --pace recorded or --pace max"
        );
    }
    let mut acks = Acks {
        acked: 0,
        events: event_channel(events),
    };
    let mut frames_sent = 0u64;
    let started = Instant::now();
    let t0 = messages[0].log_time_ns;
    for m in &messages {
        match args.pace {
            Pace::Ack if m.topic == args.frame_topic => {
                while frames_sent >= acks.acked + args.window {
                    if let Wait::Stopped = acks.poll(Duration::from_millis(100)) {
                        return Ok(());
                    }
                }
            }
            Pace::Recorded => {
                let due = Duration::from_nanos(
                    ((m.log_time_ns.saturating_sub(t0)) as f64 / args.speed) as u64,
                );
                while let Some(left) = due.checked_sub(started.elapsed()) {
                    if let Wait::Stopped = acks.poll(left.min(Duration::from_millis(50))) {
                        return Ok(());
                    }
                    if left < Duration::from_millis(1) {
                        break;
                    }
                }
            }
            _ => {
                if let Wait::Stopped = acks.drain() {
                    return Ok(());
                }
            }
        }
        let (array, meta) = m.decode()?;
        send_array(&mut node, &m.topic, array, &meta)?;
        if m.topic == args.frame_topic {
            frames_sent += 1;
        }
    }
    if args.pace == Pace::Ack {
        let deadline = Instant::now() + Duration::from_secs_f64(args.ack_timeout_s);
        while acks.acked < frames_sent && Instant::now() < deadline {
            if let Wait::Stopped = acks.poll(Duration::from_millis(100)) {
                break;
            }
        }
        if acks.acked < frames_sent {
            eprintln!(
                "camera: only {} of {frames_sent} frames were acknowledged",
                acks.acked
            );
        }
    }
    let secs = started.elapsed().as_secs_f64();
    println!(
        "camera: replayed {} messages ({frames_sent} frames) from {} in {secs:.2} s ({:.1} frames/s)",
        messages.len(),
        args.session.display(),
        frames_sent as f64 / secs.max(1e-9)
    );
    Ok(())
}
