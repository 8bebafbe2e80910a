//! One training batch cut from [`Prepared`]: the model inputs and every target of
//! the paper's loss, all under one shift per sample.
//!
//! Targets:
//! - action chunk `[b, K, arm + 1]`: arm values normalised, gripper as {0, 1};
//! - current depth `[b, views, patches, patch²]` and future RGB(-D)
//!   `[b, views, patches, patch² · 3 (+ patch²)]`, each patch normalised (MAE);
//! - flow `[b, L, P, coords]`: (u − u₀)/side, (v − v₀)/side and z − z₀ (m) of P
//!   points sampled from the main view's tracks at t (a quarter moving, as the
//!   paper samples), with a mask of the steps where the point is visible.

use candle_core::{DType, Device, Result, Tensor};
use foresight_model::decoder::patchify;
use foresight_model::loss::normalize_patches;
use foresight_model::processor::Normalizer;
use foresight_model::{Config, PolicyInput};
use foresight_tracking::sample_points;
use rand::{Rng, rngs::StdRng};

use crate::prepare::{Prepared, StepData, shifted_depth};
use crate::shift::{Shift, shift_rgb8};

/// A batch.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Model inputs.
    pub input: PolicyInput,
    /// True chunk.
    pub chunk: Tensor,
    /// Current depth targets.
    pub depth: Option<Tensor>,
    /// Future RGB(-D) targets.
    pub future: Option<Tensor>,
    /// Flow targets and their visibility mask `[b, L, P, 1]`.
    pub flow: Option<(Tensor, Tensor)>,
}

/// Per-patch normalised patches of `[n, c, side, side]` images.
fn patch_targets(
    images: Vec<f32>,
    n: usize,
    c: usize,
    cfg: &Config,
    dev: &Device,
) -> Result<Tensor> {
    let side = cfg.image_size;
    let t = Tensor::from_vec(images, (n, side, side, c), dev)?.permute((0, 3, 1, 2))?;
    normalize_patches(&patchify(&t.contiguous()?, cfg.decoder.patch_size)?)
}

fn rgb_f32(s: &StepData, view: usize, side: usize, shift: Shift) -> Vec<f32> {
    shift_rgb8(&s.rgb[view], side, shift)
        .into_iter()
        .map(|v| v as f32 / 255.0)
        .collect()
}

/// Build the batch of `windows` (indices into `p.windows`), each under the shift
/// `shift_of[i]`.
pub fn make_batch(
    p: &Prepared,
    cfg: &Config,
    norm: &Normalizer,
    windows: &[usize],
    shift_of: &[usize],
    rng: &mut StdRng,
    dev: &Device,
) -> Result<Batch> {
    let b = windows.len();
    let (t_len, views, side) = (cfg.history, cfg.active_views(), cfg.image_size);
    let v = cfg.variant;
    let mut token_rows = Vec::with_capacity(b);
    let (mut lang, mut proprio, mut chunk) = (Vec::new(), Vec::new(), Vec::new());
    let (mut depth, mut future_rgb, mut future_d) = (Vec::new(), Vec::new(), Vec::new());
    let (pts, l_steps, coords) = (cfg.flow_points, cfg.flow_steps, v.flow_coords());
    let (mut start, mut flow, mut mask) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &w) in windows.iter().enumerate() {
        let win = &p.windows.windows[w];
        let ep = &p.episodes[win.episode];
        let shift_idx = shift_of[i];
        let shift = p.shifts[shift_idx];
        let rows: Vec<u32> = win
            .history
            .iter()
            .map(|&s| (ep.first_row + s) as u32)
            .collect();
        token_rows.push(p.tokens[shift_idx].index_select(&Tensor::new(rows.as_slice(), dev)?, 0)?);
        lang.push(ep.language as u32);
        for &s in &win.history {
            proprio.extend(norm.proprio(&ep.steps[s].proprio));
        }
        for &s in &win.actions {
            chunk.extend(norm.action_target(&ep.steps[s].action));
        }
        let now = &ep.steps[*win.history.last().unwrap_or(&0)];
        let fut = &ep.steps[win.future];
        for view in 0..views {
            if v.has_current_depth() {
                depth.extend(shifted_depth(now, view, side, shift));
            }
            if v.has_future() {
                future_rgb.extend(rgb_f32(fut, view, side, shift));
                if v.future_has_depth() {
                    future_d.extend(shifted_depth(fut, view, side, shift));
                }
            }
        }
        // Flow: P points of the tracks that start now, shifted with the images.
        let (dx, dy) = (shift.dx as f32, shift.dy as f32);
        match &now.tracks {
            Some(tr) if tr.points > 0 && tr.steps == l_steps => {
                let picked = sample_points(tr, pts, 0.25, 1.0, rng.random());
                for p_i in 0..pts {
                    let q = p_i % picked.points;
                    let [u0, v0, _] = picked.at(0, q);
                    start.extend([u0 + dx, v0 + dy]);
                }
                for l in 0..l_steps {
                    for p_i in 0..pts {
                        let q = p_i % picked.points;
                        let [u0, v0, z0] = picked.at(0, q);
                        let [u, vv, z] = picked.at(l, q);
                        let vis = picked.visible[q] && picked.visible[l * picked.points + q];
                        let full = [(u - u0) / side as f32, (vv - v0) / side as f32, z - z0];
                        flow.extend(&full[..coords]);
                        mask.push(if vis { 1f32 } else { 0.0 });
                    }
                }
            }
            _ => {
                // No tracks here (the episode's last L − 1 steps): no flow loss.
                for _ in 0..pts {
                    start.extend([
                        rng.random_range(0.0..side as f32),
                        rng.random_range(0.0..side as f32),
                    ]);
                }
                flow.extend(std::iter::repeat_n(0f32, l_steps * pts * coords));
                mask.extend(std::iter::repeat_n(0f32, l_steps * pts));
            }
        }
    }
    let a = cfg.arm_dims + 1;
    let lang_idx = Tensor::new(lang.as_slice(), dev)?;
    let input = PolicyInput {
        language: p.language.index_select(&lang_idx, 0)?,
        vision: Tensor::stack(&token_rows, 0)?,
        proprio: Tensor::from_vec(proprio, (b, t_len, a), dev)?,
        start_px: Tensor::from_vec(start, (b, pts, 2), dev)?,
    };
    let per_view = |t: Tensor| -> Result<Tensor> {
        let (_, patches, width) = t.dims3()?;
        t.reshape((b, views, patches, width))
    };
    let depth = v
        .has_current_depth()
        .then(|| per_view(patch_targets(depth, b * views, 1, cfg, dev)?))
        .transpose()?;
    let future = if v.has_future() {
        let rgb = per_view(patch_targets(future_rgb, b * views, 3, cfg, dev)?)?;
        Some(if v.future_has_depth() {
            let d = per_view(patch_targets(future_d, b * views, 1, cfg, dev)?)?;
            Tensor::cat(&[&rgb, &d], 3)?
        } else {
            rgb
        })
    } else {
        None
    };
    let flow = v
        .has_flow()
        .then(|| -> Result<(Tensor, Tensor)> {
            Ok((
                Tensor::from_vec(flow, (b, l_steps, pts, coords), dev)?,
                Tensor::from_vec(mask, (b, l_steps, pts, 1), dev)?,
            ))
        })
        .transpose()?;
    Ok(Batch {
        input,
        chunk: Tensor::from_vec(chunk, (b, cfg.action_chunk, a), dev)?.to_dtype(DType::F32)?,
        depth,
        future,
        flow,
    })
}
