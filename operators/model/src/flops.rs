//! Matrix-multiply FLOPs of one policy step at inference (aux heads off), counted
//! from the config layer by layer, for the benchmark's fraction of peak. Norms,
//! activations and softmax are left out (about 1 % here). At inference the
//! backbone runs the input tokens and the last step's flow and action queries
//! only (`Backbone::action_subset`).

use crate::{Config, TokenLayout};

/// FLOPs of one step, split as the node spends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepFlops {
    /// The new frame's per-frame work, all views: projections and the resampler.
    pub frame: u64,
    /// The window: backbone over the inference tokens, then the action decoder.
    pub window: u64,
}

impl StepFlops {
    /// Both parts.
    pub fn total(&self) -> u64 {
        self.frame + self.window
    }
}

fn linear(tokens: usize, inp: usize, out: usize) -> u64 {
    2 * (tokens * inp * out) as u64
}

fn attention(queries: usize, keys: usize, width: usize) -> u64 {
    2 * 2 * (queries * keys * width) as u64
}

/// A pre-norm block with an MLP of `mlp` over `n` tokens of `width`.
fn block(n: usize, width: usize, mlp: usize) -> u64 {
    linear(n, width, 3 * width)
        + attention(n, n, width)
        + linear(n, width, width)
        + linear(n, width, mlp)
        + linear(n, mlp, width)
}

/// Count one step for encoder tokens of `patches` patches (plus CLS) per view.
pub fn step_flops(cfg: &Config, patches: usize) -> StepFlops {
    let vis = cfg.vision.width();
    let d = cfg.d_model;
    let r = cfg.resampler.latents;
    let inner = cfg.resampler.heads * cfg.resampler.head_dim;
    let per_view = linear(1, vis, d)
        + linear(r, vis, d)
        + cfg.resampler.depth as u64
            * (linear(r, vis, inner)
                + linear(patches + r, vis, 2 * inner)
                + attention(r, patches + r, inner)
                + linear(r, inner, vis)
                + linear(r, vis, 4 * vis)
                + linear(r, 4 * vis, vis));
    let frame = cfg.active_views() as u64 * per_view;
    let layout = TokenLayout::new(cfg);
    let inputs = layout.per_step.iter().filter(|k| k.is_input()).count();
    let queries = if cfg.variant.has_flow() {
        cfg.flow_queries
    } else {
        0
    } + 1;
    let n = cfg.history * inputs + queries;
    let backbone = cfg.layers as u64 * block(n, d, cfg.mlp);
    let c = cfg.cvae;
    let dec_tokens = 2 + cfg.action_chunk;
    let action = linear(1, d, c.width)
        + c.blocks as u64 * block(dec_tokens, c.width, 4 * c.width)
        + linear(cfg.action_chunk, c.width, cfg.arm_dims + 1);
    let lang = linear(1, cfg.language.width(), d);
    StepFlops {
        frame,
        window: backbone + action + lang,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_backbone_dominates_the_paper_step_and_counts_scale() {
        let p = Config::paper();
        let f = step_flops(&p, 196);
        // 10 steps × 22 inputs + 9 flow + 1 action = 230 tokens, × 12 layers ×
        // (2·(4·384² + 2·384·1536) + 4·230·384).
        let n = 230u64;
        let expected = 12 * (2 * n * (4 * 384 * 384 + 2 * 384 * 1536) + 4 * n * n * 384);
        assert!(
            (f.window as f64 / expected as f64 - 1.0).abs() < 0.01,
            "{f:?}"
        );
        assert!(f.frame < f.window);
        // Twice the history, at least twice the backbone work.
        let mut long = p.clone();
        long.history = 20;
        assert!(step_flops(&long, 196).window > 2 * f.window);
    }
}
