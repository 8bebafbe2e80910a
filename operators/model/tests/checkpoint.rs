//! Checkpoints round-trip; a checkpoint of another shape fails naming the tensor.

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use foresight_model::checkpoint::{self, CheckpointError, NormStats};
use foresight_model::*;

fn tiny() -> Config {
    testing::tiny_config()
}

fn stats() -> NormStats {
    NormStats {
        proprio_mean: vec![0.1, 0.2, 0.3, 0.5],
        proprio_std: vec![1.0; 4],
        action_mean: vec![0.0; 4],
        action_std: vec![0.5; 4],
    }
}

fn input(cfg: &Config) -> PolicyInput {
    let dev = Device::Cpu;
    let seeded = |n: usize, shape: &[usize]| {
        Tensor::from_vec(
            (0..n)
                .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
                .collect::<Vec<_>>(),
            shape,
            &dev,
        )
        .unwrap()
    };
    let vis = cfg.history * cfg.views * 10 * cfg.vision.width();
    PolicyInput {
        language: seeded(cfg.language.width(), &[1, cfg.language.width()]),
        vision: seeded(vis, &[1, cfg.history, cfg.views, 10, cfg.vision.width()]),
        proprio: seeded(cfg.history * 4, &[1, cfg.history, 4]),
        start_px: seeded(10, &[1, 5, 2]),
    }
}

#[test]
fn a_checkpoint_roundtrips_to_the_same_actions() {
    let cfg = tiny();
    let dir = tempfile::tempdir().unwrap();
    let varmap = VarMap::new();
    Policy::new(
        &cfg,
        VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
    )
    .unwrap();
    checkpoint::save(dir.path(), &cfg, &varmap, &stats()).unwrap();
    let loaded = checkpoint::load(dir.path(), &Device::Cpu).unwrap();
    assert_eq!(loaded.config, cfg);
    assert_eq!(loaded.stats, stats());
    let x = input(&cfg);
    // The loaded policy is frozen (inference kernels): compare it with the
    // original weights frozen the same way, bit for bit.
    let original = Policy::new(&cfg, checkpoint::frozen(&varmap, &Device::Cpu)).unwrap();
    let a = original
        .forward(&x, false, None)
        .unwrap()
        .action
        .unwrap()
        .arm;
    let b = loaded
        .policy
        .forward(&x, false, None)
        .unwrap()
        .action
        .unwrap()
        .arm;
    let diff: f32 = testing::max_abs_diff(&a, &b);
    assert_eq!(diff, 0.0, "loaded weights give other actions");
}

#[test]
fn a_checkpoint_of_the_wrong_shape_names_the_tensor() {
    let cfg = tiny();
    let dir = tempfile::tempdir().unwrap();
    let varmap = VarMap::new();
    Policy::new(
        &cfg,
        VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu),
    )
    .unwrap();
    checkpoint::save(dir.path(), &cfg, &varmap, &stats()).unwrap();
    // Load those weights into a model with a wider MLP.
    let mut wider = cfg.clone();
    wider.mlp = 96;
    let other = VarMap::new();
    Policy::new(
        &wider,
        VarBuilder::from_varmap(&other, DType::F32, &Device::Cpu),
    )
    .unwrap();
    let err = checkpoint::load_weights(&dir.path().join("model.safetensors"), &other, &Device::Cpu)
        .unwrap_err();
    match &err {
        CheckpointError::WrongShape {
            name,
            expected,
            found,
            ..
        } => {
            assert!(name.starts_with("backbone.h.0.mlp.c_"), "{name}");
            assert_ne!(expected, found);
        }
        other => panic!("expected a shape error, got {other}"),
    }
    assert!(err.to_string().contains("backbone.h.0.mlp"), "{err}");
    // A model with more layers misses tensors; one with fewer finds extra ones.
    let mut deeper = cfg.clone();
    deeper.layers = 2;
    let more = VarMap::new();
    Policy::new(
        &deeper,
        VarBuilder::from_varmap(&more, DType::F32, &Device::Cpu),
    )
    .unwrap();
    let err = checkpoint::load_weights(&dir.path().join("model.safetensors"), &more, &Device::Cpu)
        .unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Missing { name, .. } if name.starts_with("backbone.h.1.")),
        "{err}"
    );
    let missing = checkpoint::load(&dir.path().join("nope"), &Device::Cpu)
        .err()
        .unwrap()
        .to_string();
    assert!(
        missing.contains("nope") && missing.contains("config.yaml"),
        "{missing}"
    );
}
