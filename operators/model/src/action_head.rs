//! The CVAE action head (ACT / GR-MG): in training an encoder compresses the true
//! action chunk into z; a decoder reads [z, the action query's final state, K
//! positional mask tokens] and predicts the chunk. At inference z = 0.

use candle_core::{D, Module, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder, linear};

use crate::Config;
use crate::nn::{Block, LayerNorm};

/// What the head predicts for a batch.
#[derive(Debug, Clone)]
pub struct ActionPrediction {
    /// Arm actions `[b, K, arm_dims]`.
    pub arm: Tensor,
    /// Gripper logits `[b, K]` (close > 0).
    pub gripper_logits: Tensor,
    /// Posterior mean and log-variance `[b, latent]` (training only).
    pub posterior: Option<(Tensor, Tensor)>,
}

fn stack(blocks: usize, width: usize, heads: usize, vb: VarBuilder) -> Result<Vec<Block>> {
    (0..blocks)
        .map(|i| Block::new(width, heads, 4 * width, vb.pp(format!("{i}"))))
        .collect()
}

/// Encoder and decoder of the action chunk (`encoder.*`, `decoder.*`).
#[derive(Debug, Clone)]
pub struct ActionHead {
    enc_action: Linear,
    enc_cls: Tensor,
    enc_pos: Tensor,
    encoder: Vec<Block>,
    enc_out: Linear,
    dec_z: Linear,
    dec_query: Linear,
    dec_tokens: Tensor,
    decoder: Vec<Block>,
    dec_norm: LayerNorm,
    dec_out: Linear,
    arm_dims: usize,
    latent: usize,
}

impl ActionHead {
    /// Sized by `cfg.cvae`, `cfg.action_chunk`, `cfg.arm_dims` and `cfg.d_model`.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let c = cfg.cvae;
        let (k, a) = (cfg.action_chunk, cfg.arm_dims + 1);
        let init = Init::Randn {
            mean: 0.0,
            stdev: 0.02,
        };
        let (enc, dec) = (vb.pp("encoder"), vb.pp("decoder"));
        Ok(Self {
            enc_action: linear(a, c.width, enc.pp("action"))?,
            enc_cls: enc.get_with_hints((1, c.width), "cls", init)?,
            enc_pos: enc.get_with_hints((k + 1, c.width), "pos", init)?,
            encoder: stack(c.blocks, c.width, c.heads, enc.pp("blocks"))?,
            enc_out: linear(c.width, 2 * c.latent, enc.pp("out"))?,
            dec_z: linear(c.latent, c.width, dec.pp("z"))?,
            dec_query: linear(cfg.d_model, c.width, dec.pp("query"))?,
            dec_tokens: dec.get_with_hints((k, c.width), "tokens", init)?,
            decoder: stack(c.blocks, c.width, c.heads, dec.pp("blocks"))?,
            dec_norm: LayerNorm::new(c.width, dec.pp("norm"))?,
            dec_out: linear(c.width, a, dec.pp("out"))?,
            arm_dims: cfg.arm_dims,
            latent: c.latent,
        })
    }

    /// Posterior (mean, log-variance) of a true chunk `[b, K, arm_dims + 1]`.
    fn encode(&self, chunk: &Tensor) -> Result<(Tensor, Tensor)> {
        let b = chunk.dim(0)?;
        let width = self.enc_cls.dim(1)?;
        let cls = self.enc_cls.unsqueeze(0)?.broadcast_as((b, 1, width))?;
        let mut xs = Tensor::cat(&[&cls.contiguous()?, &self.enc_action.forward(chunk)?], 1)?
            .broadcast_add(&self.enc_pos)?;
        for block in &self.encoder {
            xs = block.forward(&xs, None)?;
        }
        let stats = self.enc_out.forward(&xs.narrow(1, 0, 1)?.squeeze(1)?)?;
        Ok((
            stats.narrow(D::Minus1, 0, self.latent)?,
            stats.narrow(D::Minus1, self.latent, self.latent)?,
        ))
    }

    /// `query`: the action query's final state `[b, d]`. In training pass the true
    /// chunk and standard-normal `noise` `[b, latent]` (z = μ + σ·noise); at
    /// inference pass `None` (z = 0, the encoder is not run).
    pub fn forward(
        &self,
        query: &Tensor,
        training: Option<(&Tensor, &Tensor)>,
    ) -> Result<ActionPrediction> {
        let b = query.dim(0)?;
        let (z, posterior) = match training {
            Some((chunk, noise)) => {
                let (mu, logvar) = self.encode(chunk)?;
                let z = (&mu + noise.mul(&(&logvar * 0.5)?.exp()?)?)?;
                (z, Some((mu, logvar)))
            }
            None => (
                Tensor::zeros((b, self.latent), query.dtype(), query.device())?,
                None,
            ),
        };
        let (k, width) = self.dec_tokens.dims2()?;
        let tokens = self
            .dec_tokens
            .unsqueeze(0)?
            .broadcast_as((b, k, width))?
            .contiguous()?;
        let mut xs = Tensor::cat(
            &[
                &self.dec_z.forward(&z)?.unsqueeze(1)?,
                &self.dec_query.forward(query)?.unsqueeze(1)?,
                &tokens,
            ],
            1,
        )?;
        for block in &self.decoder {
            xs = block.forward(&xs, None)?;
        }
        let out = self
            .dec_out
            .forward(&self.dec_norm.forward(&xs.narrow(1, 2, k)?)?)?;
        Ok(ActionPrediction {
            arm: out.narrow(D::Minus1, 0, self.arm_dims)?,
            gripper_logits: out
                .narrow(D::Minus1, self.arm_dims, 1)?
                .squeeze(D::Minus1)?,
            posterior,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn trains_through_the_encoder_and_decodes_with_z_zero_at_inference() {
        let cfg = Config::small();
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let head =
            ActionHead::new(&cfg, VarBuilder::from_varmap(&varmap, DType::F32, &dev)).unwrap();
        let (b, k, a) = (3, cfg.action_chunk, cfg.arm_dims + 1);
        let query = Tensor::randn(0f32, 1.0, (b, cfg.d_model), &dev).unwrap();
        let chunk = Tensor::randn(0f32, 1.0, (b, k, a), &dev).unwrap();
        let noise = Tensor::randn(0f32, 1.0, (b, cfg.cvae.latent), &dev).unwrap();
        let p = head.forward(&query, Some((&chunk, &noise))).unwrap();
        assert_eq!(p.arm.dims(), &[b, k, cfg.arm_dims]);
        assert_eq!(p.gripper_logits.dims(), &[b, k]);
        let (mu, logvar) = p.posterior.clone().unwrap();
        let target_arm = chunk.narrow(2, 0, cfg.arm_dims).unwrap();
        let target_grip = crate::testing::gripper_targets(&chunk, cfg.arm_dims);
        let l = ((loss::smooth_l1(&p.arm, &target_arm).unwrap()
            + loss::bce_with_logits(&p.gripper_logits, &target_grip).unwrap())
        .unwrap()
            + loss::kl_standard_normal(&mu, &logvar).unwrap())
        .unwrap();
        let grads = l.backward().unwrap();
        crate::testing::assert_every_parameter_has_gradient(&varmap, &grads);
        // Inference: no chunk needed, no posterior, deterministic.
        let i1 = head.forward(&query, None).unwrap();
        let i2 = head.forward(&query, None).unwrap();
        assert!(i1.posterior.is_none());
        let diff: f32 = crate::testing::max_abs_diff(&i1.arm, &i2.arm);
        assert_eq!(diff, 0.0);
    }
}
