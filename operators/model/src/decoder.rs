//! The auxiliary decoders (paper, Method §B): bidirectional attention over masked
//! tokens together with projected context tokens. Depth and image decoders predict
//! patches (2-D sin-cos positions plus a learned mask token); the flow decoder's
//! masked tokens are seeded from the start pixels and predict L steps per point.

use candle_core::{Device, Module, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder, linear};

use crate::DecoderConfig;
use crate::nn::{Block, LayerNorm};

/// MAE's fixed 2-D sin-cos position embedding of a `grid × grid` patch grid,
/// `[grid², dim]` (half the channels encode the row, half the column).
pub fn sincos_2d(grid: usize, dim: usize, device: &Device) -> Result<Tensor> {
    if !dim.is_multiple_of(4) {
        candle_core::bail!("sincos_2d: width {dim} must be a multiple of 4");
    }
    let quarter = dim / 4;
    let omega: Vec<f64> = (0..quarter)
        .map(|i| 1.0 / 10000f64.powf(i as f64 / quarter as f64))
        .collect();
    let mut out = Vec::with_capacity(grid * grid * dim);
    for row in 0..grid {
        for col in 0..grid {
            for pos in [row as f64, col as f64] {
                out.extend(omega.iter().map(|w| (pos * w).sin() as f32));
                out.extend(omega.iter().map(|w| (pos * w).cos() as f32));
            }
        }
    }
    Tensor::from_vec(out, (grid * grid, dim), device)
}

/// A bidirectional transformer over [projected context, masked tokens].
#[derive(Debug, Clone)]
struct Trunk {
    context_proj: Linear,
    blocks: Vec<Block>,
    norm: LayerNorm,
}

impl Trunk {
    fn new(context_dim: usize, cfg: &DecoderConfig, vb: VarBuilder) -> Result<Self> {
        let blocks = (0..cfg.layers)
            .map(|i| {
                Block::new(
                    cfg.width,
                    cfg.heads,
                    4 * cfg.width,
                    vb.pp(format!("blocks.{i}")),
                )
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            context_proj: linear(context_dim, cfg.width, vb.pp("context_proj"))?,
            blocks,
            norm: LayerNorm::new(cfg.width, vb.pp("norm"))?,
        })
    }

    /// `context`: `[b, c, context_dim]`, `masked`: `[b, m, width]` → `[b, m, width]`.
    fn forward(&self, context: &Tensor, masked: &Tensor) -> Result<Tensor> {
        let m = masked.dim(1)?;
        let mut xs = Tensor::cat(&[&self.context_proj.forward(context)?, masked], 1)?;
        for block in &self.blocks {
            xs = block.forward(&xs, None)?;
        }
        let c = xs.dim(1)? - m;
        self.norm.forward(&xs.narrow(1, c, m)?)
    }
}

/// Depth (1 channel) or image (3 channels; 4 for RGB-D) decoder over the patch grid.
#[derive(Debug, Clone)]
pub struct PatchDecoder {
    trunk: Trunk,
    mask_token: Tensor,
    pos: Tensor,
    head: Linear,
    patches: usize,
}

impl PatchDecoder {
    /// Predicts `channels` values per pixel of an `image_size²` image from
    /// context tokens of width `context_dim`.
    pub fn new(
        context_dim: usize,
        image_size: usize,
        channels: usize,
        cfg: &DecoderConfig,
        vb: VarBuilder,
    ) -> Result<Self> {
        let grid = image_size / cfg.patch_size;
        Ok(Self {
            trunk: Trunk::new(context_dim, cfg, vb.clone())?,
            mask_token: vb.get_with_hints(
                cfg.width,
                "mask_token",
                Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            )?,
            pos: sincos_2d(grid, cfg.width, vb.device())?,
            head: linear(
                cfg.width,
                cfg.patch_size * cfg.patch_size * channels,
                vb.pp("head"),
            )?,
            patches: grid * grid,
        })
    }

    /// `[b, c, context_dim]` → `[b, patches, patch² · channels]` (per-patch values,
    /// compared with per-patch normalised targets).
    pub fn forward(&self, context: &Tensor) -> Result<Tensor> {
        let b = context.dim(0)?;
        let masked = self
            .pos
            .broadcast_add(&self.mask_token)?
            .unsqueeze(0)?
            .broadcast_as((b, self.patches, self.mask_token.dim(0)?))?
            .contiguous()?;
        self.head.forward(&self.trunk.forward(context, &masked)?)
    }
}

/// The flow decoder: one masked token per point, seeded from its start pixel,
/// conditioned on the flow queries' final states; predicts L × coords per point.
#[derive(Debug, Clone)]
pub struct FlowDecoder {
    trunk: Trunk,
    mask_token: Tensor,
    start_embed: Linear,
    head: Linear,
    steps: usize,
    coords: usize,
    image_size: f64,
}

impl FlowDecoder {
    /// `steps` (L) × `coords` (3, or 2 for 2-D flow) per point.
    pub fn new(
        context_dim: usize,
        image_size: usize,
        steps: usize,
        coords: usize,
        cfg: &DecoderConfig,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(Self {
            trunk: Trunk::new(context_dim, cfg, vb.clone())?,
            mask_token: vb.get_with_hints(
                cfg.width,
                "mask_token",
                Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            )?,
            start_embed: linear(2, cfg.width, vb.pp("start_embed"))?,
            head: linear(cfg.width, steps * coords, vb.pp("head"))?,
            steps,
            coords,
            image_size: image_size as f64,
        })
    }

    /// `context`: `[b, l, context_dim]`, `start_px`: `[b, p, 2]` → τ̂ `[b, L, p, coords]`.
    pub fn forward(&self, context: &Tensor, start_px: &Tensor) -> Result<Tensor> {
        let (b, p, _) = start_px.dims3()?;
        let masked = self
            .start_embed
            .forward(&(start_px / self.image_size)?)?
            .broadcast_add(&self.mask_token)?;
        let out = self.head.forward(&self.trunk.forward(context, &masked)?)?;
        out.reshape((b, p, self.steps, self.coords))?
            .transpose(1, 2)?
            .contiguous()
    }
}

/// Split images `[b, channels, h, w]` into per-patch rows `[b, patches, patch² · channels]`
/// in the decoders' order (row-major patches, channel-last within a patch).
pub fn patchify(images: &Tensor, patch: usize) -> Result<Tensor> {
    let (b, c, h, w) = images.dims4()?;
    if !h.is_multiple_of(patch) || !w.is_multiple_of(patch) {
        candle_core::bail!("patchify: {h}x{w} is not a multiple of the {patch} px patch");
    }
    let (gh, gw) = (h / patch, w / patch);
    images
        .reshape((b, c, gh, patch, gw, patch))?
        .permute((0, 2, 4, 3, 5, 1))?
        .reshape((b, gh * gw, patch * patch * c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::DType;
    use candle_nn::VarMap;

    #[test]
    fn sincos_positions_are_distinct_and_follow_the_formula() {
        let p = sincos_2d(4, 8, &Device::Cpu)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        assert_eq!(p.len(), 16);
        // Row 0, column 0: sin(0) = 0 and cos(0) = 1 for both halves.
        assert_eq!(p[0], vec![0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
        // Patch (1, 2): first quarter is sin(1·ω).
        assert!((p[6][0] - 1f32.sin()).abs() < 1e-6 && (p[6][4] - 2f32.sin()).abs() < 1e-6);
        for i in 0..16 {
            for j in 0..i {
                assert_ne!(p[i], p[j], "patches {i} and {j} share a position");
            }
        }
    }

    #[test]
    fn decoders_predict_the_configured_shapes_and_train() {
        let cfg = DecoderConfig {
            width: 16,
            layers: 1,
            heads: 2,
            patch_size: 8,
        };
        let dev = Device::Cpu;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let depth = PatchDecoder::new(24, 32, 1, &cfg, vb.pp("depth")).unwrap();
        let ctx = Tensor::randn(0f32, 1.0, (2, 5, 24), &dev).unwrap();
        let out = depth.forward(&ctx).unwrap();
        assert_eq!(out.dims(), &[2, 16, 64]);
        let flow = FlowDecoder::new(24, 32, 6, 3, &cfg, vb.pp("flow")).unwrap();
        let start = Tensor::rand(0f32, 32.0, (2, 7, 2), &dev).unwrap();
        let tau = flow.forward(&ctx.narrow(1, 0, 2).unwrap(), &start).unwrap();
        assert_eq!(tau.dims(), &[2, 6, 7, 3]);
        let t1 = Tensor::randn(0f32, 1.0, out.dims(), &dev).unwrap();
        let t2 = Tensor::randn(0f32, 1.0, tau.dims(), &dev).unwrap();
        let loss = ((out - t1).unwrap().sqr().unwrap().mean_all().unwrap()
            + (tau - t2).unwrap().sqr().unwrap().mean_all().unwrap())
        .unwrap();
        crate::testing::assert_every_parameter_has_gradient(&varmap, &loss.backward().unwrap());
    }

    #[test]
    fn patchify_orders_patches_row_major_with_channels_last() {
        // 1 image, 2 channels, 4x4, patch 2: value = channel*100 + row*10 + col.
        let v: Vec<f32> = (0..2)
            .flat_map(|c| {
                (0..4).flat_map(move |r| (0..4).map(move |x| (c * 100 + r * 10 + x) as f32))
            })
            .collect();
        let img = Tensor::from_vec(v, (1, 2, 4, 4), &Device::Cpu).unwrap();
        let p = patchify(&img, 2)
            .unwrap()
            .squeeze(0)
            .unwrap()
            .to_vec2::<f32>()
            .unwrap();
        assert_eq!(p.len(), 4);
        // Patch 1 is the top-right 2x2: pixels (0,2) (0,3) (1,2) (1,3), each [ch0, ch1].
        assert_eq!(p[1], vec![2.0, 102.0, 3.0, 103.0, 12.0, 112.0, 13.0, 113.0]);
        assert!(patchify(&img, 3).is_err());
    }
}
