//! [`CameraFrame`]: one camera's RGB image, optional metric depth, intrinsics and pose.

use arrow::array::{ArrayRef, UInt8Array};
use arrow::buffer::ScalarBuffer;
use arrow::datatypes::{DataType, Float32Type, UInt8Type};
use std::sync::Arc;

use crate::meta::MetaReader;
use crate::util::{
    check_len, f32_array, flat, list_of, list_row0, null_list, one_row_struct, struct_of,
};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// Pinhole intrinsics in pixels (principal point measured from the top-left pixel's corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx_px: f64,
    /// Focal length along y, pixels.
    pub fy_px: f64,
    /// Principal point x, pixels.
    pub cx_px: f64,
    /// Principal point y, pixels.
    pub cy_px: f64,
}

impl Intrinsics {
    /// Intrinsics of an ideal camera of vertical field of view `fovy_deg`, centred principal point.
    pub fn from_fovy(width: u32, height: u32, fovy_deg: f64) -> Self {
        let f = (height as f64 / 2.0) / (fovy_deg.to_radians() / 2.0).tan();
        Self {
            fx_px: f,
            fy_px: f,
            cx_px: width as f64 / 2.0,
            cy_px: height as f64 / 2.0,
        }
    }
}

/// One frame of one camera.
///
/// The camera frame follows the OpenCV convention (x right, y down, z forward);
/// `world_from_camera` is the 4×4 row-major transform taking camera-frame points
/// (metres) to the world frame. Buffers are Arrow buffers: decoding does not copy them.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Time, episode and step.
    pub header: Header,
    /// Camera name (`corner`, `gripperPOV`, ...).
    pub camera: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// `rgb8`, row-major, `height * width * 3` bytes.
    pub rgb: ScalarBuffer<u8>,
    /// Metric z-depth in metres (`32FC1`), `height * width`; 0 marks an invalid pixel.
    pub depth_m: Option<ScalarBuffer<f32>>,
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera pose, row-major 4×4.
    pub world_from_camera: [f64; 16],
}

impl CameraFrame {
    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Depth at pixel (u, v), metres, if the frame has depth and the pixel is valid (> 0).
    pub fn depth_at(&self, u: usize, v: usize) -> Option<f32> {
        let depth = self.depth_m.as_ref()?;
        if u >= self.width as usize || v >= self.height as usize {
            return None;
        }
        let d = depth[v * self.width as usize + u];
        (d > 0.0 && d.is_finite()).then_some(d)
    }
}

impl Message for CameraFrame {
    const NAME: &'static str = "CameraFrame";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let rgb: ArrayRef = Arc::new(UInt8Array::new(self.rgb.clone(), None));
        let depth = match &self.depth_m {
            Some(d) => list_of(f32_array(d.clone()), true),
            None => null_list(DataType::Float32),
        };
        let array = struct_of(vec![("rgb", list_of(rgb, false)), ("depth_m", depth)]);
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        meta.insert("camera".into(), MetaValue::Str(self.camera.clone()));
        meta.insert("width".into(), MetaValue::Int(self.width.into()));
        meta.insert("height".into(), MetaValue::Int(self.height.into()));
        meta.insert("encoding".into(), MetaValue::Str("rgb8".into()));
        meta.insert("depth_encoding".into(), MetaValue::Str("32FC1".into()));
        let k = &self.intrinsics;
        for (key, v) in [
            ("fx_px", k.fx_px),
            ("fy_px", k.fy_px),
            ("cx_px", k.cx_px),
            ("cy_px", k.cy_px),
        ] {
            meta.insert(key.into(), MetaValue::Float(v));
        }
        meta.insert(
            "world_from_camera".into(),
            MetaValue::ListFloat(self.world_from_camera.to_vec()),
        );
        (array, meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let r = MetaReader { msg, meta };
        let header = Header::read(&r)?;
        for (key, want) in [("encoding", "rgb8"), ("depth_encoding", "32FC1")] {
            let got = r.str(key)?;
            if got != want {
                return Err(MsgError::Invalid {
                    msg,
                    field: key.into(),
                    reason: format!("`{got}` is not supported; send `{want}`"),
                });
            }
        }
        let width = u32::try_from(r.size("width")?).map_err(|_| too_big(msg, "width"))?;
        let height = u32::try_from(r.size("height")?).map_err(|_| too_big(msg, "height"))?;
        let pixels = width as usize * height as usize;
        let s = one_row_struct(msg, array)?;
        let rgb_values = list_row0(msg, s, "rgb")?.ok_or_else(|| MsgError::Invalid {
            msg,
            field: "rgb".into(),
            reason: "null image".into(),
        })?;
        let rgb = flat::<UInt8Type>(msg, "rgb", rgb_values.as_ref())?;
        check_len(msg, "rgb", pixels * 3, rgb.len())?;
        let depth_m = match list_row0(msg, s, "depth_m")? {
            None => None,
            Some(values) => {
                let d = flat::<Float32Type>(msg, "depth_m", values.as_ref())?;
                check_len(msg, "depth_m", pixels, d.len())?;
                Some(d)
            }
        };
        let intrinsics = Intrinsics {
            fx_px: r.float("fx_px")?,
            fy_px: r.float("fy_px")?,
            cx_px: r.float("cx_px")?,
            cy_px: r.float("cy_px")?,
        };
        if !(intrinsics.fx_px > 0.0 && intrinsics.fy_px > 0.0) {
            return Err(MsgError::Invalid {
                msg,
                field: "fx_px".into(),
                reason: format!("focal lengths must be positive, got {intrinsics:?}"),
            });
        }
        let pose = r.floats("world_from_camera", 16)?;
        let mut world_from_camera = [0.0; 16];
        world_from_camera.copy_from_slice(&pose);
        Ok(Self {
            header,
            camera: r.str("camera")?.to_string(),
            width,
            height,
            rgb,
            depth_m,
            intrinsics,
            world_from_camera,
        })
    }
}

fn too_big(msg: &'static str, field: &str) -> MsgError {
    MsgError::Invalid {
        msg,
        field: field.into(),
        reason: "larger than u32".into(),
    }
}
