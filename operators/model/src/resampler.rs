//! Perceiver resampler (Flamingo / GR-1): r learned latents cross-attend to a
//! view's patch tokens, giving r tokens per view whatever the patch count.

use candle_core::{D, Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear_no_bias};

use crate::ResamplerConfig;
use crate::nn::{LayerNorm, Mlp};

/// One block: latents attend to [patches, latents], then a feed-forward.
#[derive(Debug, Clone)]
struct ResamplerBlock {
    norm_media: LayerNorm,
    norm_latents: LayerNorm,
    to_q: Linear,
    to_kv: Linear,
    to_out: Linear,
    norm_ff: LayerNorm,
    ff: Mlp,
    heads: usize,
    head_dim: usize,
}

impl ResamplerBlock {
    fn new(dim: usize, cfg: &ResamplerConfig, vb: VarBuilder) -> Result<Self> {
        let inner = cfg.heads * cfg.head_dim;
        Ok(Self {
            norm_media: LayerNorm::new(dim, vb.pp("norm_media"))?,
            norm_latents: LayerNorm::new(dim, vb.pp("norm_latents"))?,
            to_q: linear_no_bias(dim, inner, vb.pp("to_q"))?,
            to_kv: linear_no_bias(dim, 2 * inner, vb.pp("to_kv"))?,
            to_out: linear_no_bias(inner, dim, vb.pp("to_out"))?,
            norm_ff: LayerNorm::new(dim, vb.pp("norm_ff"))?,
            ff: Mlp::new(dim, 4 * dim, vb.pp("ff"))?,
            heads: cfg.heads,
            head_dim: cfg.head_dim,
        })
    }

    fn split(&self, xs: &Tensor) -> Result<Tensor> {
        let (b, n, _) = xs.dims3()?;
        xs.reshape((b, n, self.heads, self.head_dim))?
            .transpose(1, 2)?
            .contiguous()
    }

    fn forward(&self, media: &Tensor, latents: &Tensor) -> Result<Tensor> {
        let (b, r, _) = latents.dims3()?;
        let m = self.norm_media.forward(media)?;
        let l = self.norm_latents.forward(latents)?;
        let q = self.split(&self.to_q.forward(&l)?)?;
        let kv = self.to_kv.forward(&Tensor::cat(&[&m, &l], 1)?)?;
        let inner = self.heads * self.head_dim;
        let k = self.split(&kv.narrow(D::Minus1, 0, inner)?)?;
        let v = self.split(&kv.narrow(D::Minus1, inner, inner)?)?;
        let scores = (q.matmul(&k.t()?)? * (1.0 / (self.head_dim as f64).sqrt()))?;
        let attn = crate::nn::softmax_last(&scores)?.matmul(&v)?;
        let attn = attn.transpose(1, 2)?.reshape((b, r, inner))?;
        let latents = (latents + self.to_out.forward(&attn)?)?;
        &latents + self.ff.forward(&self.norm_ff.forward(&latents)?)?
    }
}

/// The resampler of one view (`latents`, `layers.{i}`, `norm`).
#[derive(Debug, Clone)]
pub struct PerceiverResampler {
    latents: Tensor,
    blocks: Vec<ResamplerBlock>,
    norm: LayerNorm,
}

impl PerceiverResampler {
    /// Latents and blocks of width `dim` (the vision encoder's width).
    pub fn new(dim: usize, cfg: &ResamplerConfig, vb: VarBuilder) -> Result<Self> {
        let latents = vb.get_with_hints(
            (cfg.latents, dim),
            "latents",
            candle_nn::Init::Randn {
                mean: 0.0,
                stdev: 0.02,
            },
        )?;
        let blocks = (0..cfg.depth)
            .map(|i| ResamplerBlock::new(dim, cfg, vb.pp(format!("layers.{i}"))))
            .collect::<Result<_>>()?;
        Ok(Self {
            latents,
            blocks,
            norm: LayerNorm::new(dim, vb.pp("norm"))?,
        })
    }

    /// `patches`: `[b, p, dim]` → `[b, r, dim]`.
    pub fn forward(&self, patches: &Tensor) -> Result<Tensor> {
        let (b, _, dim) = patches.dims3()?;
        let (r, _) = self.latents.dims2()?;
        let mut latents = self
            .latents
            .unsqueeze(0)?
            .broadcast_as((b, r, dim))?
            .contiguous()?;
        for block in &self.blocks {
            latents = block.forward(patches, &latents)?;
        }
        self.norm.forward(&latents)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn resamples_any_patch_count_to_r_tokens_and_trains() {
        let cfg = ResamplerConfig {
            depth: 2,
            heads: 2,
            head_dim: 8,
            latents: 3,
        };
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let r = PerceiverResampler::new(16, &cfg, vb).unwrap();
        for patches in [5, 49] {
            let x = Tensor::randn(0f32, 1.0, (2, patches, 16), &Device::Cpu).unwrap();
            assert_eq!(r.forward(&x).unwrap().dims(), &[2, 3, 16]);
        }
        let x = Tensor::randn(0f32, 1.0, (2, 7, 16), &Device::Cpu).unwrap();
        // Against a random target: the final layer norm makes a plain sum of
        // squares constant, which would hide missing gradients.
        let target = Tensor::randn(0f32, 1.0, (2, 3, 16), &Device::Cpu).unwrap();
        let loss = (r.forward(&x).unwrap() - target)
            .unwrap()
            .sqr()
            .unwrap()
            .mean_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        crate::testing::assert_every_parameter_has_gradient(&varmap, &grads);
    }
}
