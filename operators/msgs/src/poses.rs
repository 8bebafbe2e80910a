//! [`ObjectPoses`]: ground-truth poses of named simulator bodies.

use arrow::array::ArrayRef;
use arrow::datatypes::Float32Type;

use crate::meta::MetaReader;
use crate::util::{check_len, f32_array, finite, flat};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// World poses of named bodies: per body x y z (metres) and a unit quaternion w x y z.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPoses {
    /// Time, episode and step.
    pub header: Header,
    /// Body names, one per pose.
    pub names: Vec<String>,
    /// `names.len() * 7` values.
    pub poses: Vec<f32>,
}

impl ObjectPoses {
    /// Pose `i` as (position, quaternion w x y z).
    pub fn pose(&self, i: usize) -> ([f32; 3], [f32; 4]) {
        let p = &self.poses[i * 7..i * 7 + 7];
        ([p[0], p[1], p[2]], [p[3], p[4], p[5], p[6]])
    }
}

impl Message for ObjectPoses {
    const NAME: &'static str = "ObjectPoses";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        meta.insert("names".into(), MetaValue::ListStr(self.names.clone()));
        (f32_array(self.poses.clone().into()), meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let r = MetaReader { msg, meta };
        let header = Header::read(&r)?;
        let names = r.strings("names")?;
        let poses = flat::<Float32Type>(msg, "<payload>", array.as_ref())?;
        check_len(msg, "<payload>", names.len() * 7, poses.len())?;
        finite(msg, "<payload>", &poses)?;
        Ok(Self {
            header,
            names,
            poses: poses.to_vec(),
        })
    }
}
