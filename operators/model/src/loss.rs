//! The paper's losses: L = β·L_depth + γ·L_future + δ·L_flow + L_act, with
//! L_act = SmoothL1(arm) + α·BCE(gripper) + kl·KL (CVAE), and MSE on pixel-wise
//! (per-patch, MAE-style) normalised image and depth targets.

use candle_core::{D, Result, Tensor};

use crate::{LossWeights, Variant};

/// Smooth L1 (Huber with δ = 1), mean over all elements.
pub fn smooth_l1(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    let diff = (pred - target)?.abs()?;
    // 0.5·d² where d < 1, d − 0.5 elsewhere.
    let small = diff.lt(1.0)?;
    let quadratic = (diff.sqr()? * 0.5)?;
    let linear = (&diff - 0.5)?;
    small.where_cond(&quadratic, &linear)?.mean_all()
}

/// Binary cross-entropy on logits (numerically stable), mean; targets in {0, 1}.
pub fn bce_with_logits(logits: &Tensor, target: &Tensor) -> Result<Tensor> {
    // max(x, 0) − x·y + log(1 + exp(−|x|))
    let relu = logits.relu()?;
    let log_term = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    ((relu - (logits * target)?)? + log_term)?.mean_all()
}

/// Mean squared error, mean over all elements.
pub fn mse(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    (pred - target)?.sqr()?.mean_all()
}

/// KL(q(z|x) ‖ N(0, I)) of a diagonal Gaussian, mean over the batch.
pub fn kl_standard_normal(mu: &Tensor, logvar: &Tensor) -> Result<Tensor> {
    // −½ Σ (1 + logσ² − μ² − σ²)
    let term = ((logvar + 1.0)? - mu.sqr()? - logvar.exp()?)?;
    (term.sum(D::Minus1)? * -0.5)?.mean_all()
}

/// MAE's pixel-wise normalisation of targets: each patch's values (last dim)
/// normalised to zero mean and unit variance, `[.., patches, values]`.
pub fn normalize_patches(target: &Tensor) -> Result<Tensor> {
    let mean = target.mean_keepdim(D::Minus1)?;
    let centred = target.broadcast_sub(&mean)?;
    let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
    centred.broadcast_div(&(var + 1e-6)?.sqrt()?)
}

/// The loss terms of one batch (each `None` when the variant lacks the head).
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// Current depth MSE (normalised targets).
    pub depth: Option<Tensor>,
    /// Future RGB-D MSE (normalised targets).
    pub future: Option<Tensor>,
    /// 3-D flow MSE.
    pub flow: Option<Tensor>,
    /// SmoothL1 on the arm actions.
    pub arm: Tensor,
    /// BCE on the gripper.
    pub gripper: Tensor,
    /// CVAE KL.
    pub kl: Tensor,
}

/// The weighted total. A term the variant does not train must be absent: a
/// present one would be a head the ablation claims to remove.
pub fn total(terms: &LossTerms, w: &LossWeights, variant: Variant) -> Result<Tensor> {
    let expect = |present: bool, has: bool, name: &str| -> Result<()> {
        if present != has {
            candle_core::bail!(
                "loss: `{name}` is {} but variant {variant:?} {} it",
                if present { "present" } else { "missing" },
                if has { "trains" } else { "drops" }
            );
        }
        Ok(())
    };
    expect(terms.depth.is_some(), variant.has_current_depth(), "depth")?;
    expect(terms.future.is_some(), variant.has_future(), "future")?;
    expect(terms.flow.is_some(), variant.has_flow(), "flow")?;
    let mut loss = ((&terms.arm + (&terms.gripper * w.alpha)?)? + (&terms.kl * w.kl)?)?;
    for (term, weight) in [
        (&terms.depth, w.beta),
        (&terms.future, w.gamma),
        (&terms.flow, w.delta),
    ] {
        if let Some(t) = term {
            loss = (loss + (t * weight)?)?;
        }
    }
    Ok(loss)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn t(v: &[f32]) -> Tensor {
        Tensor::new(v, &Device::Cpu).unwrap()
    }

    fn scalar(x: &Tensor) -> f32 {
        x.to_scalar::<f32>().unwrap()
    }

    #[test]
    fn elementary_losses_match_hand_computed_values() {
        // |d| = 0.5 → 0.125; |d| = 2 → 1.5.
        assert!(
            (scalar(&smooth_l1(&t(&[0.5, 2.0]), &t(&[0.0, 0.0])).unwrap()) - 0.8125).abs() < 1e-6
        );
        // BCE(logit 0) = ln 2; BCE(logit 2, y 1) = ln(1 + e^-2).
        let b = scalar(&bce_with_logits(&t(&[0.0, 2.0]), &t(&[1.0, 1.0])).unwrap());
        assert!((b - (2f32.ln() + (1.0 + (-2f32).exp()).ln()) / 2.0).abs() < 1e-6);
        assert!((scalar(&mse(&t(&[1.0, 3.0]), &t(&[0.0, 0.0])).unwrap()) - 5.0).abs() < 1e-6);
        // KL of N(0, 1) is 0; of N(1, 1) is ½ per dimension.
        let zeros = Tensor::zeros((1, 4), candle_core::DType::F32, &Device::Cpu).unwrap();
        assert!(scalar(&kl_standard_normal(&zeros, &zeros).unwrap()).abs() < 1e-6);
        assert!(
            (scalar(&kl_standard_normal(&(&zeros + 1.0).unwrap(), &zeros).unwrap()) - 2.0).abs()
                < 1e-6
        );
        // Normalised patches have zero mean and unit variance.
        let n =
            normalize_patches(&Tensor::new(&[[1f32, 2., 3., 4.]], &Device::Cpu).unwrap()).unwrap();
        let v = n.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!(v.iter().sum::<f32>().abs() < 1e-5);
        assert!((v.iter().map(|x| x * x).sum::<f32>() / 4.0 - 1.0).abs() < 1e-4);
    }

    #[test]
    fn the_total_uses_the_papers_weights_and_each_variants_terms() {
        let w = LossWeights::default();
        let one = t(&[1.0]).squeeze(0).unwrap();
        let terms = |d: bool, f: bool, fl: bool| LossTerms {
            depth: d.then(|| one.clone()),
            future: f.then(|| one.clone()),
            flow: fl.then(|| one.clone()),
            arm: one.clone(),
            gripper: one.clone(),
            kl: one.clone(),
        };
        // 1 + 0.01 + 1 (KL) + 0.05 + 0.1 + 0.1
        assert!(
            (scalar(&total(&terms(true, true, true), &w, Variant::ThreeD).unwrap()) - 2.26).abs()
                < 1e-6
        );
        assert!(
            (scalar(&total(&terms(false, false, false), &w, Variant::None).unwrap()) - 2.01).abs()
                < 1e-6
        );
        assert!(
            (scalar(&total(&terms(false, true, true), &w, Variant::TwoD).unwrap()) - 2.21).abs()
                < 1e-6
        );
        let err = total(&terms(true, true, true), &w, Variant::NoFlow)
            .unwrap_err()
            .to_string();
        assert!(err.contains("flow") && err.contains("NoFlow"), "{err}");
    }
}
