//! The 3D Foresight policy model: a causal transformer over language, vision and
//! proprioception tokens with flow, future and action queries (paper, Method).
//!
//! This crate holds what every part of the model is sized and wired by:
//! - [`Config`]: every size, with the `paper` and `small` presets, the ablation
//!   [`Variant`] and pretraining mode; no size lives outside it;
//! - [`TokenLayout`]: the order of tokens in one timestep and over the window;
//! - [`attention_mask`]: the paper's attention mask, as a table in its doc comment;
//! - [`nn`] and [`Backbone`]: differentiable blocks and the GPT-2 style backbone;
//!   [`PerceiverResampler`]; [`LanguageProjection`], [`ProprioEmbedding`] and the
//!   learned [`Queries`]; the [`decoder`]s (patch and flow, with MAE's 2-D sin-cos);
//! - [`ActionHead`]: the CVAE action chunk head (z = 0 at inference);
//! - [`Policy`]: all of it on encoder features, aux heads on or off;
//! - the frozen encoders: [`vit`] (MAE ViT-B/16 under the public checkpoint's
//!   names), [`efficientnet`] (EfficientNet-Lite0 from the PyPI package's ImageNet
//!   weights), [`language`] (all-MiniLM-L6-v2 from its PyPI package, CLIP ViT-B/32
//!   text under the public names);
//! - [`processor`]: resizing, the encoders by config, proprio/action normalisation;
//! - [`foresight`]: the aux heads' predictions back to images, depth and tracks,
//!   for viewing;
//! - [`kernels`]: vectorised GELU, layer norm and softmax for inference on frozen
//!   weights (candle's CPU GELU is scalar, its fused ops hop to the thread pool);
//! - [`flops`]: FLOPs of an inference step, for the benchmark;
//! - [`checkpoint`]: weights, config and normalisation stats in one folder;
//! - [`loss`]: the paper's loss terms and weights; [`schedule`]: warm-up + cosine
//!   learning rate and global-norm gradient clipping (candle-nn has neither).
//!
//! Training lives in `foresight-training`, the dora node in `nodes/policy`.

mod action_head;
mod backbone;
pub mod checkpoint;
mod config;
pub mod decoder;
pub mod efficientnet;
mod embed;
pub mod flops;
pub mod foresight;
pub mod kernels;
pub mod language;
mod layout;
pub mod loss;
mod mask;
pub mod nn;
mod policy;
pub mod processor;
mod resampler;
pub mod schedule;
pub mod testing;
mod variant;
pub mod vit;

pub use action_head::{ActionHead, ActionPrediction};
pub use backbone::Backbone;
pub use config::{
    Config, ConfigError, CvaeConfig, DecoderConfig, LanguageEncoder, LossWeights, ResamplerConfig,
    VisionEncoder,
};
pub use embed::{LanguageProjection, ProprioEmbedding, Queries};
pub use layout::{TokenKind, TokenLayout};
pub use mask::attention_mask;
pub use policy::{Policy, PolicyInput, PolicyOutput};
pub use resampler::PerceiverResampler;
pub use variant::Variant;
