//! [`LkTracker`]: Lucas–Kanade tracks on RGB, lifted to 3-D with depth.

use std::collections::VecDeque;

use foresight_msgs::{CameraFrame, Header, Tracks};
use image::GrayImage;
use optical_flow_lk::{
    DEFAULT_FB_THRESHOLD, DEFAULT_MIN_EIGEN_THRESHOLD, TrackParams, TrackStatus, TrackerContext,
};

use crate::{TrackError, grid_points};

/// Settings of the LK tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct LkConfig {
    /// L: frames per track (the paper: 6).
    pub steps: usize,
    /// Spacing of the query grid, px.
    pub grid_step_px: u32,
    /// Distance of the grid from the border, px.
    pub margin_px: u32,
    /// LK window side, px (odd).
    pub window_px: usize,
    /// Pyramid levels.
    pub levels: usize,
    /// Iterations per level.
    pub max_iterations: usize,
    /// Forward–backward round-trip tolerance, px.
    pub fb_threshold_px: f32,
}

impl Default for LkConfig {
    fn default() -> Self {
        Self {
            steps: 6,
            grid_step_px: 8,
            margin_px: 4,
            window_px: 15,
            levels: 3,
            max_iterations: 30,
            fb_threshold_px: DEFAULT_FB_THRESHOLD,
        }
    }
}

impl LkConfig {
    fn check(&self) -> Result<(), TrackError> {
        let bad = |name, reason: &str| {
            Err(TrackError::BadSetting {
                name,
                reason: reason.into(),
            })
        };
        if self.steps == 0 {
            return bad("steps", "must be at least 1");
        }
        if self.window_px < 3 || self.window_px.is_multiple_of(2) {
            return bad("window_px", "must be odd and at least 3");
        }
        if self.levels == 0 {
            return bad("levels", "must be at least 1");
        }
        Ok(())
    }
}

/// A track in progress.
struct Tracklet {
    header: Header,
    now: Vec<(f32, f32)>,
    alive: Vec<bool>,
    uvz: Vec<f32>,
    visible: Vec<bool>,
    frames: usize,
}

impl Tracklet {
    fn record(&mut self, frame: &CameraFrame) {
        for (p, &(u, v)) in self.now.iter().enumerate() {
            let z = depth_near(frame, u, v);
            let visible = self.alive[p] && z.is_some();
            let z = z.unwrap_or_else(|| self.last_z(p));
            self.uvz.extend_from_slice(&[u, v, z]);
            self.visible.push(visible);
        }
        self.frames += 1;
    }

    fn last_z(&self, p: usize) -> f32 {
        if self.frames == 0 {
            0.0
        } else {
            self.uvz[((self.frames - 1) * self.now.len() + p) * 3 + 2]
        }
    }
}

/// Depth at the nearest pixel, if valid.
fn depth_near(frame: &CameraFrame, u: f32, v: f32) -> Option<f32> {
    if !(u.is_finite() && v.is_finite()) || u < -0.5 || v < -0.5 {
        return None;
    }
    frame.depth_at(u.round() as usize, v.round() as usize)
}

/// Tracks a grid of points through one camera's frames.
pub struct LkTracker {
    cfg: LkConfig,
    ctx: TrackerContext,
    active: VecDeque<Tracklet>,
    episode: Option<i64>,
    size: (u32, u32),
    gray: Vec<u8>,
}

impl LkTracker {
    /// A tracker with checked settings.
    pub fn new(cfg: LkConfig) -> Result<Self, TrackError> {
        cfg.check()?;
        Ok(Self {
            cfg,
            ctx: TrackerContext::new(),
            active: VecDeque::new(),
            episode: None,
            size: (0, 0),
            gray: Vec::new(),
        })
    }

    /// Feed the next frame; returns the track that this frame completes, if any.
    pub fn push(&mut self, frame: &CameraFrame) -> Result<Option<Tracks>, TrackError> {
        let size = (frame.width, frame.height);
        if self.episode != Some(frame.header.episode) {
            self.active.clear();
            self.ctx = TrackerContext::new();
            self.episode = Some(frame.header.episode);
            self.size = size;
        } else if size != self.size {
            return Err(TrackError::SizeChanged {
                camera: frame.camera.clone(),
                got: size,
                expected: self.size,
            });
        }
        let gray = self.gray_of(frame)?;
        let first = self.active.is_empty();
        self.ctx.advance(&gray, self.cfg.levels);
        if !first {
            let params = TrackParams {
                window_size: self.cfg.window_px,
                max_iterations: self.cfg.max_iterations,
                min_eigen_threshold: DEFAULT_MIN_EIGEN_THRESHOLD,
            };
            for t in &mut self.active {
                let results = self
                    .ctx
                    .track_fb(&t.now, None, params, self.cfg.fb_threshold_px);
                for (p, r) in results.iter().enumerate() {
                    if t.alive[p] && r.status == TrackStatus::Tracked {
                        t.now[p] = r.pos;
                    } else {
                        t.alive[p] = false;
                    }
                }
                t.record(frame);
            }
        }
        self.gray = gray.into_raw();
        let points = grid_points(
            frame.width,
            frame.height,
            self.cfg.grid_step_px,
            self.cfg.margin_px,
        );
        let n = points.len();
        let mut t = Tracklet {
            header: frame.header,
            now: points,
            alive: vec![true; n],
            uvz: Vec::with_capacity(n * 3 * self.cfg.steps),
            visible: Vec::with_capacity(n * self.cfg.steps),
            frames: 0,
        };
        t.record(frame);
        self.active.push_back(t);
        if self
            .active
            .front()
            .is_some_and(|t| t.frames >= self.cfg.steps)
            && let Some(t) = self.active.pop_front()
        {
            return Ok(Some(Tracks {
                header: t.header,
                camera: frame.camera.clone(),
                steps: self.cfg.steps,
                points: t.now.len(),
                uvz: t.uvz,
                visible: t.visible,
            }));
        }
        Ok(None)
    }

    fn gray_of(&mut self, frame: &CameraFrame) -> Result<GrayImage, TrackError> {
        // Reuse the previous frame's buffer: no allocation per frame.
        let mut buf = std::mem::take(&mut self.gray);
        buf.clear();
        buf.extend(
            frame.rgb.chunks_exact(3).map(|c| {
                ((77 * c[0] as u32 + 150 * c[1] as u32 + 29 * c[2] as u32 + 128) >> 8) as u8
            }),
        );
        let len = buf.len();
        GrayImage::from_raw(frame.width, frame.height, buf).ok_or(TrackError::BadFrame {
            camera: frame.camera.clone(),
            reason: format!(
                "{len} pixels of RGB for a {}x{} image",
                frame.width, frame.height
            ),
        })
    }
}
