//! `foresight`: the command line of the 3D Foresight project.
//!
//! - `foresight inspect SESSION` — topics, message counts, episodes, cameras and
//!   damage of an MCAP session.
//! - `foresight dump SESSION TOPIC` — one line per message of a topic.
//! - `foresight train --config small --data SESSION... --out DIR` — train the
//!   policy (checkpoint, `losses.csv`, `losses.png`; `--resume` continues).
//! - `foresight collect --tasks T1,T2 --episodes N --seed S --out DIR` — successful
//!   expert demonstrations from Meta-World, one MCAP per task (resumable).
//! - `foresight eval --checkpoint DIR --tasks T1,T2 --episodes N --seed S --out DIR` —
//!   closed-loop success rates through the real graph; `eval.json` (resumable).
//! - `foresight bench graph` — collection and replay rates, latency, bottleneck.
//! - `foresight bench model` — policy step latency, aux heads on and off.
//! - `foresight compare A B` — whether two sessions hold the same lossless payloads,
//!   topic by topic (a replay re-recorded must match its original byte for byte).

mod bench;
mod bench_model;
mod bench_torch;
mod compare;
mod inspect;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "foresight",
    version,
    about = "3D Foresight on dora: sessions, benchmarks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Summarise a session: topics, counts, episodes, cameras, damage.
    Inspect {
        /// The MCAP session.
        session: PathBuf,
    },
    /// List the messages of one topic: time, episode, step and metadata keys.
    Dump {
        /// The MCAP session.
        session: PathBuf,
        /// The topic to list.
        topic: String,
    },
    /// Train the policy on MCAP sessions (checkpoint, loss curves, resume).
    Train(train::TrainArgs),
    /// Collect successful Meta-World expert demonstrations, one MCAP per task.
    Collect(foresight::collect::CollectArgs),
    /// Closed-loop evaluation on Meta-World: success rates with Wilson intervals.
    Eval(foresight::eval::EvalArgs),
    /// Benchmarks (programs, not tests): see README, Benchmarks.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Compare the lossless payloads of two sessions topic by topic.
    Compare {
        /// The original session.
        a: PathBuf,
        /// The session to check against it.
        b: PathBuf,
        /// Compare only these topics (comma separated; default: all of A's).
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Collection and replay rates, per-hop latency, bottleneck, recorder rate.
    Graph {
        /// Image sizes to measure (square, both cameras).
        #[arg(long, value_delimiter = ',', default_value = "128,224")]
        resolutions: Vec<u32>,
        /// Episodes collected per resolution.
        #[arg(long, default_value_t = 3)]
        episodes: usize,
    },
    /// Policy step latency with and without the aux heads (random weights).
    Model {
        /// Config preset: `paper` or `small`.
        #[arg(long, default_value = "small")]
        config: String,
        /// Timed steps.
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Folder of the frozen encoders' weights.
        #[arg(long, default_value = "models")]
        models: PathBuf,
        /// Python with torch for the PyTorch reference (default: .venv-bench/bin/python
        /// when it exists).
        #[arg(long)]
        torch: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect { session } => inspect::run(&session),
        Command::Compare { a, b, topics } => compare::run(&a, &b, &topics),
        Command::Dump { session, topic } => inspect::dump(&session, &topic),
        Command::Train(args) => train::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Collect(args) => foresight::collect::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Eval(args) => foresight::eval::run(&args).map(|_| ExitCode::SUCCESS),
        Command::Bench {
            which:
                BenchCommand::Graph {
                    resolutions,
                    episodes,
                },
        } => bench::graph(&resolutions, episodes).map(|()| ExitCode::SUCCESS),
        Command::Bench {
            which:
                BenchCommand::Model {
                    config,
                    steps,
                    models,
                    torch,
                },
        } => {
            let default = PathBuf::from(".venv-bench/bin/python");
            let torch = torch.or_else(|| default.exists().then_some(default));
            bench_model::run(&config, steps, &models, torch.as_deref()).map(|()| ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("foresight: {e:#}");
            ExitCode::FAILURE
        }
    }
}
