//! The PyTorch side of `foresight bench model`: the same step, weights and inputs
//! in `scripts/bench_torch.py`, run in the same benchmark call. The weights and
//! inputs go to a temporary folder; the script prints its timing and the largest
//! difference from candle's action output, which must be small for the timing to
//! count.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use candle_core::{Device, Tensor};
use candle_nn::VarMap;
use eyre::{Result, WrapErr, bail};
use foresight_model::nn::mask_bias;
use foresight_model::{Config, TokenKind, TokenLayout, attention_mask};

/// What the reference measured.
#[derive(Debug, serde::Deserialize)]
pub struct TorchTiming {
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_abs_diff: f64,
    pub torch: String,
    pub threads: usize,
}

/// Everything the script needs beyond the weights.
pub struct StepInputs<'a> {
    pub language: &'a Tensor,
    pub newest: &'a Tensor,
    pub cached: &'a [Tensor],
    pub proprio: &'a Tensor,
    pub start_px: &'a Tensor,
    pub arm: &'a Tensor,
    pub gripper: &'a Tensor,
}

/// Run the reference with `python` for `iters` steps.
pub fn run(
    python: &Path,
    cfg: &Config,
    varmap: &VarMap,
    x: &StepInputs,
    iters: usize,
) -> Result<TorchTiming> {
    let dir = tempfile::tempdir()?;
    varmap.save(dir.path().join("model.safetensors"))?;
    // The node's inference sequence: every input token, then the last step's flow
    // and action queries (what `Policy::forward` runs with the aux heads off).
    let layout = TokenLayout::new(cfg);
    let last = layout.steps - 1;
    let keep: Vec<usize> = (0..layout.len())
        .filter(|&i| {
            let (t, kind) = layout.token(i);
            kind.is_input()
                || (t == last && matches!(kind, TokenKind::FlowQuery | TokenKind::ActionQuery))
        })
        .collect();
    let n = keep.len();
    let full = attention_mask(&layout);
    let mask: Vec<bool> = keep
        .iter()
        .flat_map(|&i| keep.iter().map(move |&j| (i, j)))
        .map(|(i, j)| full[i * layout.len() + j])
        .collect();
    let dev = Device::Cpu;
    let (steps, on): (Vec<u32>, Vec<f32>) = keep
        .iter()
        .map(|&i| {
            let (t, kind) = layout.token(i);
            if kind.is_input() {
                (t as u32, 1.0)
            } else {
                (0, 0.0)
            }
        })
        .unzip();
    let mut inputs: HashMap<String, Tensor> = HashMap::new();
    inputs.insert("language".into(), x.language.clone());
    inputs.insert("newest".into(), x.newest.clone());
    for (i, c) in x.cached.iter().enumerate() {
        inputs.insert(format!("cached.{i}"), c.clone());
    }
    inputs.insert("proprio".into(), x.proprio.clone());
    inputs.insert("start_px".into(), x.start_px.clone());
    inputs.insert("mask_bias".into(), mask_bias(&mask, n, &dev)?);
    inputs.insert("pos_steps".into(), Tensor::from_vec(steps, n, &dev)?);
    inputs.insert("pos_on".into(), Tensor::from_vec(on, n, &dev)?);
    inputs.insert("candle_arm".into(), x.arm.clone());
    inputs.insert("candle_gripper".into(), x.gripper.clone());
    candle_core::safetensors::save(&inputs, dir.path().join("inputs.safetensors"))?;
    let meta = serde_json::json!({
        "history": cfg.history, "views": cfg.active_views(), "image_size": cfg.image_size,
        "arm_dims": cfg.arm_dims, "layers": cfg.layers, "heads": cfg.heads,
        "resampler_depth": cfg.resampler.depth, "resampler_heads": cfg.resampler.heads,
        "resampler_head_dim": cfg.resampler.head_dim, "latent": cfg.cvae.latent,
        "cvae_blocks": cfg.cvae.blocks, "cvae_heads": cfg.cvae.heads,
        "action_chunk": cfg.action_chunk, "action_index": n - 1,
        "threads": candle_core::utils::get_num_threads(),
    });
    std::fs::write(dir.path().join("meta.json"), meta.to_string())?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bench_torch.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(dir.path())
        .arg(iters.to_string())
        .output()
        .wrap_err_with(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        bail!(
            "{} {} failed:\n{}",
            python.display(),
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let line = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(line.trim())
        .wrap_err_with(|| format!("reading the reference's output: {line}"))
}
