//! `foresight bench model`: one policy step on this CPU, side by side with and
//! without the auxiliary heads, for a config preset (random weights: the cost does
//! not depend on their values). For `paper` the two MAE ViT-B/16 frames of a new
//! step are timed too, since each frame is encoded once.

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use foresight_model::vit::{Vit, VitConfig};
use foresight_model::{Config, Policy, PolicyInput, VisionEncoder};

fn quantiles(mut ms: Vec<f64>) -> (f64, f64) {
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99))
}

fn time(iters: usize, mut f: impl FnMut() -> candle_core::Result<()>) -> eyre::Result<(f64, f64)> {
    f()?; // warm-up
    let mut ms = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t = Instant::now();
        f()?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(quantiles(ms))
}

pub fn run(preset: &str, iters: usize) -> eyre::Result<()> {
    let cfg = Config::preset(preset)?;
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let policy = Policy::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev))?;
    let params: usize = varmap
        .all_vars()
        .iter()
        .map(|v| v.as_tensor().elem_count())
        .sum();
    // Vision tokens as the encoder gives them: CLS + patches per view and step.
    let patches = match cfg.vision {
        VisionEncoder::MaeVitB16 => VitConfig::mae_vit_b16().patches(),
        VisionEncoder::EfficientNetLite0 => (cfg.image_size / 32).pow(2),
    };
    let x = PolicyInput {
        language: Tensor::randn(0f32, 1.0, (1, cfg.language.width()), &dev)?,
        vision: Tensor::randn(
            0f32,
            1.0,
            (1, cfg.history, cfg.views, 1 + patches, cfg.vision.width()),
            &dev,
        )?,
        proprio: Tensor::randn(0f32, 1.0, (1, cfg.history, cfg.arm_dims + 1), &dev)?,
        start_px: Tensor::rand(
            0f32,
            cfg.image_size as f32,
            (1, (cfg.image_size / 8).pow(2), 2),
            &dev,
        )?,
    };
    println!(
        "foresight bench model --config {preset}: {params} trainable parameters, {} backbone tokens, {iters} steps, {} threads",
        cfg.history * policy_tokens_per_step(&cfg),
        candle_core::utils::get_num_threads()
    );
    let (p50_off, p99_off) = time(iters, || policy.forward(&x, false, None).map(|_| ()))?;
    let (p50_on, p99_on) = time(iters, || policy.forward(&x, true, None).map(|_| ()))?;
    println!("  policy step, aux heads off: p50 {p50_off:8.2} ms  p99 {p99_off:8.2} ms");
    println!("  policy step, aux heads on:  p50 {p50_on:8.2} ms  p99 {p99_on:8.2} ms");
    println!(
        "  aux heads cost: {:+.2} ms p50 ({:.2}x)",
        p50_on - p50_off,
        p50_on / p50_off
    );
    if cfg.vision == VisionEncoder::MaeVitB16 {
        let vit_map = VarMap::new();
        let vit = Vit::new(
            VitConfig::mae_vit_b16(),
            VarBuilder::from_varmap(&vit_map, DType::F32, &dev),
        )?;
        let frames = Tensor::randn(0f32, 1.0, (cfg.views, 3, 224, 224), &dev)?;
        let (p50, p99) = time(iters.min(10), || vit.forward(&frames).map(|_| ()))?;
        println!(
            "  MAE ViT-B/16, the {} new frames of a step: p50 {p50:8.2} ms  p99 {p99:8.2} ms",
            cfg.views
        );
    }
    println!("  (no PyTorch reference yet: issue 3)");
    Ok(())
}

fn policy_tokens_per_step(cfg: &Config) -> usize {
    foresight_model::TokenLayout::new(cfg).per_step.len()
}
