//! [`ActionChunk`]: K future actions, each arm deltas plus a gripper command.

use arrow::array::ArrayRef;
use arrow::datatypes::Float32Type;

use crate::meta::MetaReader;
use crate::util::{check_len, f32_array, finite, flat};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// A chunk of `steps` actions of `arm_dims + 1` values each, row-major.
///
/// Row `k` is the action for step `header.step + k`; the actuator executes row 0
/// of the newest chunk. Meta-World: `arm_dims = 3` (Δxyz) and the gripper in [-1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunk {
    /// Time, episode and step of the observation the chunk answers.
    pub header: Header,
    /// Arm values per action.
    pub arm_dims: usize,
    /// `steps * (arm_dims + 1)` values.
    pub values: Vec<f32>,
}

impl ActionChunk {
    /// Values per action (arm plus gripper).
    pub fn width(&self) -> usize {
        self.arm_dims + 1
    }

    /// Number of actions in the chunk.
    pub fn steps(&self) -> usize {
        self.values.len() / self.width()
    }

    /// Action `k` of the chunk, if present.
    pub fn action(&self, k: usize) -> Option<&[f32]> {
        let w = self.width();
        self.values.get(k * w..(k + 1) * w)
    }
}

impl Message for ActionChunk {
    const NAME: &'static str = "ActionChunk";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        meta.insert("arm_dims".into(), MetaValue::Int(self.arm_dims as i64));
        meta.insert("steps".into(), MetaValue::Int(self.steps() as i64));
        (f32_array(self.values.clone().into()), meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let r = MetaReader { msg, meta };
        let header = Header::read(&r)?;
        let arm_dims = r.size("arm_dims")?;
        let steps = r.size("steps")?;
        if steps == 0 {
            return Err(MsgError::Invalid {
                msg,
                field: "steps".into(),
                reason: "a chunk needs at least one action".into(),
            });
        }
        let values = flat::<Float32Type>(msg, "<payload>", array.as_ref())?;
        check_len(msg, "<payload>", steps * (arm_dims + 1), values.len())?;
        finite(msg, "<payload>", &values)?;
        Ok(Self {
            header,
            arm_dims,
            values: values.to_vec(),
        })
    }
}
