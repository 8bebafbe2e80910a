//! Checks shared by this crate's tests and by crates that train models built on
//! it: the property that catches candle's fused ops without a backward pass.

use candle_core::Tensor;
use candle_core::backprop::GradStore;
use candle_nn::VarMap;

use crate::{Config, CvaeConfig, DecoderConfig, ResamplerConfig};

/// A config small enough for a test to build and run the whole model in
/// milliseconds (2 steps, 32² images, width 32, one layer everywhere).
pub fn tiny_config() -> Config {
    let mut c = Config::small();
    c.history = 2;
    c.image_size = 32;
    c.d_model = 32;
    c.heads = 4;
    c.mlp = 64;
    c.layers = 1;
    c.decoder = DecoderConfig {
        width: 16,
        layers: 1,
        heads: 2,
        patch_size: 16,
    };
    c.cvae = CvaeConfig {
        latent: 4,
        width: 16,
        blocks: 1,
        heads: 2,
    };
    c.resampler = ResamplerConfig {
        depth: 1,
        heads: 2,
        head_dim: 8,
        latents: 2,
    };
    c
}

/// Panics naming the first parameter of `varmap` whose gradient is absent or zero.
pub fn assert_every_parameter_has_gradient(varmap: &VarMap, grads: &GradStore) {
    let data = varmap.data().lock().expect("varmap lock");
    for (name, var) in data.iter() {
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient reaches `{name}`"));
        let size: f32 = g
            .abs()
            .and_then(|a| a.sum_all())
            .and_then(|s| s.to_scalar())
            .expect("gradient norm");
        assert!(size > 0.0, "zero gradient on `{name}`");
    }
}

/// A copy of every parameter, to compare after an optimiser step.
pub fn snapshot(varmap: &VarMap) -> Vec<(String, Tensor)> {
    let data = varmap.data().lock().expect("varmap lock");
    data.iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().copy().expect("copy")))
        .collect()
}

/// Panics naming the first parameter that equals its `before` value.
pub fn assert_every_parameter_moved(varmap: &VarMap, before: &[(String, Tensor)]) {
    let data = varmap.data().lock().expect("varmap lock");
    for (name, old) in before {
        let moved: f32 = (data[name].as_tensor() - old)
            .and_then(|d| d.abs())
            .and_then(|d| d.sum_all())
            .and_then(|s| s.to_scalar())
            .expect("difference");
        assert!(
            moved > 0.0,
            "`{name}` did not change after an optimiser step"
        );
    }
}

/// The largest absolute difference between two tensors of one shape.
pub fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b)
        .and_then(|d| d.abs())
        .and_then(|d| d.max_all())
        .and_then(|m| m.to_scalar())
        .expect("difference")
}

/// The largest absolute difference between two tensors of one shape, relative
/// to the larger of their largest magnitudes. Two computations of the same
/// float32 model along different kernel paths round differently, and the
/// differences grow with the values: compare outputs with this, not with an
/// absolute bound.
pub fn max_rel_diff(a: &Tensor, b: &Tensor) -> f32 {
    let magnitude = |t: &Tensor| -> f32 {
        t.abs()
            .and_then(|m| m.max_all())
            .and_then(|m| m.to_scalar())
            .expect("magnitude")
    };
    let scale = magnitude(a).max(magnitude(b));
    // All-zero tensors are equal; a floor keeps the ratio finite.
    max_abs_diff(a, b) / scale.max(f32::MIN_POSITIVE)
}

/// Panics unless `a` and `b` agree within `rtol` of their magnitude, naming
/// `what` and both figures.
pub fn assert_close(what: &str, a: &Tensor, b: &Tensor, rtol: f32) {
    assert_eq!(a.dims(), b.dims(), "{what}: shapes differ");
    let rel = max_rel_diff(a, b);
    assert!(
        rel <= rtol,
        "{what}: max difference {} is {rel:e} of the magnitude (allowed {rtol:e})",
        max_abs_diff(a, b)
    );
}

/// Gripper targets in {0, 1} from the last column of a true chunk `[b, K, arm + 1]`.
pub fn gripper_targets(chunk: &Tensor, arm_dims: usize) -> Tensor {
    chunk
        .narrow(2, arm_dims, 1)
        .and_then(|g| g.squeeze(2))
        .and_then(|g| g.gt(0.0))
        .and_then(|g| g.to_dtype(candle_core::DType::F32))
        .expect("gripper column")
}
