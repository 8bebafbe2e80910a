//! Session-level facts kept as MCAP metadata records: episodes and camera intrinsics.

use std::collections::BTreeMap;

use foresight_msgs::{CameraFrame, EpisodeEvent, Intrinsics};

/// Metadata record name prefix of an episode (`foresight/episode/3`).
pub(crate) const EPISODE_PREFIX: &str = "foresight/episode/";
/// Metadata record name prefix of a camera (`foresight/camera/corner`).
pub(crate) const CAMERA_PREFIX: &str = "foresight/camera/";

/// One episode as the session records it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Episode index.
    pub episode: i64,
    /// Task name.
    pub task: String,
    /// Language instruction.
    pub instruction: String,
    /// Outcome, if the episode ended in the recording.
    pub success: Option<bool>,
    /// Steps taken (at the end event).
    pub steps: Option<i64>,
    /// The seed that placed a simulated episode's objects.
    pub seed: Option<i64>,
}

/// What a session says about itself.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SessionInfo {
    /// Episodes in order of their index.
    pub episodes: Vec<EpisodeSummary>,
    /// Cameras: (width px, height px, intrinsics).
    pub cameras: BTreeMap<String, (u32, u32, Intrinsics)>,
}

impl SessionInfo {
    /// Fraction of ended episodes that succeeded, if any ended.
    pub fn success_rate(&self) -> Option<f64> {
        let ended: Vec<bool> = self.episodes.iter().filter_map(|e| e.success).collect();
        (!ended.is_empty())
            .then(|| ended.iter().filter(|s| **s).count() as f64 / ended.len() as f64)
    }

    pub(crate) fn from_records(records: &[(String, BTreeMap<String, String>)]) -> Self {
        let mut info = Self::default();
        let mut episodes: BTreeMap<i64, EpisodeSummary> = BTreeMap::new();
        for (name, map) in records {
            let get = |k: &str| map.get(k).cloned().unwrap_or_default();
            if let Some(n) = name
                .strip_prefix(EPISODE_PREFIX)
                .and_then(|n| n.parse::<i64>().ok())
            {
                let e = episodes.entry(n).or_insert_with(|| EpisodeSummary {
                    episode: n,
                    task: String::new(),
                    instruction: String::new(),
                    success: None,
                    steps: None,
                    seed: None,
                });
                e.task = get("task");
                e.instruction = get("instruction");
                e.success = map
                    .get("success")
                    .and_then(|s| s.parse().ok())
                    .or(e.success);
                e.steps = map.get("steps").and_then(|s| s.parse().ok()).or(e.steps);
                e.seed = map.get("seed").and_then(|s| s.parse().ok()).or(e.seed);
            } else if let Some(cam) = name.strip_prefix(CAMERA_PREFIX) {
                let num = |k: &str| {
                    map.get(k)
                        .and_then(|s| s.parse::<f64>().ok())
                        .unwrap_or(0.0)
                };
                let k = Intrinsics {
                    fx_px: num("fx_px"),
                    fy_px: num("fy_px"),
                    cx_px: num("cx_px"),
                    cy_px: num("cy_px"),
                };
                info.cameras.insert(
                    cam.to_string(),
                    (num("width") as u32, num("height") as u32, k),
                );
            }
        }
        info.episodes = episodes.into_values().collect();
        info
    }
}

pub(crate) fn episode_record(e: &EpisodeEvent) -> (String, BTreeMap<String, String>) {
    let mut map = BTreeMap::new();
    map.insert("task".to_string(), e.task.clone());
    map.insert("instruction".to_string(), e.instruction.clone());
    map.insert(
        "start_or_end".to_string(),
        format!("{:?}", e.kind).to_lowercase(),
    );
    map.insert("stamp_ns".to_string(), e.header.stamp_ns.to_string());
    if let Some(p) = &e.placement {
        map.insert("seed".to_string(), p.seed.to_string());
    }
    if let Some(s) = e.success {
        map.insert("success".to_string(), s.to_string());
        map.insert("steps".to_string(), e.header.step.to_string());
    }
    (format!("{EPISODE_PREFIX}{}", e.header.episode), map)
}

pub(crate) fn camera_record(f: &CameraFrame) -> (String, BTreeMap<String, String>) {
    let k = f.intrinsics;
    let map = [
        ("width", f.width.to_string()),
        ("height", f.height.to_string()),
        ("fx_px", k.fx_px.to_string()),
        ("fy_px", k.fy_px.to_string()),
        ("cx_px", k.cx_px.to_string()),
        ("cy_px", k.cy_px.to_string()),
    ]
    .into_iter()
    .map(|(a, b)| (a.to_string(), b))
    .collect();
    (format!("{CAMERA_PREFIX}{}", f.camera), map)
}
