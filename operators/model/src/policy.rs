//! [`Policy`]: the whole model on encoder features — tokens in the layout order,
//! one backbone pass over the window, the action head, and (for training or
//! viewing) the depth, future RGB-D and flow decoders.

use candle_core::{Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::decoder::{FlowDecoder, PatchDecoder};
use crate::{
    ActionHead, ActionPrediction, Backbone, Config, LanguageProjection, PerceiverResampler,
    ProprioEmbedding, Queries, TokenKind,
};

/// One batch of model inputs, from the frozen encoders.
#[derive(Debug, Clone)]
pub struct PolicyInput {
    /// Sentence embedding `[b, lang_dim]` (one per episode).
    pub language: Tensor,
    /// Vision tokens `[b, T, views, 1 + patches, vis_dim]`, CLS first.
    pub vision: Tensor,
    /// Proprioception `[b, T, arm_dims + 1]` (ignored in pretraining).
    pub proprio: Tensor,
    /// Start pixels of the tracked points `[b, P, 2]` (grid at inference).
    pub start_px: Tensor,
}

/// What one forward pass gives.
#[derive(Debug, Clone)]
pub struct PolicyOutput {
    /// The action chunk (absent in pretraining).
    pub action: Option<ActionPrediction>,
    /// Current depth per view `[b, views, patches, patch²]`.
    pub depth: Option<Tensor>,
    /// Future RGB(-D) per view `[b, views, patches, patch² · channels]`.
    pub future: Option<Tensor>,
    /// 3-D (or 2-D) flow `[b, L, P, coords]`.
    pub flow: Option<Tensor>,
}

/// The 3D Foresight policy.
#[derive(Debug, Clone)]
pub struct Policy {
    cfg: Config,
    resamplers: Vec<PerceiverResampler>,
    cls_proj: Linear,
    patch_proj: Linear,
    language: LanguageProjection,
    proprio: Option<ProprioEmbedding>,
    queries: Queries,
    backbone: Backbone,
    depth: Option<PatchDecoder>,
    image: Option<PatchDecoder>,
    flow: Option<FlowDecoder>,
    action: Option<ActionHead>,
    /// Attention bias and timesteps of the inference subset (inputs, then the last
    /// step's flow and action queries).
    subset: (Tensor, Vec<Option<u32>>),
}

impl Policy {
    /// Every module the config asks for.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        cfg.check()
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let backbone = Backbone::new(cfg, vb.pp("backbone"))?;
        let vis = cfg.vision.width();
        let d = cfg.d_model;
        let v = cfg.variant;
        let needs_depth_decoder = v.has_current_depth() || v.future_has_depth();
        Self {
            resamplers: (0..cfg.active_views())
                .map(|i| {
                    PerceiverResampler::new(vis, &cfg.resampler, vb.pp(format!("resampler.{i}")))
                })
                .collect::<Result<_>>()?,
            cls_proj: linear(vis, d, vb.pp("cls_proj"))?,
            patch_proj: linear(vis, d, vb.pp("patch_proj"))?,
            language: LanguageProjection::new(cfg, vb.pp("language"))?,
            proprio: (!cfg.pretraining)
                .then(|| ProprioEmbedding::new(cfg, vb.pp("proprio")))
                .transpose()?,
            queries: Queries::new(cfg, vb.pp("queries"))?,
            depth: needs_depth_decoder
                .then(|| {
                    PatchDecoder::new(d, cfg.image_size, 1, &cfg.decoder, vb.pp("depth_decoder"))
                })
                .transpose()?,
            image: v
                .has_future()
                .then(|| {
                    PatchDecoder::new(d, cfg.image_size, 3, &cfg.decoder, vb.pp("image_decoder"))
                })
                .transpose()?,
            flow: v
                .has_flow()
                .then(|| {
                    FlowDecoder::new(
                        d,
                        cfg.image_size,
                        cfg.flow_steps,
                        v.flow_coords(),
                        &cfg.decoder,
                        vb.pp("flow_decoder"),
                    )
                })
                .transpose()?,
            action: (!cfg.pretraining)
                .then(|| ActionHead::new(cfg, vb.pp("action_head")))
                .transpose()?,
            subset: (
                Tensor::zeros(1, candle_core::DType::F32, vb.device())?,
                Vec::new(),
            ),
            backbone,
            cfg: cfg.clone(),
        }
        .with_subset()
    }

    fn with_subset(mut self) -> Result<Self> {
        let keep = self.backbone.action_subset();
        self.subset = self.backbone.subset_bias(&keep)?;
        Ok(self)
    }

    /// The config it was built with.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// One step's backbone image tokens from its encoder tokens: `[b, views, 1 +
    /// patches, vis_dim]` → `[b, views · (1 + r), d]` (CLS projected, patches
    /// resampled and projected, view by view). A frame's tokens do not depend on
    /// the rest of the window, so the policy node computes them once per frame.
    pub fn frame_tokens(&self, vision: &Tensor) -> Result<Tensor> {
        let (_, views, _, _) = vision.dims4()?;
        if views < self.resamplers.len() {
            candle_core::bail!(
                "policy: {views} views, the config needs {}",
                self.resamplers.len()
            );
        }
        let mut pieces = Vec::new();
        for (view, resampler) in self.resamplers.iter().enumerate() {
            let tokens = vision.narrow(1, view, 1)?.squeeze(1)?;
            let patches = tokens.dim(1)? - 1;
            pieces.push(self.cls_proj.forward(&tokens.narrow(1, 0, 1)?)?);
            pieces.push(
                self.patch_proj
                    .forward(&resampler.forward(&tokens.narrow(1, 1, patches)?)?)?,
            );
        }
        Tensor::cat(&pieces, 1)
    }

    /// Backbone tokens `[b, n, d]` in layout order, from per-step frame tokens.
    /// With `subset`, only the inference subset ([`Backbone::action_subset`]).
    fn tokens(&self, frames: &[Tensor], x: &PolicyInput, subset: bool) -> Result<Tensor> {
        let c = &self.cfg;
        if frames.len() != c.history {
            candle_core::bail!(
                "policy: {} steps of frames, the config needs {}",
                frames.len(),
                c.history
            );
        }
        let b = x.language.dim(0)?;
        let lang = self.language.forward(&x.language)?.unsqueeze(1)?;
        let flow_q = self.queries.flow(&x.start_px)?;
        let future_q = self.queries.future(b)?;
        let action_q = self.queries.action(b)?;
        let mut pieces = Vec::new();
        for (step, frame) in frames.iter().enumerate() {
            pieces.push(lang.clone());
            pieces.push(frame.clone());
            if let Some(p) = &self.proprio {
                pieces.push(
                    p.forward(&x.proprio.narrow(1, step, 1)?.squeeze(1)?)?
                        .unsqueeze(1)?,
                );
            }
            if subset && step + 1 < frames.len() {
                continue;
            }
            pieces.extend(flow_q.iter().cloned());
            if !subset {
                pieces.extend(future_q.iter().cloned());
            }
            pieces.extend(action_q.iter().cloned());
        }
        Tensor::cat(&pieces, 1)
    }

    /// Final states of `kind` at the last timestep, `[b, count, d]`.
    fn last(&self, hidden: &Tensor, kind: TokenKind) -> Result<Tensor> {
        let layout = self.backbone.layout();
        let idx: Vec<usize> = layout.indices(layout.steps - 1, kind).collect();
        hidden.narrow(1, idx[0], idx.len())
    }

    /// One pass. `aux` runs the depth, future and flow decoders (training, viewing);
    /// without it (and without `training`) only the action head runs, on a backbone
    /// pass over just the tokens the action depends on ([`Backbone::action_subset`]:
    /// 230 of the paper's 520) — the action is the same either way.
    /// `training` carries the true chunk and the CVAE noise (see [`ActionHead`]).
    pub fn forward(
        &self,
        x: &PolicyInput,
        aux: bool,
        training: Option<(&Tensor, &Tensor)>,
    ) -> Result<PolicyOutput> {
        let (_, t, views, _, _) = x.vision.dims5()?;
        if t != self.cfg.history || views < self.cfg.active_views() {
            candle_core::bail!(
                "policy: vision is {t} steps × {views} views, the config needs {} × {}",
                self.cfg.history,
                self.cfg.active_views()
            );
        }
        let frames = (0..t)
            .map(|step| self.frame_tokens(&x.vision.narrow(1, step, 1)?.squeeze(1)?))
            .collect::<Result<Vec<_>>>()?;
        self.forward_frames(&frames, x, aux, training)
    }

    /// [`forward`](Self::forward) on frame tokens already made by
    /// [`frame_tokens`](Self::frame_tokens), oldest first; `x.vision` is not read.
    pub fn forward_frames(
        &self,
        frames: &[Tensor],
        x: &PolicyInput,
        aux: bool,
        training: Option<(&Tensor, &Tensor)>,
    ) -> Result<PolicyOutput> {
        if !aux
            && training.is_none()
            && let Some(head) = &self.action
        {
            // Inference: only the tokens the action depends on (the same result).
            let (bias, steps) = &self.subset;
            let hidden =
                self.backbone
                    .forward_subset(&self.tokens(frames, x, true)?, bias, steps)?;
            let last = hidden.dim(1)? - 1;
            return Ok(PolicyOutput {
                action: Some(head.forward(&hidden.narrow(1, last, 1)?.squeeze(1)?, None)?),
                depth: None,
                future: None,
                flow: None,
            });
        }
        let hidden = self.backbone.forward(&self.tokens(frames, x, false)?)?;
        let action = match &self.action {
            Some(head) => Some(head.forward(
                &self.last(&hidden, TokenKind::ActionQuery)?.squeeze(1)?,
                training,
            )?),
            None => None,
        };
        let mut out = PolicyOutput {
            action,
            depth: None,
            future: None,
            flow: None,
        };
        if !aux {
            return Ok(out);
        }
        let v = self.cfg.variant;
        let per_view = |kind: fn(usize) -> TokenKind, dec: &PatchDecoder| -> Result<Tensor> {
            let views = (0..self.resamplers.len())
                .map(|i| dec.forward(&self.last(&hidden, kind(i))?))
                .collect::<Result<Vec<_>>>()?;
            Tensor::stack(&views, 1)
        };
        if let (true, Some(depth)) = (v.has_current_depth(), &self.depth) {
            out.depth = Some(per_view(|view| TokenKind::Vision { view }, depth)?);
        }
        if let Some(image) = &self.image {
            let rgb = per_view(|view| TokenKind::FutureQuery { view }, image)?;
            out.future = Some(match (v.future_has_depth(), &self.depth) {
                (true, Some(depth)) => Tensor::cat(
                    &[
                        &rgb,
                        &per_view(|view| TokenKind::FutureQuery { view }, depth)?,
                    ],
                    3,
                )?,
                _ => rgb,
            });
        }
        if let Some(flow) = &self.flow {
            let layout = self.backbone.layout();
            let idx: Vec<usize> = layout
                .indices(layout.steps - 1, TokenKind::FlowQuery)
                .collect();
            out.flow = Some(flow.forward(&hidden.narrow(1, idx[0], idx.len())?, &x.start_px)?);
        }
        Ok(out)
    }
}
