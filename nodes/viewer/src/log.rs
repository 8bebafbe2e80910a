//! Our messages as rerun archetypes.

use foresight_msgs::{ActionChunk, CameraFrame, EpisodeEvent, Header, Proprio, Tracks};
use rerun::RecordingStream;

/// Entity of a camera in the world (its transform).
fn camera_path(camera: &str) -> String {
    format!("world/{camera}")
}

/// Logs messages on the `frame` and `step` timelines.
pub struct Logger {
    rec: RecordingStream,
    depth: bool,
    last: Option<(i64, i64)>,
    frame: i64,
    intrinsics: std::collections::HashMap<String, foresight_msgs::Intrinsics>,
}

impl Logger {
    pub fn new(rec: RecordingStream, depth: bool) -> Self {
        Self {
            rec,
            depth,
            last: None,
            frame: -1,
            intrinsics: Default::default(),
        }
    }

    fn at(&mut self, h: &Header) {
        if self.last != Some((h.episode, h.step)) {
            self.last = Some((h.episode, h.step));
            self.frame += 1;
        }
        self.rec.set_time_sequence("frame", self.frame);
        self.rec.set_time_sequence("step", h.step);
    }

    pub fn frame(&mut self, f: &CameraFrame) -> rerun::RecordingStreamResult<()> {
        self.at(&f.header);
        let cam = camera_path(&f.camera);
        let m = &f.world_from_camera;
        // rerun matrices are column-major.
        let columns = [
            [m[0] as f32, m[4] as f32, m[8] as f32],
            [m[1] as f32, m[5] as f32, m[9] as f32],
            [m[2] as f32, m[6] as f32, m[10] as f32],
        ];
        self.rec.log(
            cam.as_str(),
            &rerun::Transform3D::from_translation_mat3x3(
                [m[3] as f32, m[7] as f32, m[11] as f32],
                columns,
            ),
        )?;
        let k = f.intrinsics;
        self.intrinsics.insert(f.camera.clone(), k);
        let image = format!("{cam}/image");
        self.rec.log(
            image.as_str(),
            &rerun::Pinhole::from_focal_length_and_resolution(
                [k.fx_px as f32, k.fy_px as f32],
                [f.width as f32, f.height as f32],
            )
            .with_principal_point([k.cx_px as f32, k.cy_px as f32]),
        )?;
        self.rec.log(
            format!("{image}/rgb"),
            &rerun::Image::from_rgb24(f.rgb.to_vec(), [f.width, f.height]),
        )?;
        if self.depth
            && let Some(d) = &f.depth_m
        {
            let bytes: Vec<u8> = d.iter().flat_map(|v| v.to_le_bytes()).collect();
            self.rec.log(
                format!("{image}/depth"),
                &rerun::DepthImage::from_data_type_and_bytes(
                    bytes,
                    [f.width, f.height],
                    rerun::ChannelDatatype::F32,
                )
                .with_meter(1.0),
            )?;
        }
        Ok(())
    }

    pub fn tracks(&mut self, t: &Tracks) -> rerun::RecordingStreamResult<()> {
        // Tracks arrive L-1 frames late: draw them at their first frame.
        self.at(&t.header);
        let cam = camera_path(&t.camera);
        let mut strips_2d: Vec<Vec<[f32; 2]>> = Vec::with_capacity(t.points);
        let mut strips_3d: Vec<Vec<[f32; 3]>> = Vec::with_capacity(t.points);
        let k = self.intrinsics.get(&t.camera).copied();
        for p in 0..t.points {
            let visible: Vec<usize> = (0..t.steps)
                .take_while(|l| t.visible[l * t.points + p])
                .collect();
            if visible.len() < 2 {
                continue;
            }
            strips_2d.push(
                visible
                    .iter()
                    .map(|&l| {
                        let [u, v, _] = t.at(l, p);
                        [u, v]
                    })
                    .collect(),
            );
            if let Some(k) = k {
                strips_3d.push(
                    visible
                        .iter()
                        .map(|&l| {
                            let [u, v, z] = t.at(l, p);
                            [
                                (u - k.cx_px as f32) * z / k.fx_px as f32,
                                (v - k.cy_px as f32) * z / k.fy_px as f32,
                                z,
                            ]
                        })
                        .collect(),
                );
            }
        }
        self.rec.log(
            format!("{cam}/image/tracks"),
            &rerun::LineStrips2D::new(strips_2d).with_radii([0.5]),
        )?;
        if k.is_some() {
            self.rec.log(
                format!("{cam}/tracks3d"),
                &rerun::LineStrips3D::new(strips_3d).with_radii([0.002]),
            )?;
        }
        Ok(())
    }

    pub fn action(&mut self, a: &ActionChunk) -> rerun::RecordingStreamResult<()> {
        self.at(&a.header);
        if let Some(row) = a.action(0) {
            for (i, v) in row.iter().enumerate() {
                let name = if i == a.arm_dims {
                    "gripper".to_string()
                } else {
                    format!("arm_{i}")
                };
                self.rec
                    .log(format!("action/{name}"), &rerun::Scalars::single(*v as f64))?;
            }
        }
        Ok(())
    }

    pub fn proprio(&mut self, p: &Proprio) -> rerun::RecordingStreamResult<()> {
        self.at(&p.header);
        for (i, v) in p.ee_pose.iter().enumerate() {
            self.rec.log(
                format!("proprio/pose_{i}"),
                &rerun::Scalars::single(*v as f64),
            )?;
        }
        self.rec
            .log("proprio/gripper", &rerun::Scalars::single(p.gripper as f64))
    }

    pub fn episode(&mut self, e: &EpisodeEvent) -> rerun::RecordingStreamResult<()> {
        self.at(&e.header);
        let outcome = match e.success {
            Some(true) => " (success)",
            Some(false) => " (failure)",
            None => "",
        };
        let text = format!(
            "episode {} {:?} {}: {}{outcome}",
            e.header.episode, e.kind, e.task, e.instruction
        );
        self.rec.log("episode", &rerun::TextLog::new(text))
    }

    pub fn finish(self) -> eyre::Result<()> {
        self.rec
            .flush_blocking()
            .map_err(|e| eyre::eyre!("viewer: flushing the recording: {e}"))
    }
}
