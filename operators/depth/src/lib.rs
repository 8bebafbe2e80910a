//! Depth annotation for camera frames.
//!
//! `sensor` mode passes the camera's metric depth on and marks every pixel that is
//! not a measurement (NaN, infinite, non-positive, or outside the configured range)
//! as invalid, written as 0 — the convention of [`foresight_msgs::CameraFrame`].
//! Monocular depth (`mono`) is a later addition.

use foresight_msgs::CameraFrame;

/// Which depth the annotator emits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthMode {
    /// The camera's own depth, cleaned.
    Sensor,
}

/// Valid range of sensor depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorDepth {
    /// Closer than this is invalid, metres.
    pub min_m: f32,
    /// Farther than this is invalid, metres (Meta-World's background is > 10 m).
    pub max_m: f32,
}

impl Default for SensorDepth {
    fn default() -> Self {
        Self {
            min_m: 0.01,
            max_m: 10.0,
        }
    }
}

/// Why a frame could not be annotated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DepthError {
    /// `sensor` mode needs a depth image.
    #[error(
        "camera `{camera}` sent a frame without depth; use a camera with depth or a monocular depth mode"
    )]
    NoDepth {
        /// The camera.
        camera: String,
    },
    /// The range is empty or not finite.
    #[error("depth range [{min_m}, {max_m}] m is empty; set min_m < max_m")]
    BadRange {
        /// Lower bound.
        min_m: f32,
        /// Upper bound.
        max_m: f32,
    },
}

/// What one annotation did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DepthStats {
    /// Pixels marked invalid in this frame.
    pub invalid_px: usize,
    /// All pixels.
    pub total_px: usize,
    /// Pixels this annotation rewrote to 0 (0: the frame is passed on unchanged).
    pub rewritten_px: usize,
}

impl SensorDepth {
    /// Checks the range.
    pub fn new(min_m: f32, max_m: f32) -> Result<Self, DepthError> {
        if !(min_m.is_finite() && max_m.is_finite() && min_m >= 0.0 && min_m < max_m) {
            return Err(DepthError::BadRange { min_m, max_m });
        }
        Ok(Self { min_m, max_m })
    }

    /// Clean the frame's depth in place; RGB and everything else are untouched.
    ///
    /// When every pixel is already valid the depth buffer is passed on as is (no copy).
    pub fn annotate(&self, frame: &mut CameraFrame) -> Result<DepthStats, DepthError> {
        let depth = frame.depth_m.as_ref().ok_or_else(|| DepthError::NoDepth {
            camera: frame.camera.clone(),
        })?;
        let valid = |d: f32| d.is_finite() && d >= self.min_m && d <= self.max_m;
        let bad = depth.iter().filter(|d| !valid(**d) && **d != 0.0).count();
        let zeros = depth.iter().filter(|d| **d == 0.0).count();
        let stats = DepthStats {
            invalid_px: bad + zeros,
            total_px: depth.len(),
            rewritten_px: bad,
        };
        if bad > 0 {
            let cleaned: Vec<f32> = depth
                .iter()
                .map(|d| if valid(*d) { *d } else { 0.0 })
                .collect();
            frame.depth_m = Some(cleaned.into());
        }
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresight_msgs::{Header, Intrinsics};

    fn frame(depth: Option<Vec<f32>>) -> CameraFrame {
        CameraFrame {
            header: Header::default(),
            camera: "corner".into(),
            width: 3,
            height: 2,
            rgb: vec![7u8; 18].into(),
            depth_m: depth.map(Into::into),
            intrinsics: Intrinsics::from_fovy(3, 2, 45.0),
            world_from_camera: [0.0; 16],
        }
    }

    #[test]
    fn invalid_pixels_become_zero_and_are_counted() {
        let mut f = frame(Some(vec![1.0, f32::NAN, 12.0, -1.0, 0.0, f32::INFINITY]));
        let stats = SensorDepth::default().annotate(&mut f).unwrap();
        assert_eq!(
            stats,
            DepthStats {
                invalid_px: 5,
                total_px: 6,
                rewritten_px: 4
            }
        );
        assert_eq!(&f.depth_m.unwrap()[..], &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(&f.rgb[..], &[7u8; 18]);
    }

    #[test]
    fn clean_depth_is_passed_on_without_a_copy() {
        let mut f = frame(Some(vec![0.5; 6]));
        let before = f.depth_m.as_ref().unwrap().as_ptr();
        let stats = SensorDepth::default().annotate(&mut f).unwrap();
        assert_eq!(stats.rewritten_px, 0);
        assert_eq!(f.depth_m.unwrap().as_ptr(), before);
    }

    #[test]
    fn missing_depth_and_bad_range_are_errors() {
        let err = SensorDepth::default()
            .annotate(&mut frame(None))
            .unwrap_err();
        assert!(err.to_string().contains("corner"));
        assert!(SensorDepth::new(2.0, 1.0).is_err());
        assert!(SensorDepth::new(0.0, f32::NAN).is_err());
    }
}
