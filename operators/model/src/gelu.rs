//! GELU at inference: vectorised kernels for the tanh form (the backbone, resampler,
//! heads) and the erf form (the MAE ViT).
//!
//! candle's CPU `gelu` and `gelu_erf` call the C library's `tanhf`/`erff` once per
//! element (its vectorised versions exist only with MKL or Accelerate); profiling
//! `foresight bench model --config small` put three quarters of a policy step in
//! `tanhf`. No crate offers a vectorised f32 GELU on candle tensors, so it is written
//! here: the same functions built from a polynomial `exp` that the compiler turns
//! into SIMD code (AVX2 + FMA where the CPU has them, chosen at run time).
//!
//! [`gelu`] and [`gelu_erf`] take the fast kernels only for f32 CPU tensors that no
//! gradient is tracked through (frozen weights at inference, as the node and the
//! encoders load them); anything with a gradient, on another device or in another
//! dtype goes to candle's op, so training is unchanged.

use candle_core::{CpuStorage, CustomOp1, DType, Layout, Result, Shape, Tensor};

const SQRT_2_OVER_PI: f32 = 0.797_884_6;

/// e^x to about 2e-7 relative error for x in [-87, 88] (clamped outside), with no
/// branch and no call, so loops over it vectorise.
#[inline(always)]
fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    // n = round(x / ln 2) by the 1.5·2²³ trick, r = x − n ln 2 in two parts.
    let n = (x * std::f32::consts::LOG2_E + 12_582_912.0) - 12_582_912.0;
    let r = x - n * 0.693_359_4 + n * 2.121_944_4e-4;
    // Taylor series of e^r to r⁶ (|r| ≤ ln 2 / 2).
    let p = 1.0 / 720.0;
    let p = p * r + 1.0 / 120.0;
    let p = p * r + 1.0 / 24.0;
    let p = p * r + 1.0 / 6.0;
    let p = p * r + 0.5;
    let p = p * r + 1.0;
    let p = p * r + 1.0;
    // 2ⁿ from the bits of n + 127 + 2²³ (n + 127 is in [1, 254] here).
    let biased = (n + (127.0 + 8_388_608.0)).to_bits() - 0x4b00_0000;
    p * f32::from_bits(biased << 23)
}

/// 0.5·x·(1 + tanh(u)) written as x·σ(2u), u = √(2/π)(x + 0.044715 x³).
#[inline(always)]
fn gelu_tanh_one(x: f32) -> f32 {
    let u = SQRT_2_OVER_PI * x * (1.0 + 0.044_715 * x * x);
    x / (1.0 + exp(-2.0 * u))
}

/// 0.5·x·(1 + erf(x/√2)), erf by Abramowitz & Stegun 7.1.26 (|error| ≤ 1.5e-7).
#[inline(always)]
fn gelu_erf_one(x: f32) -> f32 {
    let z = x.abs() * std::f32::consts::FRAC_1_SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_74 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    let erf_abs = 1.0 - poly * exp(-z * z);
    let erf = if x < 0.0 { -erf_abs } else { erf_abs };
    0.5 * x * (1.0 + erf)
}

macro_rules! kernel {
    ($name:ident, $avx2:ident, $one:ident) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $avx2(xs: &[f32], ys: &mut [f32]) {
            for (y, &x) in ys.iter_mut().zip(xs) {
                *y = $one(x);
            }
        }

        fn $name(xs: &[f32], ys: &mut [f32]) {
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU has AVX2 and FMA, checked just above.
                unsafe { $avx2(xs, ys) };
                return;
            }
            for (y, &x) in ys.iter_mut().zip(xs) {
                *y = $one(x);
            }
        }
    };
}

kernel!(gelu_tanh_slice, gelu_tanh_avx2, gelu_tanh_one);
kernel!(gelu_erf_slice, gelu_erf_avx2, gelu_erf_one);

/// The forward-only custom op over a contiguous f32 CPU tensor.
struct Fast {
    name: &'static str,
    kernel: fn(&[f32], &mut [f32]),
}

impl CustomOp1 for Fast {
    fn name(&self) -> &'static str {
        self.name
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let (CpuStorage::F32(values), Some((start, end))) = (storage, layout.contiguous_offsets())
        else {
            candle_core::bail!("{}: needs a contiguous f32 tensor", self.name);
        };
        let xs = &values[start..end];
        let mut ys = vec![0f32; xs.len()];
        (self.kernel)(xs, &mut ys);
        Ok((CpuStorage::F32(ys), layout.shape().clone()))
    }
}

fn fast_path(xs: &Tensor) -> bool {
    !xs.track_op() && xs.dtype() == DType::F32 && xs.device().is_cpu()
}

/// The tanh-approximated GELU (candle's `gelu`), vectorised at inference.
pub fn gelu(xs: &Tensor) -> Result<Tensor> {
    if !fast_path(xs) {
        return xs.gelu();
    }
    xs.contiguous()?.apply_op1_no_bwd(&Fast {
        name: "gelu-tanh-simd",
        kernel: gelu_tanh_slice,
    })
}

/// The exact (erf) GELU (candle's `gelu_erf`), vectorised at inference.
pub fn gelu_erf(xs: &Tensor) -> Result<Tensor> {
    if !fast_path(xs) {
        return xs.gelu_erf();
    }
    xs.contiguous()?.apply_op1_no_bwd(&Fast {
        name: "gelu-erf-simd",
        kernel: gelu_erf_slice,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar()
            .unwrap()
    }

    #[test]
    fn the_kernels_match_candle_everywhere_and_the_exp_is_exact_to_float_precision() {
        // Every 1e-3 over [-12, 12], the extremes, and the odd lengths of a SIMD tail.
        let mut v: Vec<f32> = (-12_000..=12_000).map(|i| i as f32 * 1e-3).collect();
        v.extend([-100.0, -30.0, 30.0, 100.0, f32::MIN_POSITIVE, -0.0]);
        let x = Tensor::from_vec(v.clone(), v.len(), &Device::Cpu).unwrap();
        assert!(max_diff(&gelu(&x).unwrap(), &x.gelu().unwrap()) < 2e-6);
        assert!(max_diff(&gelu_erf(&x).unwrap(), &x.gelu_erf().unwrap()) < 2e-6);
        for &x in &[-87.0f32, -20.0, -1.0, -1e-3, 0.0, 0.3466, 1.0, 10.0, 88.0] {
            let rel = (exp(x) - x.exp()).abs() / x.exp();
            assert!(rel < 3e-7, "exp({x}): {} vs {}", exp(x), x.exp());
        }
        // A non-contiguous view gives the same as its contiguous copy.
        let m = Tensor::from_vec(v[..24_000].to_vec(), (120, 200), &Device::Cpu).unwrap();
        let t = m.t().unwrap();
        assert!(max_diff(&gelu(&t).unwrap(), &t.contiguous().unwrap().gelu().unwrap()) < 2e-6);
    }

    #[test]
    fn a_tracked_tensor_keeps_candles_differentiable_op() {
        let var = Var::from_vec(vec![-1f32, 0.5, 2.0], 3, &Device::Cpu).unwrap();
        let y = gelu(var.as_tensor()).unwrap().sum_all().unwrap();
        assert!(!fast_path(var.as_tensor()));
        assert!(fast_path(&var.as_tensor().detach()));
        let grads = y.backward().unwrap();
        let g = grads.get(var.as_tensor()).expect("gradient through gelu");
        let g = g.to_vec1::<f32>().unwrap();
        // d/dx gelu at 0.5 and 2.0 (tanh form).
        assert!(
            (g[1] - 0.8674).abs() < 1e-3 && (g[2] - 1.0861).abs() < 1e-3,
            "{g:?}"
        );
    }
}
