//! The run's learning-rate schedule ends at 1 % of the peak (GR-MG), whatever the peak.

use foresight_training::{TrainOptions, schedule};

fn options(lr: f64, steps: usize) -> TrainOptions {
    TrainOptions {
        steps,
        batch_size: 16,
        lr,
        warmup: 30,
        weight_decay: 0.01,
        clip: 1.0,
        seed: 0,
        save_every: 100,
        eval_every: 0,
    }
}

#[test]
fn the_learning_rate_ends_at_one_percent_of_the_peak() {
    for (lr, steps) in [(1e-3, 600), (3e-4, 2400), (1e-2, 100)] {
        let s = schedule(&options(lr, steps));
        let last = s.lr(steps);
        assert!(
            (last - 0.01 * lr).abs() <= 1e-9 * lr,
            "peak {lr}, {steps} steps: ends at {last}, not {}",
            0.01 * lr
        );
        // The peak is reached at the end of the warm-up, and the decay is monotone.
        assert!((s.lr(30) - lr).abs() <= 1e-9 * lr);
        assert!((31..=steps).all(|t| s.lr(t) <= s.lr(t - 1)));
    }
}
