//! [`Variant`]: which self-supervised heads train (the paper's ablations).

use serde::{Deserialize, Serialize};

/// Which self-supervised heads the model trains (the paper's ablations).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Current depth, future RGB-D and 3-D flow (the method).
    #[serde(rename = "3d")]
    ThreeD,
    /// 2-D foresight: future RGB and 2-D flow, no depth anywhere.
    #[serde(rename = "2d")]
    TwoD,
    /// Without the current-depth head.
    NoDepth,
    /// Without the future RGB-D head (no future queries).
    NoFuture,
    /// Without the 3-D flow head (no flow queries).
    NoFlow,
    /// Action only (the GR-MG backbone).
    None,
}

impl Variant {
    /// Whether the flow queries and flow head exist.
    pub fn has_flow(self) -> bool {
        !matches!(self, Self::NoFlow | Self::None)
    }
    /// Whether flow has a depth coordinate (3 values per point) or only pixels (2).
    pub fn flow_coords(self) -> usize {
        if self == Self::TwoD { 2 } else { 3 }
    }
    /// Whether the future queries and future head exist.
    pub fn has_future(self) -> bool {
        !matches!(self, Self::NoFuture | Self::None)
    }
    /// Whether the future head predicts depth besides RGB.
    pub fn future_has_depth(self) -> bool {
        self.has_future() && self != Self::TwoD
    }
    /// Whether the current-depth head exists.
    pub fn has_current_depth(self) -> bool {
        matches!(self, Self::ThreeD | Self::NoFuture | Self::NoFlow)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_keep_the_heads_of_the_ablation_table() {
        use Variant::*;
        let heads = |v: Variant| {
            (
                v.has_current_depth(),
                v.has_future(),
                v.future_has_depth(),
                v.has_flow(),
                v.flow_coords(),
            )
        };
        assert_eq!(heads(ThreeD), (true, true, true, true, 3));
        assert_eq!(heads(TwoD), (false, true, false, true, 2));
        assert_eq!(heads(NoDepth), (false, true, true, true, 3));
        assert_eq!(heads(NoFuture), (true, false, false, true, 3));
        assert_eq!(heads(NoFlow), (true, true, true, false, 3));
        assert_eq!(heads(None), (false, false, false, false, 3));
        let v: Variant = serde_yaml::from_str("3d").unwrap();
        assert_eq!(v, ThreeD);
        let v: Variant = serde_yaml::from_str("no-future").unwrap();
        assert_eq!(v, NoFuture);
    }
}
