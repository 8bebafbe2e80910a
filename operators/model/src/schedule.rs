//! What candle-nn lacks for the paper's optimiser: the learning-rate schedule
//! (linear warm-up, then cosine decay to a floor) and global-norm gradient clipping.

use candle_core::{Result, Var, backprop::GradStore};

/// Linear warm-up over `warmup_steps`, then cosine from `peak_lr` to
/// `peak_lr * floor` at `total_steps` (GR-MG: 1 epoch warm-up, cosine to 1 %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmupCosine {
    /// Peak learning rate.
    pub peak_lr: f64,
    /// Warm-up steps.
    pub warmup_steps: usize,
    /// Steps in all.
    pub total_steps: usize,
    /// Final learning rate as a fraction of the peak.
    pub floor: f64,
}

impl WarmupCosine {
    /// The learning rate at `step` (0-based).
    pub fn lr(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.peak_lr * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let decay = self.total_steps.saturating_sub(self.warmup_steps).max(1);
        let progress = ((step - self.warmup_steps) as f64 / decay as f64).min(1.0);
        let cosine = 0.5 * (1.0 + (std::f64::consts::PI * progress).cos());
        self.peak_lr * (self.floor + (1.0 - self.floor) * cosine)
    }
}

/// Scale every gradient so that their global L2 norm is at most `max_norm`;
/// returns the norm before clipping.
pub fn clip_grad_norm(vars: &[Var], grads: &mut GradStore, max_norm: f64) -> Result<f64> {
    let mut sum_sq = 0.0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            sum_sq += g
                .sqr()?
                .sum_all()?
                .to_dtype(candle_core::DType::F64)?
                .to_scalar::<f64>()?;
        }
    }
    let norm = sum_sq.sqrt();
    if norm > max_norm && norm > 0.0 {
        let scale = max_norm / norm;
        for v in vars {
            if let Some(g) = grads.remove(v.as_tensor()) {
                grads.insert(v.as_tensor(), (g * scale)?);
            }
        }
    }
    Ok(norm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn warmup_then_cosine_to_the_floor() {
        let s = WarmupCosine {
            peak_lr: 1e-3,
            warmup_steps: 10,
            total_steps: 110,
            floor: 0.01,
        };
        assert!((s.lr(0) - 1e-4).abs() < 1e-12);
        assert!((s.lr(9) - 1e-3).abs() < 1e-12);
        assert!((s.lr(10) - 1e-3).abs() < 1e-12);
        assert!((s.lr(60) - 1e-3 * (0.01 + 0.99 * 0.5)).abs() < 1e-12);
        assert!((s.lr(110) - 1e-5).abs() < 1e-12);
        assert!((s.lr(500) - 1e-5).abs() < 1e-12);
        assert!((11..110).all(|i| s.lr(i) <= s.lr(i - 1)));
    }

    #[test]
    fn clipping_bounds_the_global_norm() {
        let a = Var::new(&[1f32, 2.0], &Device::Cpu).unwrap();
        let b = Var::new(&[3f32], &Device::Cpu).unwrap();
        // loss = 3a·1 + 4b → grads (3, 3) and (4): norm √34.
        let loss = ((a.as_tensor().sum_all().unwrap() * 3.0).unwrap()
            + (b.as_tensor().sum_all().unwrap() * 4.0).unwrap())
        .unwrap();
        let mut grads = loss.backward().unwrap();
        let vars = [a.clone(), b.clone()];
        let norm = clip_grad_norm(&vars, &mut grads, 1.0).unwrap();
        assert!((norm - 34f64.sqrt()).abs() < 1e-6);
        let ga = grads.get(a.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        let gb = grads.get(b.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        let after = (ga.iter().chain(&gb).map(|x| x * x).sum::<f32>()).sqrt();
        assert!((after - 1.0).abs() < 1e-5, "{after}");
        // Below the bound nothing changes.
        let mut grads = loss.backward().unwrap();
        clip_grad_norm(&vars, &mut grads, 100.0).unwrap();
        assert_eq!(
            grads.get(b.as_tensor()).unwrap().to_vec1::<f32>().unwrap(),
            vec![4.0]
        );
    }
}
