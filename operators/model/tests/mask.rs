//! The attention mask against the table of its doc comment, written out by hand.

use foresight_model::*;

/// Two timesteps, one view with no resampled tokens (1 image token), one flow
/// query: per step [Lang, Vision, Proprio, Flow, Future, Action].
fn tiny(variant: Variant, pretraining: bool) -> Config {
    let mut c = Config::small();
    c.history = 2;
    c.views = 1;
    c.resampler.latents = 0;
    c.flow_queries = 1;
    c.variant = variant;
    c.pretraining = pretraining;
    c
}

fn render(layout: &TokenLayout) -> Vec<String> {
    let n = layout.len();
    let m = attention_mask(layout);
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if m[i * n + j] { '1' } else { '.' })
                .collect()
        })
        .collect()
}

#[test]
fn the_mask_is_the_papers_table() {
    let layout = TokenLayout::new(&tiny(Variant::ThreeD, false));
    use TokenKind::*;
    assert_eq!(
        layout.per_step,
        vec![
            Lang,
            Vision { view: 0 },
            Proprio,
            FlowQuery,
            FutureQuery { view: 0 },
            ActionQuery
        ]
    );
    //              t=0: L V P F U A   t=1: L V P F U A
    let expected = [
        "111.........", // t0 Lang
        "111.........", // t0 Vision
        "111.........", // t0 Proprio
        "11.1........", // t0 FlowQuery
        "11..1.......", // t0 FutureQuery
        "1111.1......", // t0 ActionQuery
        "111...111...", // t1 Lang
        "111...111...", // t1 Vision
        "111...111...", // t1 Proprio
        "11....11.1..", // t1 FlowQuery
        "11....11..1.", // t1 FutureQuery
        "111...1111.1", // t1 ActionQuery
    ];
    assert_eq!(render(&layout), expected);
}

#[test]
fn dropping_queries_leaves_every_other_tokens_attention_unchanged() {
    let full = TokenLayout::new(&tiny(Variant::ThreeD, false));
    let m_full = attention_mask(&full);
    for variant in [Variant::NoFlow, Variant::NoFuture, Variant::None] {
        let small = TokenLayout::new(&tiny(variant, false));
        let m = attention_mask(&small);
        // Map each token of the smaller layout to its twin in the full one.
        let twin: Vec<usize> = (0..small.len())
            .map(|i| {
                let (t, kind) = small.token(i);
                full.indices(t, kind)
                    .next()
                    .expect("kind exists in the full layout")
            })
            .collect();
        for i in 0..small.len() {
            for j in 0..small.len() {
                assert_eq!(
                    m[i * small.len() + j],
                    m_full[twin[i] * full.len() + twin[j]],
                    "{variant:?}: {:?} -> {:?}",
                    small.token(i),
                    small.token(j)
                );
            }
        }
    }
}

#[test]
fn pretraining_has_no_proprio_action_or_wrist_view() {
    let mut c = tiny(Variant::ThreeD, true);
    c.views = 2;
    let layout = TokenLayout::new(&c);
    assert!(!layout.per_step.iter().any(|k| matches!(
        k,
        TokenKind::Proprio | TokenKind::ActionQuery | TokenKind::Vision { view: 1 }
    )));
    let paper = TokenLayout::new(&Config::paper());
    // 1 lang + 2×10 image + 1 proprio + 9 flow + 2×10 future + 1 action, 10 steps.
    assert_eq!(paper.per_step.len(), 52);
    assert_eq!(paper.len(), 520);
}
