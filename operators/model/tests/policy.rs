//! The assembled policy: heads per variant, inference independent of the aux heads,
//! and every parameter trained by the paper's loss.

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use foresight_model::loss::{self, LossTerms};
use foresight_model::*;

/// Two float32 paths through the same weights (the token subset against the full
/// sequence, the inference kernels against training's ops) round differently,
/// and the differences grow with the outputs' magnitude (the future head reaches
/// about 6): outputs agree to this fraction of their largest value. A real
/// mismatch (another GELU, a missing epsilon, a wrong mask) is 1e-3 or more.
const REL_TOL: f32 = 5e-5;

fn tiny(variant: Variant) -> Config {
    let mut c = testing::tiny_config();
    c.variant = variant;
    c
}

fn input(cfg: &Config, b: usize) -> PolicyInput {
    let dev = Device::Cpu;
    PolicyInput {
        language: Tensor::randn(0f32, 1.0, (b, cfg.language.width()), &dev).unwrap(),
        vision: Tensor::randn(
            0f32,
            1.0,
            (b, cfg.history, cfg.views, 1 + 9, cfg.vision.width()),
            &dev,
        )
        .unwrap(),
        proprio: Tensor::randn(0f32, 1.0, (b, cfg.history, cfg.arm_dims + 1), &dev).unwrap(),
        start_px: Tensor::rand(0f32, cfg.image_size as f32, (b, 5, 2), &dev).unwrap(),
    }
}

fn build(cfg: &Config) -> (VarMap, Policy) {
    let varmap = VarMap::new();
    let p = Policy::new(
        cfg,
        VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
    )
    .unwrap();
    (varmap, p)
}

#[test]
fn each_variant_has_exactly_its_heads() {
    for v in [
        Variant::ThreeD,
        Variant::TwoD,
        Variant::NoDepth,
        Variant::NoFuture,
        Variant::NoFlow,
        Variant::None,
    ] {
        let cfg = tiny(v);
        let (_, p) = build(&cfg);
        let out = p.forward(&input(&cfg, 2), true, None).unwrap();
        assert_eq!(out.depth.is_some(), v.has_current_depth(), "{v:?} depth");
        assert_eq!(out.future.is_some(), v.has_future(), "{v:?} future");
        assert_eq!(out.flow.is_some(), v.has_flow(), "{v:?} flow");
        let a = out.action.expect("an action head");
        assert_eq!(a.arm.dims(), &[2, cfg.action_chunk, cfg.arm_dims]);
        if let Some(f) = out.future {
            let channels = if v.future_has_depth() { 4 } else { 3 };
            assert_eq!(f.dims(), &[2, 2, 4, 256 * channels], "{v:?}");
        }
        if let Some(f) = out.flow {
            assert_eq!(f.dims(), &[2, cfg.flow_steps, 5, v.flow_coords()], "{v:?}");
        }
    }
    let mut pre = tiny(Variant::ThreeD);
    pre.pretraining = true;
    let (_, p) = build(&pre);
    assert!(
        p.forward(&input(&pre, 1), true, None)
            .unwrap()
            .action
            .is_none()
    );
}

#[test]
fn inference_output_does_not_depend_on_the_aux_heads() {
    let cfg = tiny(Variant::ThreeD);
    let (_, p) = build(&cfg);
    let x = input(&cfg, 2);
    let without = p.forward(&x, false, None).unwrap();
    let with = p.forward(&x, true, None).unwrap();
    assert!(without.depth.is_none() && without.flow.is_none() && without.future.is_none());
    let (a, b) = (without.action.unwrap(), with.action.unwrap());
    // Without aux heads the backbone runs only the tokens the action depends on
    // (a third of the sequence here): the same action up to float rounding.
    testing::assert_close("arm", &a.arm, &b.arm, REL_TOL);
    testing::assert_close("gripper", &a.gripper_logits, &b.gripper_logits, REL_TOL);
}

#[test]
fn frozen_weights_take_the_inference_kernels_and_give_the_same_outputs() {
    let cfg = tiny(Variant::ThreeD);
    let (varmap, trainable) = build(&cfg);
    let frozen = Policy::new(&cfg, checkpoint::frozen(&varmap, &Device::Cpu)).unwrap();
    let x = input(&cfg, 2);
    for aux in [false, true] {
        let (a, b) = (
            trainable.forward(&x, aux, None).unwrap(),
            frozen.forward(&x, aux, None).unwrap(),
        );
        let (aa, ba) = (a.action.unwrap(), b.action.unwrap());
        testing::assert_close(&format!("arm, aux {aux}"), &aa.arm, &ba.arm, REL_TOL);
        if aux {
            testing::assert_close("flow", &a.flow.unwrap(), &b.flow.unwrap(), REL_TOL);
            testing::assert_close("future", &a.future.unwrap(), &b.future.unwrap(), REL_TOL);
            testing::assert_close("depth", &a.depth.unwrap(), &b.depth.unwrap(), REL_TOL);
        }
    }
}

#[test]
fn cached_frame_tokens_give_the_same_action_as_the_full_pass() {
    let cfg = tiny(Variant::ThreeD);
    let (_, p) = build(&cfg);
    let x = input(&cfg, 1);
    let full = p.forward(&x, false, None).unwrap().action.unwrap();
    // As the node does: each frame's tokens made once, on arrival.
    let frames: Vec<Tensor> = (0..cfg.history)
        .map(|t| {
            p.frame_tokens(&x.vision.narrow(1, t, 1).unwrap().squeeze(1).unwrap())
                .unwrap()
        })
        .collect();
    let cached = p
        .forward_frames(&frames, &x, false, None)
        .unwrap()
        .action
        .unwrap();
    assert_eq!(testing::max_abs_diff(&full.arm, &cached.arm), 0.0);
    // Frames in another order are another window: the action changes.
    let mut swapped = frames.clone();
    swapped.swap(0, cfg.history - 1);
    let other = p
        .forward_frames(&swapped, &x, false, None)
        .unwrap()
        .action
        .unwrap();
    assert!(testing::max_abs_diff(&full.arm, &other.arm) > 0.0);
    assert!(p.forward_frames(&frames[1..], &x, false, None).is_err());
}

#[test]
fn fused_inference_kernels_give_the_same_action_on_this_thread_only() {
    let cfg = tiny(Variant::ThreeD);
    let (_, p) = build(&cfg);
    let x = input(&cfg, 2);
    let slow = p.forward(&x, true, None).unwrap();
    nn::fused_kernels(true);
    let fast = p.forward(&x, true, None).unwrap();
    nn::fused_kernels(false);
    let (a, b) = (slow.action.unwrap(), fast.action.unwrap());
    testing::assert_close("arm", &a.arm, &b.arm, 1e-4);
    testing::assert_close("flow", &slow.flow.unwrap(), &fast.flow.unwrap(), 1e-4);
    // Another thread (a training loop, a test) starts with the differentiable ones.
    nn::fused_kernels(true);
    assert!(
        !std::thread::spawn(nn::fused_kernels_enabled)
            .join()
            .unwrap()
    );
    nn::fused_kernels(false);
}

#[test]
fn every_parameter_gets_a_gradient_and_moves_under_the_papers_loss() {
    let cfg = tiny(Variant::ThreeD);
    let (varmap, p) = build(&cfg);
    let dev = Device::Cpu;
    let b = 2;
    let x = input(&cfg, b);
    let chunk = Tensor::randn(0f32, 1.0, (b, cfg.action_chunk, cfg.arm_dims + 1), &dev).unwrap();
    let noise = Tensor::randn(0f32, 1.0, (b, cfg.cvae.latent), &dev).unwrap();
    let out = p.forward(&x, true, Some((&chunk, &noise))).unwrap();
    let like = |t: &Tensor| Tensor::randn(0f32, 1.0, t.dims(), &dev).unwrap();
    let depth = out.depth.unwrap();
    let future = out.future.unwrap();
    let flow = out.flow.unwrap();
    let action = out.action.unwrap();
    let (mu, logvar) = action.posterior.clone().unwrap();
    let grip = testing::gripper_targets(&chunk, cfg.arm_dims);
    let terms = LossTerms {
        depth: Some(loss::mse(&depth, &loss::normalize_patches(&like(&depth)).unwrap()).unwrap()),
        future: Some(
            loss::mse(&future, &loss::normalize_patches(&like(&future)).unwrap()).unwrap(),
        ),
        flow: Some(loss::mse(&flow, &like(&flow)).unwrap()),
        arm: loss::smooth_l1(&action.arm, &chunk.narrow(2, 0, cfg.arm_dims).unwrap()).unwrap(),
        gripper: loss::bce_with_logits(&action.gripper_logits, &grip).unwrap(),
        kl: loss::kl_standard_normal(&mu, &logvar).unwrap(),
    };
    let total = loss::total(&terms, &cfg.loss, cfg.variant).unwrap();
    let grads = total.backward().unwrap();
    testing::assert_every_parameter_has_gradient(&varmap, &grads);
    let before = testing::snapshot(&varmap);
    let mut opt = AdamW::new(
        varmap.all_vars(),
        ParamsAdamW {
            lr: 1e-3,
            ..Default::default()
        },
    )
    .unwrap();
    opt.step(&grads).unwrap();
    testing::assert_every_parameter_moved(&varmap, &before);
}
