//! `--foresight`: the aux heads run at every step and their predictions go out as
//! ordinary messages, so the viewer draws them and the recorder keeps them.
//!
//! Per camera `cam` of the policy, at the model's size (`image_size`²), with the
//! header of the step that made the prediction:
//! - `cam_now` (CameraFrame): the current RGB as the model saw it, and the depth
//!   head's current depth (variants with it);
//! - `cam_future` (CameraFrame): the predicted RGB(-D) `future_shift` steps ahead
//!   (variants with the future head);
//! - tracks on `main_now` (Tracks): the flow head's L-step tracks from the grid of
//!   start pixels (variants with flow; 2-D flow keeps the start depth).
//!
//! Per-patch normalised predictions are shown on the current frame's per-patch
//! scale (see `foresight_model::foresight`). Intrinsics are scaled to the model's
//! size; the camera pose is the current frame's.

use foresight_model::foresight::{CurrentView, decode};
use foresight_model::processor::resize_depth;
use foresight_model::{Config, PolicyOutput};
use foresight_msgs::{CameraFrame, Header, Intrinsics, Tracks};

/// A policy camera's current frame, kept for the step's foresight.
#[derive(Debug, Clone)]
pub struct Current {
    camera: String,
    rgb: Vec<u8>,
    depth_m: Option<Vec<f32>>,
    intrinsics: Intrinsics,
    world_from_camera: [f64; 16],
}

impl Current {
    /// `rgb` is the frame already resized to `side`²; its depth is resized here.
    pub fn new(f: &CameraFrame, rgb: Vec<u8>, side: usize) -> eyre::Result<Self> {
        let depth_m = f
            .depth_m
            .as_ref()
            .map(|d| resize_depth(d, f.width, f.height, side as u32))
            .transpose()
            .map_err(|e| eyre::eyre!("camera `{}`: {e}", f.camera))?;
        let (sx, sy) = (side as f64 / f.width as f64, side as f64 / f.height as f64);
        let k = f.intrinsics;
        Ok(Self {
            camera: f.camera.clone(),
            rgb,
            depth_m,
            intrinsics: Intrinsics {
                fx_px: k.fx_px * sx,
                fy_px: k.fy_px * sy,
                cx_px: k.cx_px * sx,
                cy_px: k.cy_px * sy,
            },
            world_from_camera: f.world_from_camera,
        })
    }

    fn frame(&self, suffix: &str, header: Header, side: usize) -> CameraFrame {
        CameraFrame {
            header,
            camera: format!("{}_{suffix}", self.camera),
            width: side as u32,
            height: side as u32,
            rgb: Vec::new().into(),
            depth_m: None,
            intrinsics: self.intrinsics,
            world_from_camera: self.world_from_camera,
        }
    }
}

/// The messages of one step's foresight.
#[derive(Debug, Clone, Default)]
pub struct ForesightMsgs {
    /// `cam_now` and `cam_future` frames, views in order.
    pub frames: Vec<CameraFrame>,
    /// The predicted tracks on the main view's `_now` frame.
    pub tracks: Option<Tracks>,
}

/// Turn a forward pass with the aux heads into messages.
pub fn messages(
    cfg: &Config,
    out: &PolicyOutput,
    current: &[Current],
    start_px: &[[f32; 2]],
    header: Header,
) -> eyre::Result<ForesightMsgs> {
    let side = cfg.image_size;
    let views: Vec<CurrentView> = current
        .iter()
        .map(|c| CurrentView {
            rgb: &c.rgb,
            depth_m: c.depth_m.as_deref(),
        })
        .collect();
    let fs = decode(cfg, out, &views, start_px)?;
    let mut msgs = ForesightMsgs::default();
    for (cur, pred) in current.iter().zip(fs.views) {
        let mut now = cur.frame("now", header, side);
        now.rgb = cur.rgb.clone().into();
        now.depth_m = pred.depth_m.map(Into::into);
        msgs.frames.push(now);
        if let Some(rgb) = pred.future_rgb {
            let mut future = cur.frame("future", header, side);
            future.rgb = rgb.into();
            future.depth_m = pred.future_depth_m.map(Into::into);
            msgs.frames.push(future);
        }
    }
    if let (Some(uvz), Some(main)) = (fs.tracks_uvz, current.first()) {
        let points = start_px.len();
        let steps = uvz.len() / (3 * points.max(1));
        msgs.tracks = Some(Tracks {
            header,
            camera: format!("{}_now", main.camera),
            steps,
            points,
            visible: vec![true; steps * points],
            uvz,
        });
    }
    Ok(msgs)
}
