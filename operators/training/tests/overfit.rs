//! The `small` config overfits one recorded episode: the action error at
//! inference (z = 0) falls at least tenfold from the seeded initialisation, a
//! resumed run continues the loss curve where it stopped, and the seed fixes the run.

use std::path::PathBuf;
use std::time::Instant;

use candle_core::{DType, Device};
use candle_nn::{VarBuilder, VarMap};
use foresight_model::{Config, Policy, checkpoint};
use foresight_training::plot::read_csv;
use foresight_training::{DataSpec, TrainOptions, action_error, prepare, train};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn small_overfits_one_episode_and_resumes() {
    let dev = Device::Cpu;
    let cfg = Config::small();
    let session = root().join("recordings/pick-place-v3.mcap");
    let spec = DataSpec {
        cameras: vec!["corner".into(), "gripperPOV".into()],
        models_dir: root().join("models"),
        shift_px: 0,
        episodes: vec![0],
    };
    let data = prepare(&cfg, &[session.as_path()], &spec, &dev).expect("run scripts/setup.sh");
    assert_eq!(data.episodes.len(), 1);
    let untrained = Policy::new(
        &cfg,
        VarBuilder::from_varmap(&VarMap::new(), DType::F32, &dev),
    )
    .unwrap();
    let (before, _) = action_error(&untrained, &data, &dev).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut opts = TrainOptions {
        steps: 150,
        batch_size: 8,
        lr: 2e-3,
        warmup: 10,
        weight_decay: 0.0,
        clip: 1.0,
        seed: 7,
        save_every: 100,
        eval_every: 10,
    };
    // Stop at 100, then resume to 150.
    opts.steps = 100;
    let t0 = Instant::now();
    let first = train(&cfg, &data, &opts, dir.path(), false, &dev).unwrap();
    eprintln!(
        "{:.1} samples/s; action error tenfold lower at {:?} (step, s of training)",
        first.samples_per_s, first.tenfold
    );
    let err = train(&cfg, &data, &opts, dir.path(), false, &dev)
        .unwrap_err()
        .to_string();
    assert!(err.contains("--resume"), "{err}");
    opts.steps = 150;
    let report = train(&cfg, &data, &opts, dir.path(), true, &dev).unwrap();
    assert_eq!(report.steps, 50);
    let rows = read_csv(&dir.path().join("losses.csv")).unwrap();
    assert_eq!(rows.len(), 150);
    assert!(rows.iter().enumerate().all(|(i, r)| r[0] as usize == i + 1));
    assert!(dir.path().join("losses.png").exists());
    // eval.csv: the untrained row, then every 10 steps of both runs.
    let evals = std::fs::read_to_string(dir.path().join("eval.csv")).unwrap();
    assert_eq!(evals.lines().count(), 1 + 1 + 15, "{evals}");
    let ckpt = checkpoint::load(dir.path(), &dev).unwrap();
    let (after, gripper_acc) = action_error(&ckpt.policy, &data, &dev).unwrap();
    // The run's own evaluation before its first step: the seeded initialisation.
    let first_eval: f64 = evals
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    let last_eval: f64 = evals
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (last_eval - after).abs() < 1e-4,
        "eval.csv's last row is the checkpoint's error"
    );
    eprintln!(
        "action error at inference: {first_eval:.4} → {after:.4} ({:.1}×; a fresh model: {before:.4}), gripper {:.1} % right, {:.1} s",
        first_eval / after,
        gripper_acc * 100.0,
        t0.elapsed().as_secs_f64()
    );
    assert!(
        before / after >= 5.0,
        "action error of a fresh model {before} → {after}"
    );
    assert!(
        first_eval / after >= 10.0,
        "action error {first_eval} → {after}"
    );
    // The seed fixes the run: the same seed gives the same warm-up steps (the
    // learning rate after them depends on --steps).
    let again = tempfile::tempdir().unwrap();
    opts.steps = opts.warmup;
    train(&cfg, &data, &opts, again.path(), false, &dev).unwrap();
    let rows2 = read_csv(&again.path().join("losses.csv")).unwrap();
    for (a, b) in rows.iter().zip(&rows2) {
        assert!(
            (a[2] - b[2]).abs() < 1e-4 * a[2].abs().max(1.0),
            "step {}: {} vs {}",
            a[0],
            a[2],
            b[2]
        );
    }
}
