//! [`TokenLayout`]: which token sits where in the backbone's sequence.

use crate::Config;

/// What a backbone token is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenKind {
    /// The instruction embedding.
    Lang,
    /// An image token (CLS or resampled) of a view (0: main, 1: wrist).
    Vision {
        /// View index.
        view: usize,
    },
    /// The proprioception embedding.
    Proprio,
    /// One of the l flow query vectors.
    FlowQuery,
    /// A future RGB-D query vector of a view.
    FutureQuery {
        /// View index.
        view: usize,
    },
    /// The action query.
    ActionQuery,
}

impl TokenKind {
    /// Language, vision and proprioception: the inputs.
    pub fn is_input(self) -> bool {
        matches!(self, Self::Lang | Self::Vision { .. } | Self::Proprio)
    }
}

/// The sequence of one window: `steps` copies of one timestep's tokens, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TokenLayout {
    /// Tokens of one timestep.
    pub per_step: Vec<TokenKind>,
    /// T.
    pub steps: usize,
}

impl TokenLayout {
    /// The layout a config implies: per timestep language, each view's 1 + r
    /// image tokens, proprio; then the flow queries, each view's 1 + r future
    /// queries and the action query. Pretraining drops proprio, the action query
    /// and the wrist view; variants drop the queries of heads they lack.
    pub fn new(cfg: &Config) -> Self {
        let views = cfg.active_views();
        let per_view = cfg.tokens_per_view();
        let mut per_step = vec![TokenKind::Lang];
        for view in 0..views {
            per_step.extend(std::iter::repeat_n(TokenKind::Vision { view }, per_view));
        }
        if !cfg.pretraining {
            per_step.push(TokenKind::Proprio);
        }
        if cfg.variant.has_flow() {
            per_step.extend(std::iter::repeat_n(TokenKind::FlowQuery, cfg.flow_queries));
        }
        if cfg.variant.has_future() {
            for view in 0..views {
                per_step.extend(std::iter::repeat_n(
                    TokenKind::FutureQuery { view },
                    per_view,
                ));
            }
        }
        if !cfg.pretraining {
            per_step.push(TokenKind::ActionQuery);
        }
        Self {
            per_step,
            steps: cfg.history,
        }
    }

    /// Total tokens.
    pub fn len(&self) -> usize {
        self.per_step.len() * self.steps
    }

    /// Whether the sequence is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (timestep, kind) of token `i`.
    pub fn token(&self, i: usize) -> (usize, TokenKind) {
        let n = self.per_step.len();
        (i / n, self.per_step[i % n])
    }

    /// Indices of the tokens of `kind` at timestep `step`.
    pub fn indices(&self, step: usize, kind: TokenKind) -> impl Iterator<Item = usize> + '_ {
        let n = self.per_step.len();
        self.per_step
            .iter()
            .enumerate()
            .filter(move |(_, k)| **k == kind)
            .map(move |(i, _)| step * n + i)
    }
}
