//! Sessions → [`Prepared`]: every step's images resized to the model's side, the
//! proprio and action rows, the main view's tracks (recorded, or made here with
//! the LK tracker when the session has none), one language embedding per
//! instruction, and the frozen encoder's tokens for every frame under each of the
//! augmentation shifts (the encoder is frozen, so each frame is encoded once per
//! shift, not once per sample).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use foresight_dataset::{Episode, WindowSpec, Windows, episodes};
use foresight_model::Config;
use foresight_model::checkpoint::NormStats;
use foresight_model::language::Language;
use foresight_model::processor::{Normalizer, Vision, resize_depth, resize_rgb8, rgb_tensor};
use foresight_msgs::Tracks;
use foresight_recording::Session;
use foresight_tracking::{LkConfig, LkTracker};
use indicatif::{ProgressBar, ProgressStyle};

use crate::TrainError;
use crate::shift::{Shift, shift_depth, shift_rgb8};

/// One step, at the model's image side.
#[derive(Debug, Clone)]
pub struct StepData {
    /// RGB8 per view, `size² · 3`.
    pub rgb: Vec<Vec<u8>>,
    /// Depth (m) per view, `size²`.
    pub depth: Vec<Vec<f32>>,
    /// Raw proprio (arm values, then the gripper opening).
    pub proprio: Vec<f32>,
    /// Raw executed action (arm values, then the gripper command).
    pub action: Vec<f32>,
    /// Tracks of the main view starting here, in pixels of the model's side.
    pub tracks: Option<Tracks>,
}

/// One episode.
#[derive(Debug, Clone)]
pub struct EpisodeData {
    /// Row of [`Prepared::language`].
    pub language: usize,
    /// Row of its first step in the token cache.
    pub first_row: usize,
    /// Steps in order.
    pub steps: Vec<StepData>,
}

/// Everything training samples are cut from.
pub struct Prepared {
    /// The episodes.
    pub episodes: Vec<EpisodeData>,
    /// Every window (T steps, future at t + S, K actions).
    pub windows: Windows,
    /// Sentence embeddings `[instructions, width]`.
    pub language: Tensor,
    /// The augmentation shifts; `tokens[i]` is under `shifts[i]`.
    pub shifts: Vec<Shift>,
    /// Encoder tokens per shift, `[steps, views, tokens, width]`.
    pub tokens: Vec<Tensor>,
    /// Proprio and action statistics of these sessions.
    pub stats: NormStats,
}

/// Where the training data comes from.
#[derive(Debug, Clone)]
pub struct DataSpec {
    /// Camera names, main view first.
    pub cameras: Vec<String>,
    /// Folder of the frozen encoders' weights.
    pub models_dir: std::path::PathBuf,
    /// Pixels of the random shift (0: no augmentation).
    pub shift_px: i32,
    /// Only these episode indices (all when empty).
    pub episodes: Vec<i64>,
}

fn bar(len: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} {elapsed}<{eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(what.to_string());
    pb
}

/// Make LK tracks for an episode's main view, keyed by start step.
fn lk_tracks(ep: &Episode, camera: &str, steps: usize) -> Result<HashMap<i64, Tracks>, TrainError> {
    let mut lk = LkTracker::new(LkConfig {
        steps,
        ..LkConfig::default()
    })
    .map_err(|e| TrainError::Data(format!("tracker: {e}")))?;
    let mut out = HashMap::new();
    for s in &ep.steps {
        if let Some(f) = s.frames.get(camera)
            && let Some(t) = lk
                .push(f)
                .map_err(|e| TrainError::Data(format!("tracker: {e}")))?
        {
            out.insert(t.header.step, t);
        }
    }
    Ok(out)
}

fn scale_tracks(t: &Tracks, sx: f32, sy: f32) -> Tracks {
    let mut t = t.clone();
    for c in t.uvz.chunks_mut(3) {
        c[0] *= sx;
        c[1] *= sy;
    }
    t
}

/// Read sessions and build the token cache.
pub fn prepare(
    cfg: &Config,
    sessions: &[&Path],
    spec: &DataSpec,
    device: &Device,
) -> Result<Prepared, TrainError> {
    if spec.cameras.len() < cfg.active_views() {
        return Err(TrainError::Data(format!(
            "{} cameras given ({:?}), the config uses {} views",
            spec.cameras.len(),
            spec.cameras,
            cfg.active_views()
        )));
    }
    let size = cfg.image_size as u32;
    let language = Language::load(cfg.language, &spec.models_dir, device)?;
    let mut instructions: Vec<String> = Vec::new();
    let mut sentence_rows = Vec::new();
    let mut out = Vec::new();
    let mut all_eps = Vec::new();
    let mut first_row = 0;
    for path in sessions {
        let session = Session::open(path)
            .map_err(|e| TrainError::Data(format!("{}: {e}", path.display())))?;
        if let Some(d) = &session.damage {
            eprintln!(
                "warning: {}: damaged at byte {}: {}; training on the readable prefix",
                path.display(),
                d.offset,
                d.reason
            );
        }
        let all =
            episodes(&session).map_err(|e| TrainError::Data(format!("{}: {e}", path.display())))?;
        // Demonstrations that failed are not demonstrations (DP3 keeps successes only).
        let failed = all.iter().filter(|e| e.success == Some(false)).count();
        if failed > 0 {
            eprintln!(
                "{}: skipping {failed} failed episode(s) of {}",
                path.display(),
                all.len()
            );
        }
        let chosen = all.into_iter().filter(|e| {
            e.success != Some(false)
                && (spec.episodes.is_empty() || spec.episodes.contains(&e.index))
        });
        for ep in chosen {
            let main = &spec.cameras[0];
            let recorded = ep.steps.iter().any(|s| s.tracks.is_some());
            let made = if recorded {
                HashMap::new()
            } else {
                lk_tracks(&ep, main, cfg.flow_steps)?
            };
            let lang = match instructions.iter().position(|i| *i == ep.instruction) {
                Some(i) => i,
                None => {
                    sentence_rows.push(language.embed(&ep.instruction)?);
                    instructions.push(ep.instruction.clone());
                    instructions.len() - 1
                }
            };
            let mut steps = Vec::new();
            for s in &ep.steps {
                let what = |w: &str| {
                    TrainError::Data(format!(
                        "{}: episode {} step {}: {w}",
                        path.display(),
                        ep.index,
                        s.step
                    ))
                };
                let mut rgb = Vec::new();
                let mut depth = Vec::new();
                let mut scale = (1.0, 1.0);
                for cam in &spec.cameras[..cfg.active_views()] {
                    let f = s.frames.get(cam).ok_or_else(|| {
                        what(&format!("no `{cam}` frame; cameras are set with --cameras"))
                    })?;
                    rgb.push(
                        resize_rgb8(&f.rgb, f.width, f.height, size)
                            .map_err(|e| what(&e.to_string()))?,
                    );
                    let d = f
                        .depth_m
                        .as_ref()
                        .ok_or_else(|| what(&format!("`{cam}` frame has no depth")))?;
                    depth.push(
                        resize_depth(d, f.width, f.height, size)
                            .map_err(|e| what(&e.to_string()))?,
                    );
                    if cam == main {
                        scale = (size as f32 / f.width as f32, size as f32 / f.height as f32);
                    }
                }
                let mut proprio = s.proprio.ee_pose.clone();
                proprio.push(s.proprio.gripper);
                if proprio.len() != cfg.arm_dims + 1 {
                    return Err(what(&format!(
                        "proprio has {} values, the config's arm_dims {} + gripper needs {}",
                        proprio.len(),
                        cfg.arm_dims,
                        cfg.arm_dims + 1
                    )));
                }
                let action = s.action.clone().ok_or_else(|| what("no recorded action"))?;
                if action.len() != cfg.arm_dims + 1 {
                    return Err(what(&format!(
                        "action has {} values, the config needs {}",
                        action.len(),
                        cfg.arm_dims + 1
                    )));
                }
                let tracks = s
                    .tracks
                    .as_ref()
                    .filter(|t| t.camera == *main)
                    .or(made.get(&s.step));
                steps.push(StepData {
                    rgb,
                    depth,
                    proprio,
                    action,
                    tracks: tracks.map(|t| scale_tracks(t, scale.0, scale.1)),
                });
            }
            out.push(EpisodeData {
                language: lang,
                first_row,
                steps,
            });
            first_row += ep.steps.len();
            all_eps.push(ep);
        }
    }
    if out.is_empty() {
        return Err(TrainError::Data(
            "the sessions hold no complete episode".into(),
        ));
    }
    let windows = Windows::new(
        &all_eps,
        WindowSpec {
            history: cfg.history,
            future_shift: cfg.future_shift,
            action_chunk: cfg.action_chunk,
        },
    );
    let proprio: Vec<Vec<f32>> = out
        .iter()
        .flat_map(|e| e.steps.iter().map(|s| s.proprio.clone()))
        .collect();
    let actions: Vec<Vec<f32>> = out
        .iter()
        .flat_map(|e| e.steps.iter().map(|s| s.action.clone()))
        .collect();
    let stats = Normalizer::fit(&proprio, &actions);
    let shifts = crate::shift::shifts(spec.shift_px);
    let vision = Vision::load(cfg.vision, &spec.models_dir, device)?;
    let tokens = encode_all(&out, &vision, &shifts, cfg, device)?;
    Ok(Prepared {
        episodes: out,
        windows,
        language: Tensor::stack(&sentence_rows, 0)?,
        shifts,
        tokens,
        stats,
    })
}

/// Every frame under every shift through the frozen encoder, in batches.
fn encode_all(
    eps: &[EpisodeData],
    vision: &Vision,
    shifts: &[Shift],
    cfg: &Config,
    device: &Device,
) -> Result<Vec<Tensor>, TrainError> {
    let size = cfg.image_size;
    let views = cfg.active_views();
    let frames: Vec<&Vec<u8>> = eps
        .iter()
        .flat_map(|e| e.steps.iter().flat_map(|s| s.rgb.iter()))
        .collect();
    let pb = bar(frames.len() * shifts.len(), "encoding");
    let mut per_shift = Vec::new();
    for shift in shifts {
        let mut chunks = Vec::new();
        for batch in frames.chunks(32) {
            let imgs: Vec<Vec<u8>> = batch.iter().map(|f| shift_rgb8(f, size, *shift)).collect();
            chunks.push(vision.encode(&rgb_tensor(&imgs, size, device)?)?);
            pb.inc(batch.len() as u64);
        }
        let all = Tensor::cat(&chunks, 0)?;
        let (n, tok, w) = all.dims3()?;
        per_shift.push(all.reshape((n / views, views, tok, w))?);
    }
    pb.finish_and_clear();
    Ok(per_shift)
}

/// Depth of a step's view under a shift.
pub fn shifted_depth(s: &StepData, view: usize, size: usize, shift: Shift) -> Vec<f32> {
    shift_depth(&s.depth[view], size, shift)
}
