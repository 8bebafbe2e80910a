//! [`Proprio`]: end-effector pose and gripper opening.

use arrow::array::ArrayRef;
use arrow::datatypes::Float32Type;

use crate::meta::MetaReader;
use crate::util::{check_len, f32_array, finite, flat};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// Proprioception: `arm_dims` pose values (6 in the paper: xyz in metres and
/// roll-pitch-yaw in radians; 3 on Meta-World: xyz), then the gripper opening.
#[derive(Debug, Clone, PartialEq)]
pub struct Proprio {
    /// Time, episode and step.
    pub header: Header,
    /// End-effector pose values.
    pub ee_pose: Vec<f32>,
    /// Gripper opening (Meta-World: 0 closed to 1 open).
    pub gripper: f32,
}

impl Message for Proprio {
    const NAME: &'static str = "Proprio";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let mut values = self.ee_pose.clone();
        values.push(self.gripper);
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        meta.insert("arm_dims".into(), MetaValue::Int(self.ee_pose.len() as i64));
        (f32_array(values.into()), meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let r = MetaReader { msg, meta };
        let header = Header::read(&r)?;
        let arm_dims = r.size("arm_dims")?;
        let values = flat::<Float32Type>(msg, "<payload>", array.as_ref())?;
        check_len(msg, "<payload>", arm_dims + 1, values.len())?;
        finite(msg, "<payload>", &values)?;
        Ok(Self {
            header,
            ee_pose: values[..arm_dims].to_vec(),
            gripper: values[arm_dims],
        })
    }
}
