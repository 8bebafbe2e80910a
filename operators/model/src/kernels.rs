//! Inference kernels: GELU (tanh and erf forms), layer norm and softmax over the
//! last dimension, vectorised and run on the calling thread.
//!
//! candle's CPU `gelu` and `gelu_erf` call the C library's `tanhf`/`erff` once per
//! element (its vectorised versions exist only with MKL or Accelerate): profiling
//! `foresight bench model --config small` put three quarters of a policy step in
//! `tanhf`. Its differentiable layer norm and softmax are chains of 5–9 tensor ops,
//! and its fused ones hand every call to the rayon pool and wait (slower than the
//! chain for the policy's small tensors). No crate offers these on candle tensors,
//! so they are written here: single passes over contiguous rows, with a polynomial
//! `exp` that the compiler turns into SIMD code (AVX2 + FMA where the CPU has them,
//! chosen at run time).
//!
//! Each public function takes its kernel only for f32 CPU tensors that no gradient
//! is tracked through (frozen weights at inference, as [`crate::checkpoint::load`]
//! gives them); anything with a gradient, on another device or in another dtype
//! goes to candle's differentiable op, so training is unchanged.

use candle_core::{CpuStorage, CustomOp1, DType, Layout, Result, Shape, Tensor};

const SQRT_2_OVER_PI: f32 = 0.797_884_6;

/// e^x to about 2e-7 relative error for x in [-87, 88], 0 below (a masked score)
/// and e^88 above, with no branch and no call, so loops over it vectorise.
#[inline(always)]
fn exp(x_in: f32) -> f32 {
    let x = x_in.clamp(-87.0, 88.0);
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
    let y = p * f32::from_bits(biased << 23);
    if x_in < -87.0 { 0.0 } else { y }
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

/// Softmax of one row in place: max, exp of the difference, scale by 1 / sum.
#[inline(always)]
fn softmax_row(row: &mut [f32]) {
    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    // Separate loops: the exp vectorises, the (ordered) sum does not.
    row.iter_mut().for_each(|v| *v = exp(*v - max));
    let inv = 1.0 / row.iter().sum::<f32>();
    row.iter_mut().for_each(|v| *v *= inv);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn softmax_rows_avx2(values: &mut [f32], width: usize) {
    values.chunks_exact_mut(width).for_each(softmax_row);
}

fn softmax_rows(values: &mut [f32], width: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has AVX2 and FMA, checked just above.
        unsafe { softmax_rows_avx2(values, width) };
        return;
    }
    values.chunks_exact_mut(width).for_each(softmax_row);
}

/// Layer norm of each row of `xs` into `ys`, two passes (mean, then variance of
/// the centred values) as candle's differentiable `layer_norm_slow` computes it.
fn layer_norm_rows(xs: &[f32], ys: &mut [f32], weight: &[f32], bias: &[f32], eps: f32) {
    let width = weight.len();
    for (x, y) in xs.chunks_exact(width).zip(ys.chunks_exact_mut(width)) {
        let mean = x.iter().sum::<f32>() / width as f32;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / width as f32;
        let inv_std = 1.0 / (var + eps).sqrt();
        for (((y, x), w), b) in y.iter_mut().zip(x).zip(weight).zip(bias) {
            *y = (x - mean) * inv_std * w + b;
        }
    }
}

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

/// The contiguous f32 values of a CPU tensor (copied when it is a view).
fn values(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1::<f32>()
}

/// Softmax over the last dimension (candle's `ops::softmax(xs, D::Minus1)`).
pub fn softmax_last(xs: &Tensor) -> Result<Tensor> {
    if !fast_path(xs) {
        return candle_nn::ops::softmax(xs, candle_core::D::Minus1);
    }
    let width = xs.dim(candle_core::D::Minus1)?;
    let mut v = values(xs)?;
    softmax_rows(&mut v, width.max(1));
    Tensor::from_vec(v, xs.shape(), xs.device())
}

/// Layer norm over the last dimension (candle's `ops::layer_norm_slow`).
pub fn layer_norm(xs: &Tensor, weight: &Tensor, bias: &Tensor, eps: f32) -> Result<Tensor> {
    if !(fast_path(xs) && fast_path(weight) && fast_path(bias)) {
        return candle_nn::ops::layer_norm_slow(xs, weight, bias, eps);
    }
    let (w, b) = (values(weight)?, values(bias)?);
    let width = xs.dim(candle_core::D::Minus1)?;
    if w.len() != width || b.len() != width {
        candle_core::bail!(
            "layer norm: {width} features, weight {} and bias {}",
            w.len(),
            b.len()
        );
    }
    let x = values(xs)?;
    let mut y = vec![0f32; x.len()];
    layer_norm_rows(&x, &mut y, &w, &b, eps);
    Tensor::from_vec(y, xs.shape(), xs.device())
}

/// `kernel` over `xs` on the fast path, else candle's differentiable `fallback`.
fn elementwise(
    xs: &Tensor,
    name: &'static str,
    kernel: fn(&[f32], &mut [f32]),
    fallback: fn(&Tensor) -> Result<Tensor>,
) -> Result<Tensor> {
    if !fast_path(xs) {
        return fallback(xs);
    }
    xs.contiguous()?.apply_op1_no_bwd(&Fast { name, kernel })
}

/// The tanh-approximated GELU (candle's `gelu`), vectorised at inference.
pub fn gelu(xs: &Tensor) -> Result<Tensor> {
    elementwise(xs, "gelu-tanh-simd", gelu_tanh_slice, Tensor::gelu)
}

/// The exact (erf) GELU (candle's `gelu_erf`), vectorised at inference.
pub fn gelu_erf(xs: &Tensor) -> Result<Tensor> {
    elementwise(xs, "gelu-erf-simd", gelu_erf_slice, Tensor::gelu_erf)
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
        assert_eq!(exp(-1e9), 0.0);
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
    fn layer_norm_and_softmax_match_candles_differentiable_ops() {
        let dev = Device::Cpu;
        // An odd width (a SIMD tail), rows of large offset (the two-pass variance).
        let x = (Tensor::randn(0f32, 3.0, (2, 7, 37), &dev).unwrap() + 100.0).unwrap();
        let w = Tensor::randn(1f32, 0.1, 37, &dev).unwrap();
        let b = Tensor::randn(0f32, 0.1, 37, &dev).unwrap();
        let ours = layer_norm(&x, &w, &b, 1e-5).unwrap();
        let theirs = candle_nn::ops::layer_norm_slow(&x, &w, &b, 1e-5).unwrap();
        assert!(max_diff(&ours, &theirs) < 1e-4);
        assert!(layer_norm(&x, &w.narrow(0, 0, 36).unwrap(), &b, 1e-5).is_err());
        // Scores with masked (-1e9) entries, and a row masked everywhere: uniform.
        let mut s: Vec<f32> = Tensor::randn(0f32, 4.0, 5 * 9, &dev)
            .unwrap()
            .to_vec1()
            .unwrap();
        for (i, v) in s.iter_mut().enumerate() {
            if i % 9 > i / 9 + 3 || i / 9 == 4 {
                *v = -1e9;
            }
        }
        let scores = Tensor::from_vec(s, (5, 9), &dev).unwrap();
        let ours = softmax_last(&scores).unwrap();
        let theirs = candle_nn::ops::softmax(&scores, candle_core::D::Minus1).unwrap();
        assert!(max_diff(&ours, &theirs) < 1e-6);
        let rows = ours.to_vec2::<f32>().unwrap();
        assert_eq!(rows[0][5], 0.0, "a masked score gets exactly no weight");
        assert!(rows[4].iter().all(|p| (p - 1.0 / 9.0).abs() < 1e-6));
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
