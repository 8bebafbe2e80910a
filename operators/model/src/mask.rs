//! The backbone's attention mask, exactly as the paper states it.
//!
//! Row = the attending token at timestep t, column = the token it may attend to
//! (✓ at any timestep ≤ t, "t" only at the same timestep t, "self" itself only):
//!
//! | attends → to            | Lang | Vision | Proprio | FlowQuery | FutureQuery (same view) | ActionQuery |
//! |-------------------------|------|--------|---------|-----------|-------------------------|-------------|
//! | Lang, Vision, Proprio   | ✓    | ✓      | ✓       |           |                         |             |
//! | FlowQuery               | ✓    | ✓      |         | t         |                         |             |
//! | FutureQuery             | ✓    | ✓      |         |           | t                       |             |
//! | ActionQuery             | ✓    | ✓      | ✓       | t         |                         | self        |
//!
//! The paper: "all language, vision, proprioception tokens attend to their
//! historical counterparts" (read here, as in GR-1/GR-MG, as every input token of
//! the same or an earlier timestep); "all queries attend to current and historical
//! language, vision tokens"; "action query additionally attends to current and
//! historical proprioception tokens as well as 3D flow query". A query group
//! attends within itself at its own timestep (its vectors are one query); no input
//! ever attends to a query, so queries do not leak into the inputs' history, and
//! dropping a head's queries (inference, ablations) leaves every other token's
//! attention unchanged.

use crate::{TokenKind, TokenLayout};

/// Whether a token of `from` at timestep `tf` may attend to `to` at `tt`.
fn allowed(from: TokenKind, tf: usize, to: TokenKind, tt: usize) -> bool {
    use TokenKind::*;
    let past = tt <= tf;
    let now = tt == tf;
    match (from, to) {
        (f, t) if f.is_input() => t.is_input() && past,
        (_, Lang | Vision { .. }) => past,
        (FlowQuery, FlowQuery) => now,
        (FutureQuery { view: a }, FutureQuery { view: b }) => now && a == b,
        (ActionQuery, Proprio) => past,
        (ActionQuery, FlowQuery) => now,
        (ActionQuery, ActionQuery) => now,
        _ => false,
    }
}

/// The `len × len` mask of a layout, row-major: `mask[i * len + j]` is whether
/// token `i` may attend to token `j`.
pub fn attention_mask(layout: &TokenLayout) -> Vec<bool> {
    let n = layout.len();
    let mut mask = Vec::with_capacity(n * n);
    for i in 0..n {
        let (tf, from) = layout.token(i);
        for j in 0..n {
            let (tt, to) = layout.token(j);
            mask.push(allowed(from, tf, to, tt));
        }
    }
    mask
}
