//! [`GtTracker`]: ground-truth 3-D tracks from simulator body poses and depth.

use std::collections::VecDeque;

use foresight_msgs::{CameraFrame, ObjectPoses, Tracks};
use nalgebra::{Isometry3, Matrix4, Point3, Quaternion, Translation3, UnitQuaternion};

use crate::{TrackError, grid_points};

/// Settings of the ground-truth tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct GtConfig {
    /// L: frames per track.
    pub steps: usize,
    /// Spacing of the query grid, px.
    pub grid_step_px: u32,
    /// Distance of the grid from the border, px.
    pub margin_px: u32,
    /// A surface point within this distance of a body's origin moves with that body, m.
    pub attach_radius_m: f32,
    /// A projected point is occluded when the depth image is closer by more than this, m.
    pub occlusion_tolerance_m: f32,
}

impl Default for GtConfig {
    fn default() -> Self {
        Self {
            steps: 6,
            grid_step_px: 8,
            margin_px: 4,
            attach_radius_m: 0.05,
            occlusion_tolerance_m: 0.01,
        }
    }
}

/// A query point in world coordinates, and the body it rides on (if any) with
/// the point expressed in that body's frame.
type Anchor = (Point3<f32>, Option<(usize, Point3<f32>)>);

struct Step {
    frame: CameraFrame,
    bodies: Vec<Isometry3<f32>>,
}

/// Tracks grid points with the simulator's body poses.
pub struct GtTracker {
    cfg: GtConfig,
    window: VecDeque<Step>,
}

fn world_from_camera(frame: &CameraFrame) -> Isometry3<f32> {
    let m = Matrix4::from_row_slice(&frame.world_from_camera.map(|v| v as f32));
    let rotation = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

impl GtTracker {
    /// A tracker with checked settings.
    pub fn new(cfg: GtConfig) -> Result<Self, TrackError> {
        if cfg.steps == 0 {
            return Err(TrackError::BadSetting {
                name: "steps",
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self {
            cfg,
            window: VecDeque::new(),
        })
    }

    /// Feed a frame and the body poses of the same step; returns the track that
    /// this frame completes, if any.
    pub fn push(
        &mut self,
        frame: &CameraFrame,
        poses: &ObjectPoses,
    ) -> Result<Option<Tracks>, TrackError> {
        if self
            .window
            .back()
            .is_some_and(|s| s.frame.header.episode != frame.header.episode)
        {
            self.window.clear();
        }
        let bodies = (0..poses.names.len())
            .map(|i| {
                let (p, q) = poses.pose(i);
                Isometry3::from_parts(
                    Translation3::new(p[0], p[1], p[2]),
                    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
                )
            })
            .collect();
        self.window.push_back(Step {
            frame: frame.clone(),
            bodies,
        });
        if self.window.len() < self.cfg.steps {
            return Ok(None);
        }
        let tracks = self.track_window();
        self.window.pop_front();
        Ok(Some(tracks))
    }

    fn track_window(&self) -> Tracks {
        let start = &self.window[0];
        let f0 = &start.frame;
        let k = f0.intrinsics;
        let w_from_c0 = world_from_camera(f0);
        let grid = grid_points(
            f0.width,
            f0.height,
            self.cfg.grid_step_px,
            self.cfg.margin_px,
        );
        let anchors: Vec<Option<Anchor>> = grid
            .iter()
            .map(|&(u, v)| {
                let z = f0.depth_at(u as usize, v as usize)?;
                let cam = Point3::new(
                    (u - k.cx_px as f32) * z / k.fx_px as f32,
                    (v - k.cy_px as f32) * z / k.fy_px as f32,
                    z,
                );
                let world = w_from_c0 * cam;
                let body = start
                    .bodies
                    .iter()
                    .enumerate()
                    .map(|(i, b)| (i, (b.translation.vector - world.coords).norm()))
                    .filter(|(_, d)| *d <= self.cfg.attach_radius_m)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| (i, start.bodies[i].inverse() * world));
                Some((world, body))
            })
            .collect();
        let points = grid.len();
        let mut uvz = Vec::with_capacity(self.cfg.steps * points * 3);
        let mut visible = Vec::with_capacity(self.cfg.steps * points);
        for step in &self.window {
            let f = &step.frame;
            let k = f.intrinsics;
            let c_from_w = world_from_camera(f).inverse();
            for (p, anchor) in anchors.iter().enumerate() {
                let Some((world0, body)) = anchor else {
                    uvz.extend_from_slice(&[grid[p].0, grid[p].1, 0.0]);
                    visible.push(false);
                    continue;
                };
                let world = match body {
                    Some((i, local)) => step.bodies.get(*i).map_or(*world0, |b| b * local),
                    None => *world0,
                };
                let c = c_from_w * world;
                let (u, v) = (
                    (k.fx_px as f32) * c.x / c.z + k.cx_px as f32,
                    (k.fy_px as f32) * c.y / c.z + k.cy_px as f32,
                );
                let in_view = c.z > 0.0
                    && u >= -0.5
                    && v >= -0.5
                    && u < f.width as f32 - 0.5
                    && v < f.height as f32 - 0.5;
                let seen = in_view
                    && f.depth_at(u.round() as usize, v.round() as usize)
                        .is_some_and(|d| d + self.cfg.occlusion_tolerance_m >= c.z);
                uvz.extend_from_slice(&[u, v, c.z]);
                visible.push(seen);
            }
        }
        Tracks {
            header: f0.header,
            camera: f0.camera.clone(),
            steps: self.cfg.steps,
            points,
            uvz,
            visible,
        }
    }
}
