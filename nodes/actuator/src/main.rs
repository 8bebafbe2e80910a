//! `actuator`: input `action` (ActionChunk; row 0 of the newest chunk is executed)
//! and `tick` (a dora timer, the control clock); output `command` (an ActionChunk
//! of one step, clamped to the limits). When no fresh action arrived within
//! `--deadline-ms` it sends one hold command (zero arm motion, last gripper).
//! `--mode sim` sends commands to the simulator (wire `command` to its `action`);
//! `--mode log` also prints every command. Bad input holds; the node never panics.

use std::time::Instant;

use clap::{Parser, ValueEnum};
use dora_node_api::{DoraNode, Event};
use foresight_actuation::{Actuator, Command, Limits};
use foresight_msgs::{ActionChunk, Header};
use foresight_node_kit::{decode, send};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Forward commands to the simulator.
    Sim,
    /// Forward and print every command.
    Log,
}

#[derive(Debug, Parser)]
#[command(name = "actuator", about = "Actuator node of the 3D Foresight graph")]
struct Args {
    /// Where commands go.
    #[arg(long, value_enum, default_value = "sim")]
    mode: Mode,
    /// Lower bound per action dimension (arm dims, then gripper).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "-1,-1,-1,-1",
        allow_hyphen_values = true
    )]
    min: Vec<f32>,
    /// Upper bound per action dimension.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1,1,1,1",
        allow_hyphen_values = true
    )]
    max: Vec<f32>,
    /// Hold when the newest action is older than this, milliseconds.
    #[arg(long, default_value_t = 500)]
    deadline_ms: u64,
    /// Gripper command until the first action.
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    initial_gripper: f32,
}

fn main() -> eyre::Result<()> {
    let args = Args::parse();
    let limits = Limits::new(args.min.clone(), args.max.clone())?;
    let arm_dims = limits.min.len().saturating_sub(1);
    let mut actuator = Actuator::new(limits, args.deadline_ms * 1_000_000, args.initial_gripper);
    let (mut node, mut events) = DoraNode::init_from_env()?;
    let clock = Instant::now();
    let mut last_header = Header::default();
    let (mut executed, mut holds, mut rejected, mut clamped_total) = (0u64, 0u64, 0u64, 0u64);
    while let Some(event) = events.recv() {
        let now = clock.elapsed().as_nanos() as u64;
        let command = match event {
            Event::Input { id, metadata, data } if id.as_str() == "action" => {
                match decode::<ActionChunk>(&id, &metadata.parameters, &data) {
                    Ok(chunk) => actuator.on_chunk(&chunk, now),
                    Err(e) => {
                        rejected += 1;
                        Some(actuator.on_undecodable(e.to_string()))
                    }
                }
            }
            Event::Input { id, .. } if id.as_str() == "tick" => actuator.on_tick(now),
            // After a stop, dora still yields the inputs it had queued, then ends
            // the stream: keep reading so none of them is lost.
            Event::Stop(_) => None,
            _ => None,
        };
        let Some(command) = command else { continue };
        let header = match &command {
            Command::Execute {
                header, clamped, ..
            } => {
                executed += 1;
                clamped_total += *clamped as u64;
                *header
            }
            Command::Hold { reason, .. } => {
                holds += 1;
                node.log_warn(&format!("actuator: holding ({reason:?})"));
                last_header
            }
        };
        last_header = header;
        if args.mode == Mode::Log {
            println!(
                "actuator: step {} of episode {}: {:?}",
                header.step,
                header.episode,
                command.action()
            );
        }
        let out = ActionChunk {
            header,
            arm_dims,
            values: command.action().to_vec(),
        };
        send(&mut node, "command", &out)?;
    }
    println!(
        "actuator: {executed} actions executed ({clamped_total} values clamped), {holds} holds, {rejected} rejected"
    );
    Ok(())
}
