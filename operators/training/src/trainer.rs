//! The training loop: batches from [`Prepared`], the paper's loss, AdamW with
//! warm-up and cosine decay, global-norm clipping, a seed, a progress bar with
//! the losses, per-term curves (`losses.csv`, `losses.png`), the action error at
//! inference every `eval_every` steps (`eval.csv`), and checkpoints
//! (`model.safetensors`, `config.yaml`, `normalization.json`,
//! `optimizer.safetensors`, `train_state.json`) that `resume` continues from.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use foresight_model::loss::{
    LossTerms, bce_with_logits, kl_standard_normal, mse, smooth_l1, total,
};
use foresight_model::processor::Normalizer;
use foresight_model::schedule::{WarmupCosine, clip_grad_norm};
use foresight_model::{Config, Policy, checkpoint};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng, rngs::StdRng};
use serde::{Deserialize, Serialize};

use crate::batch::{Batch, make_batch};
use crate::optim::{AdamW, AdamWConfig};
use crate::plot::plot_losses;
use crate::{Prepared, TrainError};

/// Settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    /// Optimiser steps in all.
    pub steps: usize,
    /// Samples per step.
    pub batch_size: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// Warm-up steps.
    pub warmup: usize,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Global gradient-norm limit.
    pub clip: f64,
    /// Seed of sampling, shifts and CVAE noise.
    pub seed: u64,
    /// Steps between checkpoints (and at the end).
    pub save_every: usize,
    /// Steps between evaluations of the action error at inference on the training
    /// windows (`eval.csv`); 0: none.
    #[serde(default)]
    pub eval_every: usize,
}

/// The losses of one step, as written to `losses.csv`.
pub const COLUMNS: [&str; 10] = [
    "step",
    "lr",
    "total",
    "arm",
    "gripper",
    "kl",
    "depth",
    "future",
    "flow",
    "grad_norm",
];

/// Where a run stands (`train_state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrainState {
    step: usize,
    options: TrainOptions,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// Steps run in this call.
    pub steps: usize,
    /// Seconds of training (preparation excluded).
    pub seconds: f64,
    /// Samples per second.
    pub samples_per_s: f64,
    /// The last logged row.
    pub last: Vec<f64>,
    /// (step, training seconds) at which the evaluated action error first fell to a
    /// tenth of its value before training (fresh runs with `eval_every`).
    pub tenfold: Option<(usize, f64)>,
}

/// Masked MSE of flow predictions.
fn flow_loss(pred: &Tensor, target: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
    let sq = (pred - target)?.sqr()?.broadcast_mul(mask)?;
    let coords = pred.dim(3)? as f64;
    let count = (mask.sum_all()? * coords)?.maximum(1.0)?;
    sq.sum_all()? / count
}

/// Standard-normal noise from the run's own generator (Box–Muller), so a seed
/// reproduces a run.
fn normal(rng: &mut StdRng, shape: (usize, usize), dev: &Device) -> candle_core::Result<Tensor> {
    let n = shape.0 * shape.1;
    let v: Vec<f32> = (0..n)
        .map(|_| {
            let (u1, u2): (f32, f32) = (rng.random_range(1e-7..1.0), rng.random());
            (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
        })
        .collect();
    Tensor::from_vec(v, shape, dev)
}

/// Redraw every randomly initialised parameter from the run's seed, as candle
/// drew it (candle's CPU generator cannot be seeded): a linear layer's weight
/// N(0, 2/fan_in) and bias U(±1/√fan_in) (candle-nn's defaults), an embedding
/// N(0, 1), learned queries and latents N(0, 0.02²). Constant parameters (layer
/// norms) stay as they are.
fn reseed(varmap: &VarMap, seed: u64, dev: &Device) -> Result<(), TrainError> {
    let data = varmap
        .data()
        .lock()
        .map_err(|_| TrainError::Data("poisoned var map".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5EED);
    for name in names {
        let var = &data[name];
        let t = var.as_tensor();
        let flat = t.flatten_all()?;
        let (lo, hi) = (
            flat.min(0)?.to_scalar::<f32>()?,
            flat.max(0)?.to_scalar::<f32>()?,
        );
        if lo == hi {
            continue;
        }
        let n = t.elem_count();
        let sibling = name
            .strip_suffix(".bias")
            .and_then(|stem| data.get(&format!("{stem}.weight")))
            .map(|w| w.as_tensor().dims().to_vec());
        let fresh = match (t.dims(), sibling) {
            (_, Some(w)) if w.len() == 2 => {
                let bound = 1.0 / (w[1] as f32).sqrt();
                let v: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
                Tensor::from_vec(v, t.shape(), dev)?
            }
            (&[_, fan_in], _) if name.ends_with(".weight") && !name.ends_with("wpe.weight") => {
                (normal(&mut rng, (1, n), dev)? * (2.0 / fan_in as f64).sqrt())?
                    .reshape(t.shape())?
            }
            _ => {
                let std = if name.ends_with("wpe.weight") {
                    1.0
                } else {
                    0.02
                };
                (normal(&mut rng, (1, n), dev)? * std)?.reshape(t.shape())?
            }
        };
        var.set(&fresh)?;
    }
    Ok(())
}

/// The loss terms of a batch; `sample` uses the CVAE posterior (training).
pub fn loss_terms(
    policy: &Policy,
    batch: &Batch,
    noise: Option<&Tensor>,
) -> candle_core::Result<LossTerms> {
    let cfg = policy.config();
    let training = noise.map(|n| (&batch.chunk, n));
    let out = policy.forward(&batch.input, true, training)?;
    let act = out.action.ok_or_else(|| {
        candle_core::Error::Msg(
            "pretraining configs have no action head; `foresight train` needs one".into(),
        )
    })?;
    let arm_t = batch.chunk.narrow(2, 0, cfg.arm_dims)?;
    let grip_t = batch.chunk.narrow(2, cfg.arm_dims, 1)?.squeeze(2)?;
    let kl = match &act.posterior {
        Some((mu, logvar)) => kl_standard_normal(mu, logvar)?,
        None => Tensor::new(0f32, batch.chunk.device())?,
    };
    let pair = |p: &Option<Tensor>, t: &Option<Tensor>| -> candle_core::Result<Option<Tensor>> {
        match (p, t) {
            (Some(p), Some(t)) => Ok(Some(mse(p, t)?)),
            _ => Ok(None),
        }
    };
    let flow = match (&out.flow, &batch.flow) {
        (Some(p), Some((t, m))) => Some(flow_loss(p, t, m)?),
        _ => None,
    };
    Ok(LossTerms {
        depth: pair(&out.depth, &batch.depth)?,
        future: pair(&out.future, &batch.future)?,
        flow,
        arm: smooth_l1(&act.arm, &arm_t)?,
        gripper: bce_with_logits(&act.gripper_logits, &grip_t)?,
        kl,
    })
}

fn scalar(t: &Option<Tensor>) -> Result<f64, TrainError> {
    Ok(match t {
        Some(t) => t.to_scalar::<f32>()? as f64,
        None => f64::NAN,
    })
}

/// Save weights, config, statistics, optimiser and state; files land whole
/// (written beside, then renamed).
fn save_all(
    out: &Path,
    cfg: &Config,
    varmap: &VarMap,
    norm: &Normalizer,
    opt: &AdamW,
    state: &TrainState,
) -> Result<(), TrainError> {
    let tmp = out.join(".saving");
    checkpoint::save(&tmp, cfg, varmap, norm.stats())?;
    opt.save(&tmp.join("optimizer.safetensors"))?;
    let json = serde_json::to_string_pretty(state).map_err(|e| TrainError::Data(e.to_string()))?;
    std::fs::write(tmp.join("train_state.json"), json).map_err(|e| TrainError::io(&tmp, e))?;
    for f in [
        "model.safetensors",
        "config.yaml",
        "normalization.json",
        "optimizer.safetensors",
        "train_state.json",
    ] {
        std::fs::rename(tmp.join(f), out.join(f)).map_err(|e| TrainError::io(&out.join(f), e))?;
    }
    std::fs::remove_dir(&tmp).map_err(|e| TrainError::io(&tmp, e))
}

/// Train `cfg` on `data` into `out`; with `resume`, continue the run saved there.
/// GR-MG's schedule for a run: warm-up, then cosine to 1 % of the peak.
/// (`floor` is a fraction of the peak, not a learning rate.)
pub fn schedule(opts: &TrainOptions) -> WarmupCosine {
    WarmupCosine {
        peak_lr: opts.lr,
        warmup_steps: opts.warmup,
        total_steps: opts.steps,
        floor: 0.01,
    }
}

pub fn train(
    cfg: &Config,
    data: &Prepared,
    opts: &TrainOptions,
    out: &Path,
    resume: bool,
    dev: &Device,
) -> Result<TrainReport, TrainError> {
    std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    let varmap = VarMap::new();
    let policy = Policy::new(
        cfg,
        VarBuilder::from_varmap(&varmap, candle_core::DType::F32, dev),
    )?;
    let norm = Normalizer::new(cfg, data.stats.clone())?;
    let vars: Vec<(String, candle_core::Var)> = varmap
        .data()
        .lock()
        .map_err(|_| TrainError::Data("poisoned var map".into()))?
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let mut opt = AdamW::new(
        vars,
        AdamWConfig {
            weight_decay: opts.weight_decay,
            ..Default::default()
        },
    )?;
    if !resume {
        reseed(&varmap, opts.seed, dev)?;
    }
    let csv_path = out.join("losses.csv");
    let mut rows: Vec<Vec<f64>> = Vec::new();
    if resume {
        checkpoint::load_weights(&out.join("model.safetensors"), &varmap, dev)?;
        opt.load(&out.join("optimizer.safetensors"))?;
        rows = crate::plot::read_csv(&csv_path)?
            .into_iter()
            .filter(|r| (r[0] as usize) <= opt.step)
            .collect();
    } else if out.join("model.safetensors").exists() {
        return Err(TrainError::Data(format!(
            "{} already holds a checkpoint; pass --resume to continue it or choose another --out",
            out.display()
        )));
    }
    let mut csv = std::fs::File::create(&csv_path).map_err(|e| TrainError::io(&csv_path, e))?;
    writeln!(csv, "{}", COLUMNS.join(",")).map_err(|e| TrainError::io(&csv_path, e))?;
    for r in &rows {
        let line: Vec<String> = r.iter().map(|v| v.to_string()).collect();
        writeln!(csv, "{}", line.join(",")).map_err(|e| TrainError::io(&csv_path, e))?;
    }
    let schedule = schedule(opts);
    let n_windows = data.windows.windows.len();
    if n_windows == 0 {
        return Err(TrainError::Data(format!(
            "no window of {} steps in the sessions",
            cfg.history
        )));
    }
    let start = opt.step;
    let eval_path = out.join("eval.csv");
    let mut eval_seconds = 0.0;
    let mut initial_error = None;
    let mut tenfold = None;
    let evaluate = |step: usize, train_s: f64| -> Result<f64, TrainError> {
        let (arm, grip) = action_error(&policy, data, dev)?;
        let fresh = !eval_path.exists();
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&eval_path)
            .map_err(|e| TrainError::io(&eval_path, e))?;
        if fresh {
            writeln!(f, "step,train_seconds,arm_error,gripper_agreement")
                .map_err(|e| TrainError::io(&eval_path, e))?;
        }
        writeln!(f, "{step},{train_s},{arm},{grip}").map_err(|e| TrainError::io(&eval_path, e))?;
        Ok(arm)
    };
    if opts.eval_every > 0 && !resume {
        let _ = std::fs::remove_file(&eval_path);
        initial_error = Some(evaluate(0, 0.0)?);
    }
    let pb = ProgressBar::new(opts.steps as u64);
    pb.set_style(
        ProgressStyle::with_template("train [{bar:30}] {pos}/{len} {elapsed}<{eta} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_position(start as u64);
    let began = Instant::now();
    let vars = opt.vars();
    let mut last = Vec::new();
    for step in start..opts.steps {
        // One generator per step: a resumed run draws what the full run would have.
        let mut rng =
            StdRng::seed_from_u64(opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ step as u64);
        let idx: Vec<usize> = (0..opts.batch_size)
            .map(|_| rng.random_range(0..n_windows))
            .collect();
        let shifts: Vec<usize> = (0..opts.batch_size)
            .map(|_| rng.random_range(0..data.shifts.len()))
            .collect();
        let batch = make_batch(data, cfg, &norm, &idx, &shifts, &mut rng, dev)?;
        let noise = normal(&mut rng, (opts.batch_size, cfg.cvae.latent), dev)?;
        let terms = loss_terms(&policy, &batch, Some(&noise))?;
        let loss = total(&terms, &cfg.loss, cfg.variant)?;
        let mut grads = loss.backward()?;
        let grad_norm = clip_grad_norm(&vars, &mut grads, opts.clip)?;
        let lr = schedule.lr(step);
        opt.step(&grads, lr)?;
        let row = vec![
            (step + 1) as f64,
            lr,
            loss.to_scalar::<f32>()? as f64,
            terms.arm.to_scalar::<f32>()? as f64,
            terms.gripper.to_scalar::<f32>()? as f64,
            terms.kl.to_scalar::<f32>()? as f64,
            scalar(&terms.depth)?,
            scalar(&terms.future)?,
            scalar(&terms.flow)?,
            grad_norm,
        ];
        if !row[2].is_finite() {
            return Err(TrainError::Data(format!(
                "step {}: the loss is {}; lower --lr",
                step + 1,
                row[2]
            )));
        }
        let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        writeln!(csv, "{}", line.join(",")).map_err(|e| TrainError::io(&csv_path, e))?;
        pb.set_message(format!(
            "loss {:.4} arm {:.4} grip {:.3} depth {:.3} future {:.3} flow {:.5}",
            row[2], row[3], row[4], row[6], row[7], row[8]
        ));
        pb.inc(1);
        rows.push(row.clone());
        last = row;
        if opts.eval_every > 0 && (step + 1) % opts.eval_every == 0 {
            let t = Instant::now();
            let train_s = began.elapsed().as_secs_f64() - eval_seconds;
            let err = evaluate(step + 1, train_s)?;
            if let (Some(first), None) = (initial_error, tenfold)
                && err <= first / 10.0
            {
                tenfold = Some((step + 1, train_s));
                pb.println(format!(
                    "action error {err:.4} is a tenth of the untrained {first:.4} at step {} ({train_s:.1} s of training)",
                    step + 1
                ));
            }
            eval_seconds += t.elapsed().as_secs_f64();
        }
        if (step + 1) % opts.save_every.max(1) == 0 || step + 1 == opts.steps {
            csv.flush().map_err(|e| TrainError::io(&csv_path, e))?;
            save_all(
                out,
                cfg,
                &varmap,
                &norm,
                &opt,
                &TrainState {
                    step: step + 1,
                    options: opts.clone(),
                },
            )?;
            keep_checkpoint(out, step + 1)?;
            if let Err(e) = plot_losses(&rows, &out.join("losses.png")) {
                pb.println(format!("warning: no loss plot: {e}"));
            }
        }
    }
    pb.finish();
    let seconds = began.elapsed().as_secs_f64() - eval_seconds;
    let steps = opts.steps.saturating_sub(start);
    Ok(TrainReport {
        steps,
        seconds,
        samples_per_s: (steps * opts.batch_size) as f64 / seconds.max(1e-9),
        last,
        tenfold,
    })
}

/// Copy the checkpoint just saved to `out/checkpoints/step-N/` (a folder the
/// policy node and `foresight eval` load), so that the best of a run's
/// checkpoints can be chosen afterwards on the validation seeds.
fn keep_checkpoint(out: &Path, step: usize) -> Result<(), TrainError> {
    let dir = out.join("checkpoints").join(format!("step-{step}"));
    std::fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
    for f in checkpoint_files(out) {
        let to = dir.join(f.file_name().unwrap_or_default());
        std::fs::copy(&f, &to).map_err(|e| TrainError::io(&to, e))?;
    }
    Ok(())
}

/// The checkpoint files a run writes.
pub fn checkpoint_files(out: &Path) -> Vec<PathBuf> {
    ["model.safetensors", "config.yaml", "normalization.json"]
        .iter()
        .map(|f| out.join(f))
        .collect()
}

/// Offline action error of a policy at inference (z = 0, no shift) over every
/// window of `data`: SmoothL1 of the normalised arm chunk and the share of
/// gripper commands that match.
pub fn action_error(
    policy: &Policy,
    data: &Prepared,
    dev: &Device,
) -> Result<(f64, f64), TrainError> {
    let cfg = policy.config();
    let norm = Normalizer::new(cfg, data.stats.clone())?;
    let n = data.windows.windows.len();
    let (mut arm_sum, mut grip_hits, mut grip_count) = (0.0, 0.0, 0.0);
    let mut rng = StdRng::seed_from_u64(0);
    for chunk in (0..n).collect::<Vec<_>>().chunks(32) {
        let shifts = vec![0; chunk.len()];
        let batch = make_batch(data, cfg, &norm, chunk, &shifts, &mut rng, dev)?;
        let out = policy.forward(&batch.input, false, None)?;
        let act = out
            .action
            .ok_or_else(|| TrainError::Data("the policy has no action head".into()))?;
        let arm_t = batch.chunk.narrow(2, 0, cfg.arm_dims)?;
        arm_sum += smooth_l1(&act.arm, &arm_t)?.to_scalar::<f32>()? as f64 * chunk.len() as f64;
        let grip_t = batch.chunk.narrow(2, cfg.arm_dims, 1)?.squeeze(2)?;
        let hits = act
            .gripper_logits
            .gt(0.0)?
            .to_dtype(candle_core::DType::F32)?
            .eq(&grip_t)?;
        grip_hits += hits
            .to_dtype(candle_core::DType::F32)?
            .sum_all()?
            .to_scalar::<f32>()? as f64;
        grip_count += hits.elem_count() as f64;
    }
    Ok((arm_sum / n.max(1) as f64, grip_hits / grip_count.max(1.0)))
}
