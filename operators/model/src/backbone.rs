//! The GPT-2 style backbone: learned timestep embedding on input tokens, masked
//! blocks, final layer norm (`wpe`, `h.{i}`, `ln_f`).

use candle_core::{Result, Tensor};
use candle_nn::{Embedding, Module, VarBuilder, embedding};

use crate::nn::{Block, LayerNorm, mask_bias};
use crate::{Config, TokenLayout, attention_mask};

/// The causal transformer over one window of tokens.
#[derive(Debug, Clone)]
pub struct Backbone {
    wpe: Embedding,
    blocks: Vec<Block>,
    ln_f: LayerNorm,
    layout: TokenLayout,
    bias: Tensor,
    /// Per token: its timestep, or `None` for a query (no timestep embedding).
    input_steps: Vec<Option<u32>>,
}

impl Backbone {
    /// Sized by `cfg`; the mask follows [`TokenLayout::new`].
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let layout = TokenLayout::new(cfg);
        let n = layout.len();
        let bias = mask_bias(&attention_mask(&layout), n, vb.device())?;
        let blocks = (0..cfg.layers)
            .map(|i| Block::new(cfg.d_model, cfg.heads, cfg.mlp, vb.pp(format!("h.{i}"))))
            .collect::<Result<_>>()?;
        let input_steps = (0..n)
            .map(|i| {
                let (t, kind) = layout.token(i);
                kind.is_input().then_some(t as u32)
            })
            .collect();
        Ok(Self {
            wpe: embedding(cfg.history, cfg.d_model, vb.pp("wpe"))?,
            blocks,
            ln_f: LayerNorm::new(cfg.d_model, vb.pp("ln_f"))?,
            layout,
            bias,
            input_steps,
        })
    }

    /// The token layout the backbone expects.
    pub fn layout(&self) -> &TokenLayout {
        &self.layout
    }

    /// `tokens`: `[b, n, d]` in layout order; returns the final hidden states.
    pub fn forward(&self, tokens: &Tensor) -> Result<Tensor> {
        let (_, n, _) = tokens.dims3()?;
        if n != self.layout.len() {
            candle_core::bail!(
                "backbone: {n} tokens given, the layout has {}",
                self.layout.len()
            );
        }
        self.run(tokens, &self.input_steps, &self.bias)
    }

    /// The inference subset: every input token, then the last step's flow and
    /// action queries — the only tokens the last action query depends on (see
    /// [`crate::attention_mask`]: no input attends to a query, and the action query
    /// attends to no other query but its step's flow queries). Layout indices, in order.
    pub fn action_subset(&self) -> Vec<usize> {
        let last = self.layout.steps.saturating_sub(1);
        (0..self.layout.len())
            .filter(|&i| {
                let (t, kind) = self.layout.token(i);
                kind.is_input()
                    || (t == last
                        && matches!(
                            kind,
                            crate::TokenKind::FlowQuery | crate::TokenKind::ActionQuery
                        ))
            })
            .collect()
    }

    /// The attention bias and timesteps of a subset of the layout (from [`Self::action_subset`]).
    pub fn subset_bias(&self, keep: &[usize]) -> Result<(Tensor, Vec<Option<u32>>)> {
        let idx = Tensor::from_vec(
            keep.iter().map(|&i| i as u32).collect::<Vec<_>>(),
            keep.len(),
            self.bias.device(),
        )?;
        let bias = self.bias.index_select(&idx, 0)?.index_select(&idx, 1)?;
        Ok((bias, keep.iter().map(|&i| self.input_steps[i]).collect()))
    }

    /// Tokens of a subset, with its bias and timesteps from [`Self::subset_bias`].
    pub fn forward_subset(
        &self,
        tokens: &Tensor,
        bias: &Tensor,
        steps: &[Option<u32>],
    ) -> Result<Tensor> {
        if tokens.dim(1)? != steps.len() {
            candle_core::bail!(
                "backbone: {} tokens given, the subset has {}",
                tokens.dim(1)?,
                steps.len()
            );
        }
        self.run(tokens, steps, bias)
    }

    fn run(&self, tokens: &Tensor, input_steps: &[Option<u32>], bias: &Tensor) -> Result<Tensor> {
        let (_, n, d) = tokens.dims3()?;
        // Timestep embedding on input tokens only: queries get zeros.
        let device = tokens.device();
        let steps: Vec<u32> = input_steps.iter().map(|s| s.unwrap_or(0)).collect();
        let on: Vec<f32> = input_steps
            .iter()
            .map(|s| if s.is_some() { 1.0 } else { 0.0 })
            .collect();
        let pos = self.wpe.forward(&Tensor::from_vec(steps, n, device)?)?;
        let pos = pos
            .broadcast_mul(&Tensor::from_vec(on, (n, 1), device)?)?
            .reshape((1, n, d))?;
        let mut xs = tokens.broadcast_add(&pos)?;
        for block in &self.blocks {
            xs = block.forward(&xs, Some(bias))?;
        }
        self.ln_f.forward(&xs)
    }
}
