//! `foresight train`: prepare the sessions, train, report.

use std::path::{Path, PathBuf};

use candle_core::Device;
use eyre::{Result, WrapErr};
use foresight_model::Config;
use foresight_training::{DataSpec, TrainOptions, prepare, train};

/// Command-line settings of a run.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Model config: a preset name (`small`, `paper`) or a YAML file.
    #[arg(long, default_value = "small")]
    pub config: String,
    /// MCAP sessions to train on.
    #[arg(long, num_args = 1.., required = true)]
    pub data: Vec<PathBuf>,
    /// Output folder (checkpoint, losses.csv, losses.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run saved in --out.
    #[arg(long)]
    pub resume: bool,
    /// Optimiser steps in all.
    #[arg(long, default_value_t = 600)]
    pub steps: usize,
    /// Samples per step.
    #[arg(long, default_value_t = 16)]
    pub batch_size: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Warm-up steps.
    #[arg(long, default_value_t = 30)]
    pub warmup: usize,
    /// AdamW weight decay.
    #[arg(long, default_value_t = 0.01)]
    pub weight_decay: f64,
    /// Gradient-norm clip.
    #[arg(long, default_value_t = 1.0)]
    pub clip: f64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Steps between checkpoints.
    #[arg(long, default_value_t = 100)]
    pub save_every: usize,
    /// Steps between evaluations of the action error at inference (eval.csv; 0: none).
    #[arg(long, default_value_t = 50)]
    pub eval_every: usize,
    /// Random-shift augmentation, pixels (0: off).
    #[arg(long, default_value_t = 4)]
    pub shift_px: i32,
    /// Cameras, main view first.
    #[arg(long, value_delimiter = ',', default_value = "corner,gripperPOV")]
    pub cameras: Vec<String>,
    /// Train on these episode indices only (default: all).
    #[arg(long, value_delimiter = ',')]
    pub episodes: Vec<i64>,
    /// Folder of the frozen encoders' weights (made by scripts/setup.sh).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
}

/// A preset name or a YAML file.
pub fn load_config(name: &str) -> Result<Config> {
    if Path::new(name).exists() {
        let text = std::fs::read_to_string(name).wrap_err_with(|| format!("reading {name}"))?;
        Ok(Config::from_yaml(&text).wrap_err_with(|| format!("in {name}"))?)
    } else {
        Ok(Config::preset(name)?)
    }
}

/// Run `foresight train`.
pub fn run(a: &TrainArgs) -> Result<()> {
    let cfg = load_config(&a.config)?;
    let dev = Device::Cpu;
    let sessions: Vec<&Path> = a.data.iter().map(PathBuf::as_path).collect();
    let spec = DataSpec {
        cameras: a.cameras.clone(),
        models_dir: a.models.clone(),
        shift_px: a.shift_px,
        episodes: a.episodes.clone(),
    };
    let t0 = std::time::Instant::now();
    let data = prepare(&cfg, &sessions, &spec, &dev)?;
    eprintln!(
        "prepared {} episodes, {} windows, {} shifts in {:.1} s",
        data.episodes.len(),
        data.windows.windows.len(),
        data.shifts.len(),
        t0.elapsed().as_secs_f64()
    );
    let opts = TrainOptions {
        steps: a.steps,
        batch_size: a.batch_size,
        lr: a.lr,
        warmup: a.warmup,
        weight_decay: a.weight_decay,
        clip: a.clip,
        seed: a.seed,
        save_every: a.save_every,
        eval_every: a.eval_every,
    };
    let report = train(&cfg, &data, &opts, &a.out, a.resume, &dev)?;
    println!(
        "trained {} steps in {:.1} s: {:.1} samples/s; last losses: total {:.4}, arm {:.4}, gripper {:.4}",
        report.steps,
        report.seconds,
        report.samples_per_s,
        report.last.get(2).copied().unwrap_or(f64::NAN),
        report.last.get(3).copied().unwrap_or(f64::NAN),
        report.last.get(4).copied().unwrap_or(f64::NAN),
    );
    if let Some((step, secs)) = report.tenfold {
        println!("the action error fell tenfold by step {step}, after {secs:.1} s of training");
    }
    println!(
        "checkpoint: {0}/model.safetensors, config.yaml, normalization.json; curves: {0}/losses.csv, {0}/losses.png",
        a.out.display()
    );
    Ok(())
}
