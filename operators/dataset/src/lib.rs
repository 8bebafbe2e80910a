//! Training samples from recorded sessions.
//!
//! [`episodes`] regroups a session's messages by (episode, step) into [`Step`]s:
//! every camera's frame, proprio, the executed action and the tracks that start
//! there. [`Windows`] then indexes the paper's samples: for the current step t,
//! the T steps t−T+1..=t, the future frame at t+S, the K actions from t and the
//! L-step tracks from t. Windows stay inside one episode; at the episode's end the
//! future frame and the action chunk repeat the last step (the robot holds).

use std::collections::BTreeMap;

use foresight_msgs::{ActionChunk, CameraFrame, EpisodeEvent, Message, MsgError, Proprio, Tracks};
use foresight_recording::{RecordingError, Session};

/// Why a session cannot be turned into samples.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A message does not decode.
    #[error("{topic} message {index}: {source}")]
    Message {
        /// Its topic.
        topic: String,
        /// Its position on the topic.
        index: usize,
        /// The decoding error.
        source: MsgError,
    },
    /// The payload itself is unreadable.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A step lacks something every step needs.
    #[error(
        "episode {episode} step {step}: no {what}; record `{what}` (dataflows/collect.yml does)"
    )]
    Incomplete {
        /// Episode.
        episode: i64,
        /// Step.
        step: i64,
        /// What is missing.
        what: String,
    },
}

/// Everything recorded at one step.
#[derive(Debug, Clone)]
pub struct Step {
    /// Step index in the episode.
    pub step: i64,
    /// Frames by camera name.
    pub frames: BTreeMap<String, CameraFrame>,
    /// Proprioception.
    pub proprio: Proprio,
    /// The executed action (arm dims, then gripper), if one was recorded.
    pub action: Option<Vec<f32>>,
    /// Tracks starting at this step, if recorded.
    pub tracks: Option<Tracks>,
}

/// One episode of a session.
#[derive(Debug, Clone)]
pub struct Episode {
    /// Episode index.
    pub index: i64,
    /// Task name.
    pub task: String,
    /// Instruction.
    pub instruction: String,
    /// Outcome, if it ended.
    pub success: Option<bool>,
    /// Steps in order.
    pub steps: Vec<Step>,
}

fn decode_all<M: Message>(session: &Session, topic: &str) -> Result<Vec<M>, DatasetError> {
    session
        .topic(topic)
        .enumerate()
        .map(|(index, m)| {
            let (array, meta) = m.decode()?;
            M::from_arrow(&array, &meta).map_err(|source| DatasetError::Message {
                topic: topic.to_string(),
                index,
                source,
            })
        })
        .collect()
}

/// Regroup a session into episodes of complete steps (frames and proprio present).
pub fn episodes(session: &Session) -> Result<Vec<Episode>, DatasetError> {
    let key = |h: &foresight_msgs::Header| (h.episode, h.step);
    let mut frames: BTreeMap<(i64, i64), BTreeMap<String, CameraFrame>> = BTreeMap::new();
    for f in decode_all::<CameraFrame>(session, "frames")? {
        frames
            .entry(key(&f.header))
            .or_default()
            .insert(f.camera.clone(), f);
    }
    let mut proprio: BTreeMap<(i64, i64), Proprio> = decode_all::<Proprio>(session, "proprio")?
        .into_iter()
        .map(|p| (key(&p.header), p))
        .collect();
    let mut actions: BTreeMap<(i64, i64), Vec<f32>> = decode_all::<ActionChunk>(session, "action")?
        .into_iter()
        .filter_map(|a| a.action(0).map(|row| (key(&a.header), row.to_vec())))
        .collect();
    let mut tracks: BTreeMap<(i64, i64), Tracks> = decode_all::<Tracks>(session, "tracks")?
        .into_iter()
        .map(|t| (key(&t.header), t))
        .collect();
    let events = decode_all::<EpisodeEvent>(session, "episode")?;
    let mut out: BTreeMap<i64, Episode> = BTreeMap::new();
    for e in &events {
        let ep = out.entry(e.header.episode).or_insert_with(|| Episode {
            index: e.header.episode,
            task: e.task.clone(),
            instruction: e.instruction.clone(),
            success: None,
            steps: Vec::new(),
        });
        ep.success = e.success.or(ep.success);
    }
    for ((episode, step), frames) in frames {
        let proprio = proprio
            .remove(&(episode, step))
            .ok_or_else(|| DatasetError::Incomplete {
                episode,
                step,
                what: "proprio".into(),
            })?;
        let ep = out.entry(episode).or_insert_with(|| Episode {
            index: episode,
            task: String::new(),
            instruction: String::new(),
            success: None,
            steps: Vec::new(),
        });
        ep.steps.push(Step {
            step,
            frames,
            proprio,
            action: actions.remove(&(episode, step)),
            tracks: tracks.remove(&(episode, step)),
        });
    }
    Ok(out.into_values().filter(|e| !e.steps.is_empty()).collect())
}

/// The window sizes of a sample (the model's T, S, K, L).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WindowSpec {
    /// T: steps of history (the current one included).
    pub history: usize,
    /// S: the future frame is at t + S.
    pub future_shift: usize,
    /// K: actions from t.
    pub action_chunk: usize,
}

/// One sample: step indices into an episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Window {
    /// Episode position in the list given to [`Windows::new`].
    pub episode: usize,
    /// History steps, oldest first; the last is the current step t.
    pub history: Vec<usize>,
    /// The future frame's step (t + S, or the last step).
    pub future: usize,
    /// Steps whose actions form the chunk (t..t+K, the last repeated at the end).
    pub actions: Vec<usize>,
}

/// Every window of a set of episodes.
#[derive(Debug, Clone)]
pub struct Windows {
    /// The windows, episode by episode.
    pub windows: Vec<Window>,
}

/// The history of step `t` as the policy node assembles it at run time: the last
/// `history` steps up to `t`, with step 0 standing in for those before the
/// episode's start (so the first steps of an episode, which inference pads,
/// are trained on exactly as they are run).
pub fn padded_history(t: usize, history: usize) -> Vec<usize> {
    let h = history.max(1);
    (0..h).map(|i| (t + i + 1).saturating_sub(h)).collect()
}

impl Windows {
    /// One window per step of each episode, the first T − 1 padded as the node
    /// pads them ([`padded_history`]).
    pub fn new(episodes: &[Episode], spec: WindowSpec) -> Self {
        let mut windows = Vec::new();
        for (e, ep) in episodes.iter().enumerate() {
            let n = ep.steps.len();
            for t in 0..n {
                windows.push(Window {
                    episode: e,
                    history: padded_history(t, spec.history),
                    future: (t + spec.future_shift).min(n - 1),
                    actions: (t..t + spec.action_chunk).map(|s| s.min(n - 1)).collect(),
                });
            }
        }
        Self { windows }
    }
}
