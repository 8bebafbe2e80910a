//! Trainable building blocks: layer norm, MLP, masked multi-head attention and the
//! pre-norm transformer block (GPT-2 layout and tensor names).
//!
//! candle's `LayerNorm::forward`, `softmax_last_dim`, `rms_norm` and `sdpa` take
//! fused paths that have no backward pass: gradients silently stop there. These
//! blocks use `ops::layer_norm_slow` and `ops::softmax`, which differentiate, and
//! the crate's tests check that every parameter receives a gradient.
//!
//! On frozen weights (inference) GELU, layer norm and softmax take the vectorised
//! single-pass [`crate::kernels`]; with gradients tracked, candle's differentiable
//! ops. [`fused_kernels`] instead picks candle's fused layer norm and softmax for
//! the calling thread (the node's `--fused-kernels`; a thread starts with them off).

use std::cell::Cell;

use candle_core::{Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear, ops};

thread_local! {
    static FUSED: Cell<bool> = const { Cell::new(false) };
}

/// Use candle's fused layer norm and softmax on this thread: fast, but with no
/// backward pass, so only for inference.
pub fn fused_kernels(on: bool) {
    FUSED.with(|f| f.set(on));
}

/// Whether this thread uses the fused kernels.
pub fn fused_kernels_enabled() -> bool {
    FUSED.with(Cell::get)
}

/// Softmax over the last dimension: differentiable, or fused (see [`fused_kernels`]).
pub fn softmax_last(xs: &Tensor) -> Result<Tensor> {
    if fused_kernels_enabled() {
        ops::softmax_last_dim(&xs.contiguous()?)
    } else {
        crate::kernels::softmax_last(xs)
    }
}

/// Layer norm over the last dimension (`weight`, `bias`), differentiable.
#[derive(Debug, Clone)]
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
    eps: f32,
}

impl LayerNorm {
    /// `size` features; weight starts at 1, bias at 0.
    pub fn new(size: usize, vb: VarBuilder) -> Result<Self> {
        let weight = vb.get_with_hints(size, "weight", candle_nn::Init::Const(1.0))?;
        let bias = vb.get_with_hints(size, "bias", candle_nn::Init::Const(0.0))?;
        Ok(Self {
            weight,
            bias,
            eps: 1e-5,
        })
    }
}

impl Module for LayerNorm {
    fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        if fused_kernels_enabled() {
            ops::layer_norm(&xs.contiguous()?, &self.weight, &self.bias, self.eps)
        } else {
            crate::kernels::layer_norm(xs, &self.weight, &self.bias, self.eps)
        }
    }
}

/// Two linear layers with a GELU between (`c_fc`, `c_proj`).
#[derive(Debug, Clone)]
pub struct Mlp {
    c_fc: Linear,
    c_proj: Linear,
}

impl Mlp {
    /// `dim` → `hidden` → `dim`.
    pub fn new(dim: usize, hidden: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            c_fc: linear(dim, hidden, vb.pp("c_fc"))?,
            c_proj: linear(hidden, dim, vb.pp("c_proj"))?,
        })
    }
}

impl Module for Mlp {
    fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        self.c_proj
            .forward(&crate::kernels::gelu(&self.c_fc.forward(xs)?)?)
    }
}

/// Multi-head self-attention with a boolean mask turned additive (`c_attn`, `c_proj`).
#[derive(Debug, Clone)]
pub struct Attention {
    c_attn: Linear,
    c_proj: Linear,
    heads: usize,
    head_dim: usize,
}

/// An additive attention bias from a boolean mask (`true`: may attend), `[n, n]`.
pub fn mask_bias(mask: &[bool], n: usize, device: &candle_core::Device) -> Result<Tensor> {
    // A large negative number rather than -inf: a row that may attend to nothing
    // then gives a uniform softmax instead of NaN.
    let values: Vec<f32> = mask.iter().map(|m| if *m { 0.0 } else { -1e9 }).collect();
    Tensor::from_vec(values, (n, n), device)
}

impl Attention {
    /// `dim` features in `heads` heads.
    pub fn new(dim: usize, heads: usize, vb: VarBuilder) -> Result<Self> {
        if heads == 0 || !dim.is_multiple_of(heads) {
            candle_core::bail!("attention: {heads} heads do not divide width {dim}");
        }
        Ok(Self {
            c_attn: linear(dim, 3 * dim, vb.pp("c_attn"))?,
            c_proj: linear(dim, dim, vb.pp("c_proj"))?,
            heads,
            head_dim: dim / heads,
        })
    }

    /// `xs`: `[b, n, dim]`; `bias`: `[n, n]` additive (see [`mask_bias`]) or none.
    pub fn forward(&self, xs: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let (b, n, dim) = xs.dims3()?;
        let qkv = self
            .c_attn
            .forward(xs)?
            .reshape((b, n, 3, self.heads, self.head_dim))?;
        let q = qkv
            .narrow(2, 0, 1)?
            .squeeze(2)?
            .transpose(1, 2)?
            .contiguous()?;
        let k = qkv
            .narrow(2, 1, 1)?
            .squeeze(2)?
            .transpose(1, 2)?
            .contiguous()?;
        let v = qkv
            .narrow(2, 2, 1)?
            .squeeze(2)?
            .transpose(1, 2)?
            .contiguous()?;
        let scale = 1.0 / (self.head_dim as f64).sqrt();
        let mut scores = (q.matmul(&k.t()?)? * scale)?;
        if let Some(bias) = bias {
            scores = scores.broadcast_add(bias)?;
        }
        let weights = softmax_last(&scores)?;
        let out = weights.matmul(&v)?.transpose(1, 2)?.reshape((b, n, dim))?;
        self.c_proj.forward(&out)
    }
}

/// Pre-norm transformer block: `x + attn(ln_1(x))`, then `x + mlp(ln_2(x))`.
#[derive(Debug, Clone)]
pub struct Block {
    ln_1: LayerNorm,
    attn: Attention,
    ln_2: LayerNorm,
    mlp: Mlp,
}

impl Block {
    /// A block of width `dim`, `heads` heads and MLP width `hidden`.
    pub fn new(dim: usize, heads: usize, hidden: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            ln_1: LayerNorm::new(dim, vb.pp("ln_1"))?,
            attn: Attention::new(dim, heads, vb.pp("attn"))?,
            ln_2: LayerNorm::new(dim, vb.pp("ln_2"))?,
            mlp: Mlp::new(dim, hidden, vb.pp("mlp"))?,
        })
    }

    /// `xs`: `[b, n, dim]`, `bias` as for [`Attention::forward`].
    pub fn forward(&self, xs: &Tensor, bias: Option<&Tensor>) -> Result<Tensor> {
        let xs = (xs + self.attn.forward(&self.ln_1.forward(xs)?, bias)?)?;
        &xs + self.mlp.forward(&self.ln_2.forward(&xs)?)?
    }
}
