//! [`Runner`]: the policy node's state, free of dora so it is tested directly.
//!
//! Frames, proprio and episode events arrive on separate inputs and in any order.
//! A step runs once all of its cameras' frames and its proprio are in and its
//! episode's instruction is known. Each frame is encoded once, on arrival (the
//! frozen encoder, then the per-frame part of the policy: CLS projection and the
//! perceiver resampler); a step keeps those tokens for the next T − 1 steps.
//! Before T steps of an episode exist, step 0 stands in for the missing ones, exactly
//! as training pads its windows (`foresight_dataset::padded_history`).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;

use candle_core::{Device, Tensor};
use foresight_dataset::padded_history;
use foresight_model::checkpoint::{self, Checkpoint};
use foresight_model::language::Language;
use foresight_model::processor::{Normalizer, Vision, resize_rgb8, rgb_tensor};
use foresight_model::{Config, Policy, PolicyInput};
use foresight_msgs::{ActionChunk, CameraFrame, EpisodeEvent, Header, Proprio};

use crate::foresight::{Current, ForesightMsgs, messages};

/// Steps waiting for a partner are dropped beyond this many, oldest first. On a
/// full-speed replay proprio runs far ahead of the frames (which queue behind the
/// encoder), so this is generous: a waiting step without frames is a few floats.
const MAX_PENDING: usize = 4096;

#[derive(Default)]
struct Pending {
    frames: Vec<Option<Tensor>>,
    /// The frames as the model saw them, kept only with foresight on.
    current: Vec<Option<Current>>,
    proprio: Option<Vec<f32>>,
    stamp_ns: i64,
}

/// The policy's answer for one step.
#[derive(Debug, Clone)]
pub struct Answer {
    /// The K-step chunk, raw action units.
    pub chunk: ActionChunk,
    /// The aux heads' predictions, with foresight on.
    pub foresight: Option<ForesightMsgs>,
}

/// The policy node's state.
pub struct Runner {
    cfg: Config,
    policy: Policy,
    norm: Normalizer,
    vision: Vision,
    language: Language,
    cameras: Vec<String>,
    device: Device,
    instructions: HashMap<i64, Tensor>,
    embedded: HashMap<String, Tensor>,
    pending: BTreeMap<(i64, i64), Pending>,
    history: VecDeque<(i64, Tensor, Vec<f32>)>,
    /// Steps of the current episode run so far.
    seen: usize,
    episode: Option<i64>,
    start_px: Tensor,
    start_grid: Vec<[f32; 2]>,
    foresight: bool,
}

impl Runner {
    /// Load a checkpoint folder and the frozen encoders its config names.
    pub fn load(ckpt: &Path, models: &Path, cameras: Vec<String>) -> eyre::Result<Self> {
        let device = Device::Cpu;
        let Checkpoint {
            config,
            policy,
            stats,
            ..
        } = checkpoint::load(ckpt, &device)?;
        if cameras.len() < config.active_views() {
            eyre::bail!(
                "{} cameras given ({cameras:?}); the checkpoint's config uses {} views",
                cameras.len(),
                config.active_views()
            );
        }
        let norm = Normalizer::new(&config, stats)?;
        let vision = Vision::load(config.vision, models, &device)?;
        let language = Language::load(config.language, models, &device)?;
        // Flow queries embed their start pixels; at inference they are a grid.
        let side = (config.flow_points as f64).sqrt().ceil().max(1.0) as usize;
        let cell = config.image_size as f32 / side as f32;
        let start_grid: Vec<[f32; 2]> = (0..config.flow_points)
            .map(|i| {
                let (r, c) = (i / side, i % side);
                [(c as f32 + 0.5) * cell, (r as f32 + 0.5) * cell]
            })
            .collect();
        let start_px = Tensor::from_vec(
            start_grid.iter().flatten().copied().collect(),
            (1, config.flow_points, 2),
            &device,
        )?;
        Ok(Self {
            cameras: cameras[..config.active_views()].to_vec(),
            cfg: config,
            policy,
            norm,
            vision,
            language,
            device,
            instructions: HashMap::new(),
            embedded: HashMap::new(),
            pending: BTreeMap::new(),
            history: VecDeque::new(),
            seen: 0,
            episode: None,
            start_px,
            start_grid,
            foresight: false,
        })
    }

    /// Run the aux heads at every step and return their predictions (for viewing;
    /// the action is the same either way; the step takes 2.5–5× as long).
    pub fn set_foresight(&mut self, on: bool) {
        self.foresight = on;
    }

    /// The checkpoint's config.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// An episode event: its instruction is embedded once (and once per text).
    pub fn episode(&mut self, e: &EpisodeEvent) -> eyre::Result<Vec<Answer>> {
        if !self.instructions.contains_key(&e.header.episode) {
            let emb = match self.embedded.get(&e.instruction) {
                Some(t) => t.clone(),
                None => {
                    let t = self.language.embed(&e.instruction)?.unsqueeze(0)?;
                    self.embedded.insert(e.instruction.clone(), t.clone());
                    t
                }
            };
            self.instructions.insert(e.header.episode, emb);
        }
        self.run_ready()
    }

    /// A camera frame: encoded now if it is one of the policy's cameras.
    pub fn frame(&mut self, f: &CameraFrame) -> eyre::Result<Vec<Answer>> {
        let Some(view) = self.cameras.iter().position(|c| *c == f.camera) else {
            return Ok(Vec::new());
        };
        let size = self.cfg.image_size;
        let rgb = resize_rgb8(&f.rgb, f.width, f.height, size as u32)
            .map_err(|e| eyre::eyre!("camera `{}`: {e}", f.camera))?;
        let current = if self.foresight {
            Some(Current::new(f, rgb.clone(), size)?)
        } else {
            None
        };
        let tokens = self
            .vision
            .encode(&rgb_tensor(&[rgb], size, &self.device)?)?;
        let views = self.cameras.len();
        let p = self.slot(&f.header);
        if p.frames.is_empty() {
            p.frames = vec![None; views];
            p.current = vec![None; views];
        }
        p.frames[view] = Some(tokens);
        p.current[view] = current;
        self.run_ready()
    }

    /// Proprioception of a step.
    pub fn proprio(&mut self, p: &Proprio) -> eyre::Result<Vec<Answer>> {
        let mut raw = p.ee_pose.clone();
        raw.push(p.gripper);
        if raw.len() != self.cfg.arm_dims + 1 {
            eyre::bail!(
                "proprio has {} values; the checkpoint expects {} arm values and the gripper",
                raw.len(),
                self.cfg.arm_dims
            );
        }
        if let Some(i) = raw.iter().position(|v| !v.is_finite()) {
            eyre::bail!(
                "proprio of episode {} step {}: value {i} is {}; the step is skipped",
                p.header.episode,
                p.header.step,
                raw[i]
            );
        }
        let normed = self.norm.proprio(&raw);
        self.slot(&p.header).proprio = Some(normed);
        self.run_ready()
    }

    fn slot(&mut self, h: &Header) -> &mut Pending {
        while self.pending.len() >= MAX_PENDING {
            self.pending.pop_first();
        }
        let p = self.pending.entry((h.episode, h.step)).or_default();
        p.stamp_ns = p.stamp_ns.max(h.stamp_ns);
        p
    }

    /// Run every complete step, oldest first.
    fn run_ready(&mut self) -> eyre::Result<Vec<Answer>> {
        let mut out = Vec::new();
        loop {
            let ready = self.pending.iter().find_map(|(k, p)| {
                let complete = p.proprio.is_some()
                    && !p.frames.is_empty()
                    && p.frames.iter().all(Option::is_some)
                    && self.instructions.contains_key(&k.0);
                complete.then_some(*k)
            });
            let Some(key) = ready else { break };
            // Steps older than this one can no longer complete in order.
            let Some(p) = self.pending.remove(&key) else {
                break;
            };
            self.pending.retain(|k, _| *k > key);
            out.push(self.step(key, p)?);
        }
        Ok(out)
    }

    fn step(&mut self, (episode, step): (i64, i64), p: Pending) -> eyre::Result<Answer> {
        let views: Vec<Tensor> = p.frames.into_iter().flatten().collect();
        let vision = Tensor::stack(&views, 1)?;
        let frame = self.policy.frame_tokens(&vision)?;
        if self.episode != Some(episode) {
            self.history.clear();
            self.episode = Some(episode);
            self.seen = 0;
        }
        self.history
            .push_back((step, frame, p.proprio.unwrap_or_default()));
        self.seen += 1;
        while self.history.len() > self.cfg.history {
            self.history.pop_front();
        }
        let t = self.cfg.history;
        // The same window as training's: before T steps, step 0 stands in.
        let first_kept = self.seen - self.history.len();
        let window: Vec<&(i64, Tensor, Vec<f32>)> = padded_history(self.seen - 1, t)
            .into_iter()
            .map(|s| &self.history[s - first_kept])
            .collect();
        let frames: Vec<Tensor> = window.iter().map(|w| w.1.clone()).collect();
        let proprio: Vec<f32> = window.iter().flat_map(|w| w.2.iter().copied()).collect();
        let lang = self.instructions[&episode].clone();
        let x = PolicyInput {
            language: lang,
            vision: Tensor::zeros((1, 1), candle_core::DType::F32, &self.device)?,
            proprio: Tensor::from_vec(proprio, (1, t, self.cfg.arm_dims + 1), &self.device)?,
            start_px: self.start_px.clone(),
        };
        let out = self
            .policy
            .forward_frames(&frames, &x, self.foresight, None)?;
        let act = out.action.as_ref().ok_or_else(|| {
            eyre::eyre!("the checkpoint is a pretraining model: it has no action head")
        })?;
        let arm = act.arm.squeeze(0)?.to_vec2::<f32>()?;
        let logits = act.gripper_logits.squeeze(0)?.to_vec1::<f32>()?;
        let values: Vec<f32> = arm
            .iter()
            .zip(&logits)
            .flat_map(|(a, g)| self.norm.action(a, *g))
            .collect();
        if values.iter().any(|v| !v.is_finite()) {
            // Never hand the actuator a non-finite command: it holds on no input.
            eyre::bail!(
                "episode {episode} step {step}: the policy's action is not finite; not sent"
            );
        }
        let header = Header {
            stamp_ns: p.stamp_ns,
            episode,
            step,
        };
        let foresight = if self.foresight {
            let current: Vec<Current> = p.current.into_iter().flatten().collect();
            Some(messages(
                &self.cfg,
                &out,
                &current,
                &self.start_grid,
                header,
            )?)
        } else {
            None
        };
        Ok(Answer {
            foresight,
            chunk: ActionChunk {
                header,
                arm_dims: self.cfg.arm_dims,
                values,
            },
        })
    }
}

#[cfg(test)]
#[path = "runner_tests.rs"]
mod tests;
