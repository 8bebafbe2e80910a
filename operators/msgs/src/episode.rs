//! [`EpisodeEvent`]: episode boundaries with task, instruction and outcome, and on
//! simulated episodes the seed that placed the objects and where it put them.

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, BooleanArray, StringArray, StructArray};
use arrow::datatypes::{DataType, Field};

use crate::meta::MetaReader;
use crate::util::{column, one_row_struct, wrong_type};
use crate::{Header, Message, Meta, MetaValue, MsgError};

/// Whether an episode starts or ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeEventKind {
    /// The first observation of the episode follows.
    Start,
    /// The episode is over; `success` is set.
    End,
}

impl EpisodeEventKind {
    fn as_str(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::End => "end",
        }
    }
}

/// An episode boundary. The episode index is `header.episode`.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEvent {
    /// Time, episode and step (the step count at the end).
    pub header: Header,
    /// Start or end.
    pub kind: EpisodeEventKind,
    /// Task name (`pick-place-v3`).
    pub task: String,
    /// Natural-language instruction.
    pub instruction: String,
    /// Outcome, on `End` events.
    pub success: Option<bool>,
    /// What placed the objects, on simulated episodes (metadata `seed`,
    /// `object_init_m`, `goal_m`); `None` on recorded robots and older sessions.
    pub placement: Option<Placement>,
}

/// The seeded randomisation of one simulated episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The seed given to the simulator before its reset.
    pub seed: i64,
    /// The object's initial position in the world frame, metres.
    pub object_init_m: [f32; 3],
    /// The goal position in the world frame, metres.
    pub goal_m: [f32; 3],
}

impl Message for EpisodeEvent {
    const NAME: &'static str = "EpisodeEvent";

    fn to_arrow(&self) -> (ArrayRef, Meta) {
        let strings = |v: &str| -> ArrayRef { Arc::new(StringArray::from(vec![v.to_string()])) };
        let fields = vec![
            Arc::new(Field::new("kind", DataType::Utf8, false)),
            Arc::new(Field::new("task", DataType::Utf8, false)),
            Arc::new(Field::new("instruction", DataType::Utf8, false)),
            Arc::new(Field::new("success", DataType::Boolean, true)),
        ];
        let columns = vec![
            strings(self.kind.as_str()),
            strings(&self.task),
            strings(&self.instruction),
            Arc::new(BooleanArray::from(vec![self.success])) as ArrayRef,
        ];
        let array = Arc::new(StructArray::new(fields.into(), columns, None));
        let mut meta = Meta::new();
        self.header.write(&mut meta);
        if let Some(p) = &self.placement {
            let floats = |v: &[f32; 3]| MetaValue::ListFloat(v.iter().map(|x| *x as f64).collect());
            meta.insert("seed".into(), MetaValue::Int(p.seed));
            meta.insert("object_init_m".into(), floats(&p.object_init_m));
            meta.insert("goal_m".into(), floats(&p.goal_m));
        }
        (array, meta)
    }

    fn from_arrow(array: &ArrayRef, meta: &Meta) -> Result<Self, MsgError> {
        let msg = Self::NAME;
        let reader = MetaReader { msg, meta };
        let header = Header::read(&reader)?;
        let placement = if reader.has("seed") {
            let xyz = |key: &str| -> Result<[f32; 3], MsgError> {
                let v = reader.floats(key, 3)?;
                Ok([v[0] as f32, v[1] as f32, v[2] as f32])
            };
            Some(Placement {
                seed: reader.int("seed")?,
                object_init_m: xyz("object_init_m")?,
                goal_m: xyz("goal_m")?,
            })
        } else {
            None
        };
        let s = one_row_struct(msg, array)?;
        let string = |name: &str| -> Result<String, MsgError> {
            let col = column(msg, s, name)?;
            let a = col
                .as_any()
                .downcast_ref::<StringArray>()
                .ok_or_else(|| wrong_type(msg, name, "Utf8", col.data_type()))?;
            Ok(a.value(0).to_string())
        };
        let kind = match string("kind")?.as_str() {
            "start" => EpisodeEventKind::Start,
            "end" => EpisodeEventKind::End,
            other => {
                return Err(MsgError::Invalid {
                    msg,
                    field: "kind".into(),
                    reason: format!("`{other}`; expected `start` or `end`"),
                });
            }
        };
        let col = column(msg, s, "success")?;
        let success = col
            .as_any()
            .downcast_ref::<BooleanArray>()
            .ok_or_else(|| wrong_type(msg, "success", "Boolean", col.data_type()))?;
        Ok(Self {
            header,
            kind,
            task: string("task")?,
            instruction: string("instruction")?,
            success: (!success.is_null(0)).then(|| success.value(0)),
            placement,
        })
    }
}
