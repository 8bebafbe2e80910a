//! The processor (LeRobot's split): what turns raw camera and robot values into
//! model inputs and model outputs back into robot actions — the frozen vision
//! encoder, image resizing, and the proprio and action normalisation whose
//! statistics are saved beside the weights ([`NormStats`]).

use std::path::Path;

use candle_core::{DType, Device, Result, Tensor};
use image::{ImageBuffer, Luma, Rgb, imageops::FilterType};

use crate::checkpoint::NormStats;
use crate::efficientnet::EfficientNetLite0;
use crate::vit::{Vit, VitConfig};
use crate::{Config, VisionEncoder};

/// A frozen vision encoder, chosen by [`VisionEncoder`].
#[derive(Debug, Clone)]
pub enum Vision {
    /// MAE ViT-B/16.
    Mae(Vit),
    /// EfficientNet-Lite0.
    EfficientNet(EfficientNetLite0),
}

impl Vision {
    /// Load the encoder the config names from `models_dir`
    /// (`efficientnet-lite0.safetensors` or `mae_pretrain_vit_base.pth`).
    pub fn load(kind: VisionEncoder, models_dir: &Path, device: &Device) -> Result<Self> {
        Ok(match kind {
            VisionEncoder::EfficientNetLite0 => Self::EfficientNet(EfficientNetLite0::load(
                &models_dir.join("efficientnet-lite0.safetensors"),
                device,
            )?),
            VisionEncoder::MaeVitB16 => {
                let path = models_dir.join("mae_pretrain_vit_base.pth");
                if !path.exists() {
                    candle_core::bail!(
                        "mae vit-b/16: no weights at {}; the paper preset needs the public MAE \
                         checkpoint there (the `small` preset runs on the shipped encoders)",
                        path.display()
                    );
                }
                Self::Mae(Vit::load(VitConfig::mae_vit_b16(), &path, device)?)
            }
        })
    }

    /// RGB8 images `[b, size, size, 3]` → tokens `[b, 1 + patches, width]`, CLS first.
    pub fn encode(&self, rgb8: &Tensor) -> Result<Tensor> {
        match self {
            Self::Mae(v) => v.forward(&Vit::preprocess(rgb8)?),
            Self::EfficientNet(e) => e.forward(&EfficientNetLite0::preprocess(rgb8)?),
        }
    }
}

/// Why a frame cannot be processed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrameError {
    /// The buffer does not hold `width × height` pixels.
    #[error("{what}: {len} values for a {width}x{height} image; expected {expected}")]
    Size {
        /// rgb or depth.
        what: &'static str,
        /// Values given.
        len: usize,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Values expected.
        expected: usize,
    },
}

/// RGB8 `width × height` → `size × size` (bilinear).
pub fn resize_rgb8(
    rgb: &[u8],
    width: u32,
    height: u32,
    size: u32,
) -> std::result::Result<Vec<u8>, FrameError> {
    let expected = (width * height * 3) as usize;
    let img: ImageBuffer<Rgb<u8>, _> =
        ImageBuffer::from_raw(width, height, rgb).ok_or(FrameError::Size {
            what: "rgb",
            len: rgb.len(),
            width,
            height,
            expected,
        })?;
    if width == size && height == size {
        return Ok(rgb.to_vec());
    }
    Ok(image::imageops::resize(&img, size, size, FilterType::Triangle).into_raw())
}

/// Depth in metres `width × height` → `size × size` (nearest: no depth is
/// invented between a near edge and the far background).
pub fn resize_depth(
    depth_m: &[f32],
    width: u32,
    height: u32,
    size: u32,
) -> std::result::Result<Vec<f32>, FrameError> {
    let img: ImageBuffer<Luma<f32>, _> =
        ImageBuffer::from_raw(width, height, depth_m).ok_or(FrameError::Size {
            what: "depth",
            len: depth_m.len(),
            width,
            height,
            expected: (width * height) as usize,
        })?;
    if width == size && height == size {
        return Ok(depth_m.to_vec());
    }
    Ok(image::imageops::resize(&img, size, size, FilterType::Nearest).into_raw())
}

/// Normalisation of proprio and actions: arm values by mean and standard
/// deviation; the gripper columns are not scaled (proprio: the opening; action:
/// a {0, 1} close target).
#[derive(Debug, Clone)]
pub struct Normalizer {
    stats: NormStats,
}

impl Normalizer {
    /// From saved statistics (checked against the config's widths).
    pub fn new(cfg: &Config, stats: NormStats) -> Result<Self> {
        let n = cfg.arm_dims + 1;
        for (name, v) in [
            ("proprio_mean", &stats.proprio_mean),
            ("proprio_std", &stats.proprio_std),
            ("action_mean", &stats.action_mean),
            ("action_std", &stats.action_std),
        ] {
            if v.len() != n {
                candle_core::bail!(
                    "normalization.json: `{name}` has {} values, the config needs {n}",
                    v.len()
                );
            }
        }
        Ok(Self { stats })
    }

    /// Statistics of rows of proprio and actions (std floored at 1e-3).
    pub fn fit(proprio: &[Vec<f32>], actions: &[Vec<f32>]) -> NormStats {
        let moments = |rows: &[Vec<f32>]| {
            let n = rows.first().map_or(0, Vec::len);
            let count = rows.len().max(1) as f32;
            let mean: Vec<f32> = (0..n)
                .map(|i| rows.iter().map(|r| r[i]).sum::<f32>() / count)
                .collect();
            let std = (0..n)
                .map(|i| {
                    let var = rows.iter().map(|r| (r[i] - mean[i]).powi(2)).sum::<f32>() / count;
                    var.sqrt().max(1e-3)
                })
                .collect();
            (mean, std)
        };
        let (proprio_mean, proprio_std) = moments(proprio);
        let (action_mean, action_std) = moments(actions);
        NormStats {
            proprio_mean,
            proprio_std,
            action_mean,
            action_std,
        }
    }

    /// The statistics.
    pub fn stats(&self) -> &NormStats {
        &self.stats
    }

    /// Normalised proprio: arm columns by the statistics; the gripper opening
    /// passes through (the embedding thresholds it at 0.5).
    pub fn proprio(&self, raw: &[f32]) -> Vec<f32> {
        let s = &self.stats;
        let arm = raw.len().saturating_sub(1);
        let mut out: Vec<f32> = raw[..arm]
            .iter()
            .zip(s.proprio_mean.iter().zip(&s.proprio_std))
            .map(|(x, (m, sd))| (x - m) / sd)
            .collect();
        out.extend(raw.get(arm));
        out
    }

    /// A raw action row → model target: arm normalised, gripper as 1 (close) or 0.
    pub fn action_target(&self, raw: &[f32]) -> Vec<f32> {
        let s = &self.stats;
        let arm = raw.len().saturating_sub(1);
        let mut out: Vec<f32> = raw[..arm]
            .iter()
            .zip(s.action_mean.iter().zip(&s.action_std))
            .map(|(x, (m, sd))| (x - m) / sd)
            .collect();
        out.push(if raw.get(arm).copied().unwrap_or(0.0) > 0.0 {
            1.0
        } else {
            0.0
        });
        out
    }

    /// Model output → a raw action row: arm de-normalised, gripper ±1 from its logit.
    pub fn action(&self, arm: &[f32], gripper_logit: f32) -> Vec<f32> {
        let s = &self.stats;
        let mut out: Vec<f32> = arm
            .iter()
            .zip(s.action_mean.iter().zip(&s.action_std))
            .map(|(x, (m, sd))| x * sd + m)
            .collect();
        out.push(if gripper_logit > 0.0 { 1.0 } else { -1.0 });
        out
    }
}

/// Rows of RGB8 images as a `[n, size, size, 3]` u8 tensor.
pub fn rgb_tensor(images: &[Vec<u8>], size: usize, device: &Device) -> Result<Tensor> {
    let flat: Vec<u8> = images.concat();
    Tensor::from_vec(flat, (images.len(), size, size, 3), device)?.to_dtype(DType::U8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_round_trip_through_the_normalizer_and_bad_sizes_are_named() {
        let cfg = Config::small();
        let rows = vec![vec![0.1, -0.2, 0.3, 1.0], vec![0.3, 0.2, -0.1, -1.0]];
        let stats = Normalizer::fit(&rows, &rows);
        let n = Normalizer::new(&cfg, stats).unwrap();
        for r in &rows {
            let t = n.action_target(r);
            assert_eq!(t[3], if r[3] > 0.0 { 1.0 } else { 0.0 });
            let back = n.action(&t[..3], if t[3] > 0.5 { 2.0 } else { -2.0 });
            for (a, b) in back.iter().zip(r) {
                assert!((a - b).abs() < 1e-5, "{back:?} vs {r:?}");
            }
        }
        let mut bad = Normalizer::fit(&rows, &rows);
        bad.action_std.pop();
        let err = Normalizer::new(&cfg, bad).unwrap_err().to_string();
        assert!(err.contains("action_std"), "{err}");
        let err = resize_rgb8(&[0; 10], 4, 4, 2).unwrap_err();
        assert!(
            matches!(err, FrameError::Size { expected: 48, .. }),
            "{err}"
        );
        assert_eq!(resize_depth(&[1.0; 16], 4, 4, 2).unwrap(), vec![1.0; 4]);
    }
}
