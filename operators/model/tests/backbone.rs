//! The backbone trains (every parameter gets a gradient and moves) and obeys its mask.

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use foresight_model::*;

fn tiny() -> Config {
    let mut c = Config::small();
    c.history = 3;
    c.d_model = 32;
    c.heads = 4;
    c.mlp = 64;
    c.layers = 2;
    c.resampler.latents = 2;
    c
}

fn build(cfg: &Config) -> (VarMap, Backbone) {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let bb = Backbone::new(cfg, vb).unwrap();
    (varmap, bb)
}

#[test]
fn every_parameter_gets_a_gradient_and_moves_after_one_step() {
    let cfg = tiny();
    let (varmap, bb) = build(&cfg);
    let n = bb.layout().len();
    let x = Tensor::randn(0f32, 1.0, (2, n, cfg.d_model), &Device::Cpu).unwrap();
    let target = Tensor::randn(0f32, 1.0, (2, n, cfg.d_model), &Device::Cpu).unwrap();
    let loss = (bb.forward(&x).unwrap() - &target)
        .unwrap()
        .sqr()
        .unwrap()
        .mean_all()
        .unwrap();
    let grads = loss.backward().unwrap();
    let vars = varmap.all_vars();
    assert!(
        vars.len() >= 2 + 12 * cfg.layers,
        "{} parameters",
        vars.len()
    );
    testing::assert_every_parameter_has_gradient(&varmap, &grads);
    let before = testing::snapshot(&varmap);
    let mut opt = AdamW::new(
        vars,
        ParamsAdamW {
            lr: 1e-3,
            ..Default::default()
        },
    )
    .unwrap();
    opt.step(&grads).unwrap();
    testing::assert_every_parameter_moved(&varmap, &before);
}

#[test]
fn inputs_never_see_queries_and_nothing_sees_the_future() {
    let cfg = tiny();
    let (_varmap, bb) = build(&cfg);
    let layout = bb.layout().clone();
    let (n, d) = (layout.len(), cfg.d_model);
    let x = Tensor::randn(0f32, 1.0, (1, n, d), &Device::Cpu).unwrap();
    let base = bb
        .forward(&x)
        .unwrap()
        .squeeze(0)
        .unwrap()
        .to_vec2::<f32>()
        .unwrap();
    let poke = |i: usize| {
        let mut rows = x.squeeze(0).unwrap().to_vec2::<f32>().unwrap();
        // Not a constant shift: layer norm would cancel that.
        for (k, v) in rows[i].iter_mut().enumerate() {
            *v += 3.0 * (k as f32 * 0.7).sin();
        }
        let flat: Vec<f32> = rows.into_iter().flatten().collect();
        let y = bb
            .forward(&Tensor::from_vec(flat, (1, n, d), &Device::Cpu).unwrap())
            .unwrap();
        y.squeeze(0).unwrap().to_vec2::<f32>().unwrap()
    };
    let changed = |a: &[f32], b: &[f32]| a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-5);
    // Poke the flow query of timestep 1: no input token anywhere changes.
    let flow = layout.indices(1, TokenKind::FlowQuery).next().unwrap();
    let y = poke(flow);
    for j in 0..n {
        let (t, kind) = layout.token(j);
        if kind.is_input() || t != 1 {
            assert!(
                !changed(&y[j], &base[j]),
                "{:?} at t={t} saw the flow query",
                kind
            );
        }
    }
    // ...but the action query of timestep 1 does (it attends to the flow query).
    let action = layout.indices(1, TokenKind::ActionQuery).next().unwrap();
    assert!(changed(&y[action], &base[action]));
    // Poke the language token of the last timestep: nothing earlier changes.
    let last = layout.steps - 1;
    let y = poke(layout.indices(last, TokenKind::Lang).next().unwrap());
    for j in 0..n {
        if layout.token(j).0 < last {
            assert!(
                !changed(&y[j], &base[j]),
                "{:?} saw the future",
                layout.token(j)
            );
        }
    }
}

#[test]
fn a_wrong_token_count_is_an_error() {
    let cfg = tiny();
    let (_varmap, bb) = build(&cfg);
    let x = Tensor::zeros((1, 5, cfg.d_model), DType::F32, &Device::Cpu).unwrap();
    let err = bb.forward(&x).unwrap_err().to_string();
    assert!(err.contains("5 tokens"), "{err}");
}
