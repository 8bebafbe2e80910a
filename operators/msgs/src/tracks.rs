//! [`Tracks`]: L-step 3-D point tracks, the paper's τ ∈ R^{L×P×3}.

use arrow::array::{Array, ArrayRef, BooleanArray};
use arrow::datatypes::Float32Type;

use crate::meta::MetaReader;
use crate::util::{
    bool_array, check_len, f32_array, flat, list_of, list_row0, one_row_struct, struct_of,
    wrong_type,
};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// Tracks of `points` points over `steps` frames, starting at the frame in `header`.
///
/// `uvz[(l * points + p) * 3 ..][..3]` is point `p` at step `l`: pixel column `u`,
/// pixel row `v`, metric depth `z` in metres. Step 0 holds the query points.
/// Where `visible` is false the point was lost (occluded, out of view, no depth)
/// and its values are the last known ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks {
    /// Time, episode and step of the first frame.
    pub header: Header,
    /// The camera the tracks are in.
    pub camera: String,
    /// L, number of frames per track.
    pub steps: usize,
    /// P, number of tracked points.
    pub points: usize,
    /// `steps * points * 3` values: u px, v px, z m.
    pub uvz: Vec<f32>,
    /// `steps * points` flags.
    pub visible: Vec<bool>,
}

impl Tracks {
    /// Point `p` at step `l` as (u px, v px, z m).
    pub fn at(&self, l: usize, p: usize) -> [f32; 3] {
        let i = (l * self.points + p) * 3;
        [self.uvz[i], self.uvz[i + 1], self.uvz[i + 2]]
    }
}

impl Message for Tracks {
    const NAME: &'static str = "Tracks";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let array = struct_of(vec![
            ("uvz", list_of(f32_array(self.uvz.clone().into()), false)),
            ("visible", list_of(bool_array(&self.visible), false)),
        ]);
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        meta.insert("camera".into(), MetaValue::Str(self.camera.clone()));
        meta.insert("steps".into(), MetaValue::Int(self.steps as i64));
        meta.insert("points".into(), MetaValue::Int(self.points as i64));
        (array, meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let r = MetaReader { msg, meta };
        let header = Header::read(&r)?;
        let steps = r.size("steps")?;
        let points = r.size("points")?;
        let s = one_row_struct(msg, array)?;
        let missing = |field: &str| MsgError::Invalid {
            msg,
            field: field.into(),
            reason: "null".into(),
        };
        let uvz_values = list_row0(msg, s, "uvz")?.ok_or_else(|| missing("uvz"))?;
        let uvz = flat::<Float32Type>(msg, "uvz", uvz_values.as_ref())?;
        check_len(msg, "uvz", steps * points * 3, uvz.len())?;
        let vis_values = list_row0(msg, s, "visible")?.ok_or_else(|| missing("visible"))?;
        let vis = vis_values
            .as_any()
            .downcast_ref::<BooleanArray>()
            .ok_or_else(|| wrong_type(msg, "visible", "Boolean", vis_values.data_type()))?;
        check_len(msg, "visible", steps * points, vis.len())?;
        Ok(Self {
            header,
            camera: r.str("camera")?.to_string(),
            steps,
            points,
            uvz: uvz.to_vec(),
            visible: vis.iter().map(|v| v.unwrap_or(false)).collect(),
        })
    }
}
