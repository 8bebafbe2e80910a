//! `foresight bench model`: one policy step on this CPU, measured side by side in
//! one run for a config preset (random weights: the cost does not depend on their
//! values):
//! - the step as the policy node runs it (the new frame's resampler, then the
//!   window over cached frame tokens, on frozen weights: the inference kernels),
//!   against the full pass that resamples all T frames every step, the same step
//!   on trainable weights (training's differentiable ops), with candle's fused
//!   layer norm and softmax, and with the aux heads on;
//! - the frozen encoder on a step's new frames (EfficientNet-Lite0 from `models/`,
//!   or the MAE ViT-B/16);
//! - FLOPs per step and the fraction of this CPU's matmul rate (candle's gemm on a
//!   1024³ product, timed in the same run) that the step reaches.

use std::path::Path;
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use foresight_model::checkpoint::frozen;
use foresight_model::efficientnet::{self, EfficientNetLite0};
use foresight_model::flops::step_flops;
use foresight_model::vit::{Vit, VitConfig};
use foresight_model::{Config, Policy, PolicyInput, VisionEncoder};

fn quantiles(mut ms: Vec<f64>) -> (f64, f64) {
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99))
}

/// p50 and p99 in ms of `iters` calls after one warm-up.
pub fn time(
    iters: usize,
    mut f: impl FnMut() -> candle_core::Result<()>,
) -> eyre::Result<(f64, f64)> {
    f()?;
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(quantiles(ms))
}

/// Random policy inputs of batch 1 for `patches` encoder patches per view.
pub fn random_input(
    cfg: &Config,
    patches: usize,
    dev: &Device,
) -> candle_core::Result<PolicyInput> {
    Ok(PolicyInput {
        language: Tensor::randn(0f32, 1.0, (1, cfg.language.width()), dev)?,
        vision: Tensor::randn(
            0f32,
            1.0,
            (1, cfg.history, cfg.views, 1 + patches, cfg.vision.width()),
            dev,
        )?,
        proprio: Tensor::randn(0f32, 1.0, (1, cfg.history, cfg.arm_dims + 1), dev)?,
        start_px: Tensor::rand(0f32, cfg.image_size as f32, (1, cfg.flow_points, 2), dev)?,
    })
}

/// Encoder patches per view for a config.
pub fn patches(cfg: &Config) -> usize {
    match cfg.vision {
        VisionEncoder::MaeVitB16 => VitConfig::mae_vit_b16().patches(),
        VisionEncoder::EfficientNetLite0 => efficientnet::tokens(cfg.image_size) - 1,
    }
}

/// GFLOP/s of candle's f32 gemm on a 1024³ product (the best of 5).
fn gemm_rate(dev: &Device) -> eyre::Result<f64> {
    let a = Tensor::randn(0f32, 1.0, (1024, 1024), dev)?;
    let b = Tensor::randn(0f32, 1.0, (1024, 1024), dev)?;
    let mut best = f64::INFINITY;
    for _ in 0..6 {
        let t = Instant::now();
        a.matmul(&b)?.sum_all()?.to_scalar::<f32>()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(2.0 * 1024f64.powi(3) / best / 1e9)
}

pub fn run(preset: &str, iters: usize, models: &Path, torch: Option<&Path>) -> eyre::Result<()> {
    let cfg = Config::preset(preset)?;
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let trainable = Policy::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev))?;
    // As the node loads a checkpoint: frozen weights, so the inference kernels run.
    let policy = Policy::new(&cfg, frozen(&varmap, &dev))?;
    let params: usize = varmap
        .all_vars()
        .iter()
        .map(|v| v.as_tensor().elem_count())
        .sum();
    let p = patches(&cfg);
    let x = random_input(&cfg, p, &dev)?;
    let layout = foresight_model::TokenLayout::new(&cfg);
    println!(
        "foresight bench model --config {preset}: {params} trainable parameters, {} backbone tokens, {iters} steps, {} threads",
        cfg.history * layout.per_step.len(),
        candle_core::utils::get_num_threads()
    );
    // The node's cache: every frame's tokens made once; a step adds one frame.
    let frames: Vec<Tensor> = (0..cfg.history)
        .map(|t| policy.frame_tokens(&x.vision.narrow(1, t, 1)?.squeeze(1)?))
        .collect::<candle_core::Result<_>>()?;
    let newest = x.vision.narrow(1, cfg.history - 1, 1)?.squeeze(1)?;
    let cached = |aux: bool| {
        let new = policy.frame_tokens(&newest)?;
        let mut window = frames[1..].to_vec();
        window.push(new);
        policy.forward_frames(&window, &x, aux, None).map(|_| ())
    };
    let (full50, full99) = time(iters, || policy.forward(&x, false, None).map(|_| ()))?;
    let (slow50, slow99) = time(iters, || cached(false))?;
    let (on50, on99) = time(iters, || cached(true))?;
    // The same step on the trainable weights: candle's differentiable ops (GELU
    // by `tanhf` per element, layer norm and softmax as chains of tensor ops).
    let (scalar50, scalar99) = time(iters, || {
        let new = trainable.frame_tokens(&newest)?;
        let mut window = frames[1..].to_vec();
        window.push(new);
        trainable
            .forward_frames(&window, &x, false, None)
            .map(|_| ())
    })?;
    // The policy node's `--fused-kernels`: fused layer norm and softmax (no backward).
    foresight_model::nn::fused_kernels(true);
    let (fused50, fused99) = time(iters, || cached(false))?;
    foresight_model::nn::fused_kernels(false);
    println!("  step, all T frames resampled, aux off: p50 {full50:8.2} ms  p99 {full99:8.2} ms");
    println!(
        "  the node's step (frame tokens cached):  p50 {slow50:8.2} ms  p99 {slow99:8.2} ms  ({:.2}x faster)",
        full50 / slow50
    );
    println!(
        "  the node's step, training's ops:        p50 {scalar50:8.2} ms  p99 {scalar99:8.2} ms  (the inference kernels are {:.2}x faster)",
        scalar50 / slow50
    );
    println!(
        "  the node's step, --fused-kernels:       p50 {fused50:8.2} ms  p99 {fused99:8.2} ms  ({:.2}x the default)",
        slow50 / fused50
    );
    println!(
        "  the node's step, aux heads on:          p50 {on50:8.2} ms  p99 {on99:8.2} ms  (aux costs {:+.2} ms)",
        on50 - slow50
    );
    let off50 = slow50.min(fused50);
    if let Some(python) = torch {
        let new = policy.frame_tokens(&newest)?;
        let mut window = frames[1..].to_vec();
        window.push(new);
        let act = policy
            .forward_frames(&window, &x, false, None)?
            .action
            .ok_or_else(|| eyre::eyre!("no action head"))?;
        let inputs = crate::bench_torch::StepInputs {
            language: &x.language,
            newest: &newest,
            cached: &frames[1..],
            proprio: &x.proprio,
            start_px: &x.start_px,
            arm: &act.arm,
            gripper: &act.gripper_logits,
        };
        let t = crate::bench_torch::run(python, &cfg, &varmap, &inputs, iters)?;
        println!(
            "  PyTorch {} ({} threads), same step, weights and inputs: p50 {:8.2} ms  p99 {:8.2} ms  (max |Δ action| {:.1e})",
            t.torch, t.threads, t.p50_ms, t.p99_ms, t.max_abs_diff
        );
        if t.max_abs_diff > 1e-3 {
            eyre::bail!(
                "the PyTorch reference disagrees with candle by {}: not the same model",
                t.max_abs_diff
            );
        }
        println!(
            "  ours (the faster kernels) / PyTorch, p50: {:.2} (below 1.0: candle is faster)",
            off50 / t.p50_ms
        );
    } else {
        println!(
            "  (no PyTorch reference: pass --torch PYTHON; scripts/setup-bench.sh makes .venv-bench)"
        );
    }
    let (enc50, enc99, enc_flops) = match cfg.vision {
        VisionEncoder::MaeVitB16 => {
            let vit_map = VarMap::new();
            let trainable_vit = Vit::new(
                VitConfig::mae_vit_b16(),
                VarBuilder::from_varmap(&vit_map, DType::F32, &dev),
            )?;
            let vit = Vit::new(VitConfig::mae_vit_b16(), frozen(&vit_map, &dev))?;
            let imgs = Tensor::randn(0f32, 1.0, (cfg.views, 3, 224, 224), &dev)?;
            let (a, b) = time(iters.min(10), || vit.forward(&imgs).map(|_| ()))?;
            let (scalar, _) = time(iters.min(10), || trainable_vit.forward(&imgs).map(|_| ()))?;
            println!(
                "  encoder with candle's scalar GELU (erf): p50 {scalar:8.2} ms  ({:.2}x the inference kernel's)",
                scalar / a
            );
            (a, b, cfg.views as u64 * VitConfig::mae_vit_b16().flops())
        }
        VisionEncoder::EfficientNetLite0 => {
            let net =
                EfficientNetLite0::load(&models.join("efficientnet-lite0.safetensors"), &dev)?;
            let s = cfg.image_size;
            let imgs = Tensor::randn(0f32, 1.0, (cfg.views, 3, s, s), &dev)?;
            let (a, b) = time(iters, || net.forward(&imgs).map(|_| ()))?;
            (a, b, cfg.views as u64 * 2 * efficientnet::macs(s))
        }
    };
    println!(
        "  encoder, the {} new frames of a step:  p50 {enc50:8.2} ms  p99 {enc99:8.2} ms",
        cfg.views
    );
    let step_ms = enc50 + off50;
    println!(
        "  whole step (encoder + policy), p50: {step_ms:.2} ms = {:.1} steps/s",
        1e3 / step_ms
    );
    let f = step_flops(&cfg, p);
    let peak = gemm_rate(&dev)?;
    let rate = |flops: u64, ms: f64| flops as f64 / (ms * 1e-3) / 1e9;
    println!(
        "  FLOPs per step: policy {:.3} G (frame {:.3} + window {:.3}), encoder {:.3} G",
        f.total() as f64 / 1e9,
        f.frame as f64 / 1e9,
        f.window as f64 / 1e9,
        enc_flops as f64 / 1e9
    );
    println!(
        "  candle gemm 1024³ on this CPU: {peak:.1} GFLOP/s; policy step {:.1} GFLOP/s ({:.0} % of it), encoder {:.1} GFLOP/s ({:.0} %)",
        rate(f.total(), off50),
        100.0 * rate(f.total(), off50) / peak,
        rate(enc_flops, enc50),
        100.0 * rate(enc_flops, enc50) / peak
    );
    Ok(())
}
