//! [`Config`]: every size of the model, with named presets.

use serde::{Deserialize, Serialize};

use crate::Variant;

/// Frozen vision encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VisionEncoder {
    /// MAE ViT-B/16 at 224×224 (the paper); tensor names of the public checkpoint.
    MaeVitB16,
    /// EfficientNet-Lite0, ImageNet weights from the PyPI package (works offline).
    EfficientNetLite0,
}

impl VisionEncoder {
    /// Width of the patch tokens it produces.
    pub fn width(self) -> usize {
        match self {
            Self::MaeVitB16 => 768,
            Self::EfficientNetLite0 => 320,
        }
    }
}

/// Frozen language encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LanguageEncoder {
    /// CLIP ViT-B/32 text tower (the paper), 512-d, L2-normalised.
    ClipVitB32,
    /// all-MiniLM-L6-v2 from the PyPI package (works offline), 384-d.
    MiniLmL6,
}

impl LanguageEncoder {
    /// Width of the sentence embedding.
    pub fn width(self) -> usize {
        match self {
            Self::ClipVitB32 => 512,
            Self::MiniLmL6 => 384,
        }
    }
}

/// Perceiver resampler per view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResamplerConfig {
    /// Cross-attention blocks.
    pub depth: usize,
    /// Attention heads.
    pub heads: usize,
    /// Width of one head.
    pub head_dim: usize,
    /// r: resampled tokens per view (the CLS token comes on top).
    pub latents: usize,
}

/// Bidirectional decoder over masked patch tokens (depth, image, flow).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoderConfig {
    /// Width.
    pub width: usize,
    /// Blocks.
    pub layers: usize,
    /// Heads.
    pub heads: usize,
    /// Side of one predicted patch, pixels.
    pub patch_size: usize,
}

/// CVAE action head (ACT / GR-MG).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CvaeConfig {
    /// Latent size.
    pub latent: usize,
    /// Width of the encoder and decoder.
    pub width: usize,
    /// Blocks of each.
    pub blocks: usize,
    /// Heads.
    pub heads: usize,
}

/// Loss weights: L = β·L_depth + γ·L_future + δ·L_flow + L_act, with
/// L_act = SmoothL1(arm) + α·BCE(gripper) + kl·KL.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossWeights {
    /// α, gripper BCE.
    pub alpha: f64,
    /// β, current depth.
    pub beta: f64,
    /// γ, future RGB-D.
    pub gamma: f64,
    /// δ, 3-D flow.
    pub delta: f64,
    /// CVAE KL term (1 in GR-MG).
    pub kl: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            alpha: 0.01,
            beta: 0.05,
            gamma: 0.1,
            delta: 0.1,
            kl: 1.0,
        }
    }
}

/// Every size of the model. Load from YAML (`deny_unknown_fields`: a typo is an error).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// T: timesteps in the window.
    pub history: usize,
    /// S: the future frame is at t + S.
    pub future_shift: usize,
    /// K: actions per chunk.
    pub action_chunk: usize,
    /// L: frames per flow track.
    pub flow_steps: usize,
    /// Tracked points per sample in training (a grid at inference).
    pub flow_points: usize,
    /// l: flow query vectors.
    pub flow_queries: usize,
    /// Square input image side, pixels.
    pub image_size: usize,
    /// Camera views (main, then wrist).
    pub views: usize,
    /// Vision encoder.
    pub vision: VisionEncoder,
    /// Language encoder.
    pub language: LanguageEncoder,
    /// Perceiver resampler.
    pub resampler: ResamplerConfig,
    /// d: backbone width.
    pub d_model: usize,
    /// Backbone blocks.
    pub layers: usize,
    /// Backbone heads.
    pub heads: usize,
    /// Backbone MLP width.
    pub mlp: usize,
    /// Arm action and proprio values (6 in the paper, 3 on Meta-World), gripper apart.
    pub arm_dims: usize,
    /// Depth, image and flow decoders.
    pub decoder: DecoderConfig,
    /// Action head.
    pub cvae: CvaeConfig,
    /// Which heads train.
    pub variant: Variant,
    /// Cross-embodiment pretraining: no proprio, no action, no wrist view.
    pub pretraining: bool,
    /// Loss weights.
    pub loss: LossWeights,
}

/// A configuration that cannot be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    /// A size is out of range.
    #[error("config `{field}`: {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is allowed.
        reason: String,
    },
    /// Unknown preset name.
    #[error("no config preset `{0}`; choose `paper` or `small`")]
    UnknownPreset(String),
    /// The YAML does not parse or has an unknown key.
    #[error("config: {0}")]
    Yaml(String),
}

impl Config {
    /// The paper's sizes (GR-MG backbone): T=10, S=3, K=5, L=6, 224², two views,
    /// MAE ViT-B/16 + resampler of 9 latents, d=384, 12 layers, 12 heads.
    pub fn paper() -> Self {
        Self {
            history: 10,
            future_shift: 3,
            action_chunk: 5,
            flow_steps: 6,
            flow_points: 1250,
            flow_queries: 9,
            image_size: 224,
            views: 2,
            vision: VisionEncoder::MaeVitB16,
            language: LanguageEncoder::ClipVitB32,
            resampler: ResamplerConfig {
                depth: 3,
                heads: 4,
                head_dim: 128,
                latents: 9,
            },
            d_model: 384,
            layers: 12,
            heads: 12,
            mlp: 1536,
            arm_dims: 6,
            decoder: DecoderConfig {
                width: 384,
                layers: 2,
                heads: 12,
                patch_size: 16,
            },
            cvae: CvaeConfig {
                latent: 32,
                width: 128,
                blocks: 4,
                heads: 4,
            },
            variant: Variant::ThreeD,
            pretraining: false,
            loss: LossWeights::default(),
        }
    }

    /// Trainable on 2 CPU cores in minutes: 96² images, the offline encoders, a
    /// narrow and shallow backbone, Meta-World's 3-d arm actions.
    pub fn small() -> Self {
        Self {
            history: 4,
            future_shift: 3,
            action_chunk: 5,
            flow_steps: 6,
            flow_points: 64,
            flow_queries: 2,
            image_size: 96,
            views: 2,
            vision: VisionEncoder::EfficientNetLite0,
            language: LanguageEncoder::MiniLmL6,
            resampler: ResamplerConfig {
                depth: 1,
                heads: 2,
                head_dim: 32,
                latents: 4,
            },
            d_model: 64,
            layers: 2,
            heads: 4,
            mlp: 256,
            arm_dims: 3,
            decoder: DecoderConfig {
                width: 64,
                layers: 1,
                heads: 4,
                patch_size: 16,
            },
            cvae: CvaeConfig {
                latent: 8,
                width: 64,
                blocks: 1,
                heads: 4,
            },
            variant: Variant::ThreeD,
            pretraining: false,
            loss: LossWeights::default(),
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "paper" => Ok(Self::paper()),
            "small" => Ok(Self::small()),
            other => Err(ConfigError::UnknownPreset(other.to_string())),
        }
    }

    /// Parse and check a YAML config.
    pub fn from_yaml(text: &str) -> Result<Self, ConfigError> {
        let cfg: Self = serde_yaml::from_str(text).map_err(|e| ConfigError::Yaml(e.to_string()))?;
        cfg.check()?;
        Ok(cfg)
    }

    /// Image tokens per view in the backbone: CLS plus r resampled.
    pub fn tokens_per_view(&self) -> usize {
        1 + self.resampler.latents
    }

    /// Views the model sees (the wrist view is dropped in pretraining).
    pub fn active_views(&self) -> usize {
        if self.pretraining { 1 } else { self.views }
    }

    /// Patches per side of the decoders' masked patch grid.
    pub fn patches_per_side(&self) -> usize {
        self.image_size / self.decoder.patch_size
    }

    /// Check the sizes fit together.
    pub fn check(&self) -> Result<(), ConfigError> {
        let bad = |field, reason: String| Err(ConfigError::Invalid { field, reason });
        for (field, v) in [
            ("history", self.history),
            ("action_chunk", self.action_chunk),
            ("flow_steps", self.flow_steps),
            ("image_size", self.image_size),
            ("views", self.views),
            ("d_model", self.d_model),
            ("layers", self.layers),
            ("heads", self.heads),
        ] {
            if v == 0 {
                return bad(field, "must be at least 1".into());
            }
        }
        if !self.d_model.is_multiple_of(self.heads) {
            return bad(
                "heads",
                format!(
                    "{} heads do not divide d_model {}",
                    self.heads, self.d_model
                ),
            );
        }
        if !self.decoder.width.is_multiple_of(self.decoder.heads.max(1)) {
            return bad(
                "decoder.heads",
                format!(
                    "{} heads do not divide width {}",
                    self.decoder.heads, self.decoder.width
                ),
            );
        }
        if self.decoder.patch_size == 0 || !self.image_size.is_multiple_of(self.decoder.patch_size)
        {
            return bad(
                "decoder.patch_size",
                format!("must divide image_size {}", self.image_size),
            );
        }
        if self.variant.has_flow() && self.flow_queries == 0 {
            return bad(
                "flow_queries",
                format!("variant {:?} has flow: needs at least 1", self.variant),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_preset_has_the_papers_numbers() {
        let c = Config::paper();
        assert_eq!(
            (c.history, c.future_shift, c.action_chunk, c.flow_steps),
            (10, 3, 5, 6)
        );
        assert_eq!((c.d_model, c.layers, c.heads, c.mlp), (384, 12, 12, 1536));
        assert_eq!(
            (
                c.resampler.depth,
                c.resampler.heads,
                c.resampler.head_dim,
                c.resampler.latents
            ),
            (3, 4, 128, 9)
        );
        assert_eq!((c.tokens_per_view(), c.image_size, c.views), (10, 224, 2));
        assert_eq!(
            c.loss,
            LossWeights {
                alpha: 0.01,
                beta: 0.05,
                gamma: 0.1,
                delta: 0.1,
                kl: 1.0
            }
        );
        assert_eq!((c.cvae.latent, c.cvae.width, c.cvae.blocks), (32, 128, 4));
        c.check().unwrap();
        Config::small().check().unwrap();
    }

    #[test]
    fn yaml_roundtrips_and_rejects_typos() {
        let c = Config::small();
        let text = serde_yaml::to_string(&c).unwrap();
        assert_eq!(Config::from_yaml(&text).unwrap(), c);
        let typo = text.replace("d_model:", "d_modle:");
        let err = Config::from_yaml(&typo).unwrap_err().to_string();
        assert!(err.contains("d_modle"), "{err}");
        let bad_heads = text.replace("heads: 4\nmlp", "heads: 5\nmlp");
        assert!(matches!(
            Config::from_yaml(&bad_heads),
            Err(ConfigError::Invalid { field: "heads", .. })
        ));
        assert_eq!(
            Config::preset("big"),
            Err(ConfigError::UnknownPreset("big".into()))
        );
    }
}
