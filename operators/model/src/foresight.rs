//! Viewing the aux heads: their predictions turned back into images, depth maps
//! and point tracks at the model's resolution.
//!
//! The depth and future heads predict per-patch normalised values (MAE's
//! pixel-wise targets, [`normalize_patches`](crate::loss::normalize_patches)), which
//! carry no absolute level. For viewing they are put back on the scale of the
//! current frame: each predicted patch takes the mean and standard deviation of
//! the same patch of the current RGB (or depth), as MAE's own visualisation takes
//! the stats of the visible patches. So the picture shows the predicted *structure*
//! of each patch at the current frame's brightness and depth level. The flow head
//! predicts displacements: (u − u₀)/side, (v − v₀)/side and z − z₀ in metres, added
//! here to the start pixels and to the current depth under them.

use candle_core::{D, Device, Result, Tensor};

use crate::decoder::patchify;
use crate::{Config, PolicyOutput};

/// Patches `[b, patches, patch² · channels]` in [`patchify`]'s order back to
/// images `[b, channels, h, w]` of a square grid of patches.
pub fn unpatchify(patches: &Tensor, patch: usize, channels: usize) -> Result<Tensor> {
    let (b, n, values) = patches.dims3()?;
    let grid = (n as f64).sqrt().round() as usize;
    if grid * grid != n || values != patch * patch * channels {
        candle_core::bail!(
            "unpatchify: {n} patches of {values} values are not a square grid of {patch}² × {channels}"
        );
    }
    patches
        .reshape((b, grid, grid, patch, patch, channels))?
        .permute((0, 5, 1, 3, 2, 4))?
        .reshape((b, channels, grid * patch, grid * patch))
}

/// Put per-patch normalised `pred` `[.., patches, values]` on the scale of
/// `reference` (same shape): each patch gets the reference patch's mean and
/// standard deviation (the inverse of `normalize_patches` when `reference` is
/// the normalised tensor's source).
pub fn denormalize_patches(pred: &Tensor, reference: &Tensor) -> Result<Tensor> {
    let mean = reference.mean_keepdim(D::Minus1)?;
    let var = reference
        .broadcast_sub(&mean)?
        .sqr()?
        .mean_keepdim(D::Minus1)?;
    pred.broadcast_mul(&(var + 1e-6)?.sqrt()?)?
        .broadcast_add(&mean)
}

/// One view's current frame at the model's size: the reference scale.
#[derive(Debug, Clone, Copy)]
pub struct CurrentView<'a> {
    /// RGB8, `side × side × 3`, row-major.
    pub rgb: &'a [u8],
    /// Depth in metres, `side × side`, if the frame has depth.
    pub depth_m: Option<&'a [f32]>,
}

/// The aux heads' predictions for one view, each `side × side`, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ViewForesight {
    /// Current depth (m), from the depth head.
    pub depth_m: Option<Vec<f32>>,
    /// RGB8 of the frame `future_shift` steps ahead.
    pub future_rgb: Option<Vec<u8>>,
    /// Depth (m) of the frame `future_shift` steps ahead (variants with future depth).
    pub future_depth_m: Option<Vec<f32>>,
}

/// Everything the aux heads predicted at one step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Foresight {
    /// Per view, in the config's view order.
    pub views: Vec<ViewForesight>,
    /// Predicted tracks of the main view, `flow_steps × flow_points × 3` values
    /// (u px, v px, z m at the model's size), as in `foresight_msgs::Tracks`.
    pub tracks_uvz: Option<Vec<f32>>,
}

fn depth_reference(d: &[f32], side: usize, patch: usize, dev: &Device) -> Result<Tensor> {
    // Holes (non-finite) would poison a patch's stats: they count as 0 m.
    let clean: Vec<f32> = d
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    patchify(&Tensor::from_vec(clean, (1, 1, side, side), dev)?, patch)
}

/// Denormalise, unpatchify and flatten one view's `[1, patches, values]` prediction.
fn to_image(pred: &Tensor, reference: &Tensor, patch: usize, channels: usize) -> Result<Tensor> {
    unpatchify(&denormalize_patches(pred, reference)?, patch, channels)?
        .squeeze(0)?
        .permute((1, 2, 0))?
        .flatten_all()
}

/// Decode the aux outputs of sample 0 of `out` against the current frames
/// (`current[v]` for view `v`) and the flow queries' start pixels `[(u, v)]`.
pub fn decode(
    cfg: &Config,
    out: &PolicyOutput,
    current: &[CurrentView],
    start_px: &[[f32; 2]],
) -> Result<Foresight> {
    let (side, patch) = (cfg.image_size, cfg.decoder.patch_size);
    // The references live where the predictions do.
    let dev = &[&out.depth, &out.future, &out.flow]
        .into_iter()
        .flatten()
        .next()
        .map_or(Device::Cpu, |t| t.device().clone());
    let rgb_values = patch * patch * 3;
    let mut views = Vec::with_capacity(current.len());
    for (v, cur) in current.iter().enumerate() {
        if cur.rgb.len() != side * side * 3 {
            candle_core::bail!(
                "foresight: view {v} has {} RGB values, the model's size needs {side}×{side}×3",
                cur.rgb.len()
            );
        }
        let rgb = Tensor::from_vec(cur.rgb.to_vec(), (1, side, side, 3), dev)?
            .to_dtype(candle_core::DType::F32)?
            .affine(1.0 / 255.0, 0.0)?
            .permute((0, 3, 1, 2))?
            .contiguous()?;
        let rgb_ref = patchify(&rgb, patch)?;
        let depth_ref = match cur.depth_m {
            Some(d) if d.len() == side * side => Some(depth_reference(d, side, patch, dev)?),
            _ => None,
        };
        let view_pred = |t: &Option<Tensor>| -> Result<Option<Tensor>> {
            t.as_ref().map(|t| t.get(0)?.narrow(0, v, 1)).transpose()
        };
        let mut vf = ViewForesight::default();
        if let (Some(pred), Some(dref)) = (view_pred(&out.depth)?, &depth_ref) {
            vf.depth_m = Some(to_image(&pred, dref, patch, 1)?.to_vec1()?);
        }
        if let Some(pred) = view_pred(&out.future)? {
            let rgb_pred = pred.narrow(2, 0, rgb_values)?;
            let img = to_image(&rgb_pred, &rgb_ref, patch, 3)?.clamp(0f32, 1f32)?;
            vf.future_rgb = Some(
                img.affine(255.0, 0.5)?
                    .to_dtype(candle_core::DType::U8)?
                    .to_vec1()?,
            );
            let extra = pred.dim(2)? - rgb_values;
            if let (true, Some(dref)) = (extra > 0, &depth_ref) {
                let d = pred.narrow(2, rgb_values, extra)?;
                vf.future_depth_m = Some(to_image(&d, dref, patch, 1)?.to_vec1()?);
            }
        }
        views.push(vf);
    }
    let tracks_uvz = match &out.flow {
        Some(flow) => {
            let flow = flow.get(0)?.to_vec3::<f32>()?;
            // z₀: the main view's current depth, measured or else predicted.
            let main_depth: Option<Vec<f32>> = current
                .first()
                .and_then(|c| c.depth_m.map(<[f32]>::to_vec))
                .or_else(|| views.first().and_then(|v| v.depth_m.clone()));
            let z0 = |[u, v]: [f32; 2]| -> f32 {
                let (c, r) = (
                    u.clamp(0.0, side as f32 - 1.0),
                    v.clamp(0.0, side as f32 - 1.0),
                );
                main_depth
                    .as_ref()
                    .map(|d| d[r as usize * side + c as usize])
                    .filter(|z| z.is_finite())
                    .unwrap_or(0.0)
            };
            let mut uvz = Vec::with_capacity(flow.len() * start_px.len() * 3);
            for step in &flow {
                if step.len() != start_px.len() {
                    candle_core::bail!(
                        "foresight: the flow has {} points, {} start pixels were given",
                        step.len(),
                        start_px.len()
                    );
                }
                for (d, &s) in step.iter().zip(start_px) {
                    let dz = d.get(2).copied().unwrap_or(0.0);
                    uvz.extend([
                        s[0] + d[0] * side as f32,
                        s[1] + d[1] * side as f32,
                        z0(s) + dz,
                    ]);
                }
            }
            Some(uvz)
        }
        None => None,
    };
    Ok(Foresight { views, tracks_uvz })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::normalize_patches;

    #[test]
    fn unpatchify_inverts_patchify_and_denormalize_inverts_normalize() {
        let dev = Device::Cpu;
        let img = Tensor::rand(0f32, 1.0, (2, 3, 16, 16), &dev).unwrap();
        let p = patchify(&img, 4).unwrap();
        let back = unpatchify(&p, 4, 3).unwrap();
        let diff = (back - &img).unwrap().abs().unwrap().max_all().unwrap();
        assert_eq!(diff.to_scalar::<f32>().unwrap(), 0.0);
        let normed = normalize_patches(&p).unwrap();
        let restored = denormalize_patches(&normed, &p).unwrap();
        let diff = (restored - &p).unwrap().abs().unwrap().max_all().unwrap();
        assert!(diff.to_scalar::<f32>().unwrap() < 1e-4);
        assert!(unpatchify(&p, 4, 1).is_err());
    }

    #[test]
    fn decode_restores_a_perfect_prediction_and_moves_tracks_by_the_flow() {
        let mut cfg = Config::small();
        cfg.image_size = 16;
        cfg.decoder.patch_size = 4;
        let dev = Device::Cpu;
        let (side, patch) = (16usize, 4usize);
        let rgb: Vec<u8> = (0..side * side * 3).map(|i| (i * 7 % 251) as u8).collect();
        let depth: Vec<f32> = (0..side * side).map(|i| 0.5 + i as f32 / 512.0).collect();
        // The heads predict exactly the normalised current frame.
        let rgb_t = Tensor::from_vec(rgb.clone(), (1, side, side, 3), &dev)
            .unwrap()
            .to_dtype(candle_core::DType::F32)
            .unwrap()
            .affine(1.0 / 255.0, 0.0)
            .unwrap()
            .permute((0, 3, 1, 2))
            .unwrap()
            .contiguous()
            .unwrap();
        let rgb_n = normalize_patches(&patchify(&rgb_t, patch).unwrap()).unwrap();
        let d_t = Tensor::from_vec(depth.clone(), (1, 1, side, side), &dev).unwrap();
        let d_n = normalize_patches(&patchify(&d_t, patch).unwrap()).unwrap();
        let future = Tensor::cat(&[&rgb_n, &d_n], 2)
            .unwrap()
            .unsqueeze(0)
            .unwrap();
        // Flow: every point moves +2 px right, 0 down, +0.1 m, at step 1.
        let (l, pts) = (2usize, 3usize);
        let mut f = vec![0f32; l * pts * 3];
        for p in 0..pts {
            f[(pts + p) * 3] = 2.0 / side as f32;
            f[(pts + p) * 3 + 2] = 0.1;
        }
        let out = PolicyOutput {
            action: None,
            depth: Some(d_n.unsqueeze(0).unwrap()),
            future: Some(future),
            flow: Some(Tensor::from_vec(f, (1, l, pts, 3), &dev).unwrap()),
        };
        let cur = [CurrentView {
            rgb: &rgb,
            depth_m: Some(&depth),
        }];
        let start = [[1.0, 1.0], [5.0, 2.0], [9.0, 15.0]];
        let fs = decode(&cfg, &out, &cur, &start).unwrap();
        let v = &fs.views[0];
        let worst_rgb = v.future_rgb.as_ref().unwrap().iter().zip(&rgb);
        assert!(worst_rgb.map(|(a, b)| a.abs_diff(*b)).max().unwrap() <= 1);
        for pred in [&v.depth_m, &v.future_depth_m] {
            let err = pred.as_ref().unwrap().iter().zip(&depth);
            assert!(err.map(|(a, b)| (a - b).abs()).fold(0f32, f32::max) < 1e-4);
        }
        let uvz = fs.tracks_uvz.unwrap();
        for (p, s) in start.iter().enumerate() {
            let z0 = depth[s[1] as usize * side + s[0] as usize];
            assert_eq!(&uvz[p * 3..p * 3 + 3], &[s[0], s[1], z0]);
            let moved = &uvz[(pts + p) * 3..(pts + p) * 3 + 3];
            assert!((moved[0] - s[0] - 2.0).abs() < 1e-5 && moved[1] == s[1]);
            assert!((moved[2] - z0 - 0.1).abs() < 1e-5);
        }
        // A frame of the wrong size is an error that says so.
        let short = [CurrentView {
            rgb: &rgb[..10],
            depth_m: None,
        }];
        let err = decode(&cfg, &out, &short, &start).unwrap_err().to_string();
        assert!(err.contains("view 0"), "{err}");
    }
}
