//! The frozen MAE ViT-B/16 vision encoder, with the tensor names of the public
//! MAE checkpoint (`mae_pretrain_vit_base.pth`, its `model` state dict):
//! `cls_token`, `pos_embed`, `patch_embed.proj.{weight,bias}`,
//! `blocks.{i}.{norm1,attn.qkv,attn.proj,norm2,mlp.fc1,mlp.fc2}.{weight,bias}`, `norm.*`.
//!
//! Frozen: it runs candle's fused layer norm and softmax, which are fast and need
//! no backward pass. The output is what [`crate::PolicyInput::vision`] takes per
//! view and step: CLS first, then one token per patch.

use std::path::Path;

use candle_core::{DType, Device, Module, Result, Tensor};
use candle_nn::{
    Conv2d, Conv2dConfig, LayerNorm, Linear, VarBuilder, conv2d, layer_norm, linear, ops,
};

/// Sizes of a ViT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VitConfig {
    /// Input side, pixels.
    pub image_size: usize,
    /// Patch side, pixels.
    pub patch_size: usize,
    /// Token width.
    pub width: usize,
    /// Blocks.
    pub depth: usize,
    /// Heads.
    pub heads: usize,
    /// MLP width.
    pub mlp: usize,
}

impl VitConfig {
    /// MAE ViT-B/16 at 224².
    pub fn mae_vit_b16() -> Self {
        Self {
            image_size: 224,
            patch_size: 16,
            width: 768,
            depth: 12,
            heads: 12,
            mlp: 3072,
        }
    }

    /// Matrix-multiply FLOPs of one image (patch embedding, every block's linear
    /// layers and attention; norms and activations are under 1 % and left out).
    pub fn flops(&self) -> u64 {
        let n = (self.patches() + 1) as u64;
        let w = self.width as u64;
        let patch_in = (3 * self.patch_size * self.patch_size) as u64;
        let embed = 2 * self.patches() as u64 * patch_in * w;
        let linear = 2 * n * (4 * w * w + 2 * w * self.mlp as u64);
        let attention = 2 * 2 * n * n * w;
        embed + self.depth as u64 * (linear + attention)
    }

    /// Patches per image.
    pub fn patches(&self) -> usize {
        (self.image_size / self.patch_size).pow(2)
    }
}

#[derive(Debug, Clone)]
struct VitBlock {
    norm1: LayerNorm,
    qkv: Linear,
    proj: Linear,
    norm2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    heads: usize,
}

impl VitBlock {
    fn new(c: &VitConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            norm1: layer_norm(c.width, 1e-6, vb.pp("norm1"))?,
            qkv: linear(c.width, 3 * c.width, vb.pp("attn.qkv"))?,
            proj: linear(c.width, c.width, vb.pp("attn.proj"))?,
            norm2: layer_norm(c.width, 1e-6, vb.pp("norm2"))?,
            fc1: linear(c.width, c.mlp, vb.pp("mlp.fc1"))?,
            fc2: linear(c.mlp, c.width, vb.pp("mlp.fc2"))?,
            heads: c.heads,
        })
    }

    fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        let (b, n, w) = xs.dims3()?;
        let hd = w / self.heads;
        let qkv = self
            .qkv
            .forward(&self.norm1.forward(xs)?)?
            .reshape((b, n, 3, self.heads, hd))?
            .permute((2, 0, 3, 1, 4))?;
        let (q, k, v) = (
            qkv.get(0)?.contiguous()?,
            qkv.get(1)?.contiguous()?,
            qkv.get(2)?.contiguous()?,
        );
        let attn = ops::softmax_last_dim(&(q.matmul(&k.t()?)? * (1.0 / (hd as f64).sqrt()))?)?;
        let out = attn.matmul(&v)?.transpose(1, 2)?.reshape((b, n, w))?;
        let xs = (xs + self.proj.forward(&out)?)?;
        let h = self.fc2.forward(&crate::kernels::gelu_erf(
            &self.fc1.forward(&self.norm2.forward(&xs)?)?,
        )?)?;
        &xs + h
    }
}

/// The encoder.
#[derive(Debug, Clone)]
pub struct Vit {
    patch_embed: Conv2d,
    cls_token: Tensor,
    pos_embed: Tensor,
    blocks: Vec<VitBlock>,
    norm: LayerNorm,
    cfg: VitConfig,
}

/// ImageNet mean and standard deviation (MAE's input normalisation).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// See [`IMAGENET_MEAN`].
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

impl Vit {
    /// Build from a var builder holding the public names (see the module docs).
    pub fn new(cfg: VitConfig, vb: VarBuilder) -> Result<Self> {
        let conv = Conv2dConfig {
            stride: cfg.patch_size,
            ..Default::default()
        };
        Ok(Self {
            patch_embed: conv2d(
                3,
                cfg.width,
                cfg.patch_size,
                conv,
                vb.pp("patch_embed.proj"),
            )?,
            cls_token: vb.get((1, 1, cfg.width), "cls_token")?,
            pos_embed: vb.get((1, cfg.patches() + 1, cfg.width), "pos_embed")?,
            blocks: (0..cfg.depth)
                .map(|i| VitBlock::new(&cfg, vb.pp(format!("blocks.{i}"))))
                .collect::<Result<_>>()?,
            norm: layer_norm(cfg.width, 1e-6, vb.pp("norm"))?,
            cfg,
        })
    }

    /// Load a checkpoint file: `.safetensors`, or the public `.pth` (its `model` dict).
    pub fn load(cfg: VitConfig, path: &Path, device: &Device) -> Result<Self> {
        let vb = match path.extension().and_then(|e| e.to_str()) {
            Some("pth") | Some("pt") => {
                VarBuilder::from_pth_with_state(path, DType::F32, "model", device)?
            }
            _ => {
                // SAFETY: the file is mapped read-only and not modified while loaded.
                unsafe { VarBuilder::from_mmaped_safetensors(&[path], DType::F32, device)? }
            }
        };
        Self::new(cfg, vb)
    }

    /// Normalised pixels `[b, 3, image_size, image_size]` → tokens `[b, 1 + patches, width]`.
    pub fn forward(&self, pixels: &Tensor) -> Result<Tensor> {
        let (b, _, h, w) = pixels.dims4()?;
        if h != self.cfg.image_size || w != self.cfg.image_size {
            candle_core::bail!(
                "vit: image is {w}x{h}, the encoder takes {0}x{0}; resize first",
                self.cfg.image_size
            );
        }
        let patches = self
            .patch_embed
            .forward(pixels)?
            .flatten_from(2)?
            .transpose(1, 2)?;
        let cls = self.cls_token.broadcast_as((b, 1, self.cfg.width))?;
        let mut xs = Tensor::cat(&[&cls.contiguous()?, &patches.contiguous()?], 1)?
            .broadcast_add(&self.pos_embed)?;
        for block in &self.blocks {
            xs = block.forward(&xs)?;
        }
        self.norm.forward(&xs)
    }

    /// RGB8 images `[b, h, w, 3]` (already `image_size` square) → normalised pixels.
    pub fn preprocess(rgb8: &Tensor) -> Result<Tensor> {
        let dev = rgb8.device();
        let mean = Tensor::new(&IMAGENET_MEAN, dev)?.reshape((1, 3, 1, 1))?;
        let std = Tensor::new(&IMAGENET_STD, dev)?.reshape((1, 3, 1, 1))?;
        let x = (rgb8.to_dtype(DType::F32)? / 255.0)?.permute((0, 3, 1, 2))?;
        x.broadcast_sub(&mean)?.broadcast_div(&std)
    }
}
