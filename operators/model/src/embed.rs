//! Input embeddings and learned queries of the backbone (paper, Method §A).

use candle_core::{D, Module, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder, linear};

use crate::Config;

/// Language: the frozen encoder's sentence embedding, L2-normalised, linear to d.
#[derive(Debug, Clone)]
pub struct LanguageProjection {
    proj: Linear,
}

impl LanguageProjection {
    /// `lang_dim` → d.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            proj: linear(cfg.language.width(), cfg.d_model, vb.pp("proj"))?,
        })
    }

    /// `[b, lang_dim]` → `[b, d]`.
    pub fn forward(&self, sentence: &Tensor) -> Result<Tensor> {
        let norm = sentence.sqr()?.sum_keepdim(D::Minus1)?.sqrt()?;
        self.proj.forward(&sentence.broadcast_div(&(norm + 1e-6)?)?)
    }
}

/// Proprioception: arm pose through one linear layer, the binary gripper through
/// another (as a 2-way one-hot), summed and mixed by a third.
#[derive(Debug, Clone)]
pub struct ProprioEmbedding {
    arm: Linear,
    gripper: Linear,
    mix: Linear,
    arm_dims: usize,
}

impl ProprioEmbedding {
    /// `arm_dims` + gripper → d.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            arm: linear(cfg.arm_dims, cfg.d_model, vb.pp("arm"))?,
            gripper: linear(2, cfg.d_model, vb.pp("gripper"))?,
            mix: linear(cfg.d_model, cfg.d_model, vb.pp("mix"))?,
            arm_dims: cfg.arm_dims,
        })
    }

    /// `[b, arm_dims + 1]` (gripper last, open > 0.5) → `[b, d]`.
    pub fn forward(&self, proprio: &Tensor) -> Result<Tensor> {
        let arm = proprio.narrow(D::Minus1, 0, self.arm_dims)?;
        let open = proprio
            .narrow(D::Minus1, self.arm_dims, 1)?
            .gt(0.5)?
            .to_dtype(proprio.dtype())?;
        let one_hot = Tensor::cat(&[&(1.0 - &open)?, &open], D::Minus1)?;
        let summed = (self.arm.forward(&arm)? + self.gripper.forward(&one_hot)?)?;
        self.mix.forward(&crate::kernels::gelu(&summed)?)
    }
}

/// The learned queries: l flow vectors (plus the embedded start coordinates),
/// 1 + r future vectors per view, one action vector.
#[derive(Debug, Clone)]
pub struct Queries {
    flow: Option<Tensor>,
    start_coords: Option<Linear>,
    future: Option<Tensor>,
    action: Option<Tensor>,
    image_size: f64,
}

impl Queries {
    /// Only the queries of the heads the config keeps.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let init = Init::Randn {
            mean: 0.0,
            stdev: 0.02,
        };
        let d = cfg.d_model;
        let flow = cfg
            .variant
            .has_flow()
            .then(|| vb.get_with_hints((cfg.flow_queries, d), "flow", init))
            .transpose()?;
        let start_coords = cfg
            .variant
            .has_flow()
            .then(|| linear(2, d, vb.pp("start_coords")))
            .transpose()?;
        let future = cfg
            .variant
            .has_future()
            .then(|| {
                vb.get_with_hints(
                    (cfg.active_views() * cfg.tokens_per_view(), d),
                    "future",
                    init,
                )
            })
            .transpose()?;
        let action = (!cfg.pretraining)
            .then(|| vb.get_with_hints((1, d), "action", init))
            .transpose()?;
        Ok(Self {
            flow,
            start_coords,
            future,
            action,
            image_size: cfg.image_size as f64,
        })
    }

    /// Flow queries `[b, l, d]` for start pixels `[b, p, 2]` (u, v in pixels): the
    /// coordinates are scaled to [0, 1], embedded per point, averaged over the
    /// points and added to every flow vector.
    pub fn flow(&self, start_px: &Tensor) -> Result<Option<Tensor>> {
        let (Some(flow), Some(embed)) = (&self.flow, &self.start_coords) else {
            return Ok(None);
        };
        let (b, _, _) = start_px.dims3()?;
        let (l, d) = flow.dims2()?;
        let coords = embed
            .forward(&(start_px / self.image_size)?)?
            .mean(1)?
            .unsqueeze(1)?;
        Ok(Some(
            flow.unsqueeze(0)?
                .broadcast_as((b, l, d))?
                .broadcast_add(&coords)?,
        ))
    }

    /// Future queries `[b, views·(1+r), d]`.
    pub fn future(&self, batch: usize) -> Result<Option<Tensor>> {
        self.future.as_ref().map(|f| expand(f, batch)).transpose()
    }

    /// The action query `[b, 1, d]`.
    pub fn action(&self, batch: usize) -> Result<Option<Tensor>> {
        self.action.as_ref().map(|a| expand(a, batch)).transpose()
    }
}

fn expand(t: &Tensor, batch: usize) -> Result<Tensor> {
    let (n, d) = t.dims2()?;
    t.unsqueeze(0)?.broadcast_as((batch, n, d))?.contiguous()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Variant;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    #[test]
    fn embeddings_have_the_configured_shapes_and_queries_follow_the_variant() {
        let cfg = Config::small();
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let dev = Device::Cpu;
        let lang = LanguageProjection::new(&cfg, vb.pp("lang")).unwrap();
        let s = Tensor::randn(0f32, 1.0, (3, cfg.language.width()), &dev).unwrap();
        assert_eq!(lang.forward(&s).unwrap().dims(), &[3, cfg.d_model]);
        // Scaling the sentence embedding changes nothing: it is L2-normalised.
        let a = lang.forward(&s).unwrap();
        let b = lang.forward(&(&s * 7.0).unwrap()).unwrap();
        crate::testing::assert_close("scaled sentence", &a, &b, 1e-5);
        let prop = ProprioEmbedding::new(&cfg, vb.pp("proprio")).unwrap();
        let p = Tensor::new(&[[0.1f32, 0.2, 0.3, 1.0], [0.1, 0.2, 0.3, 0.0]], &dev).unwrap();
        let e = prop.forward(&p).unwrap();
        assert_eq!(e.dims(), &[2, cfg.d_model]);
        let gap: f32 = (e.get(0).unwrap() - e.get(1).unwrap())
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar()
            .unwrap();
        assert!(gap > 0.0, "the gripper state does not reach the embedding");
        let q = Queries::new(&cfg, vb.pp("queries")).unwrap();
        let start = Tensor::rand(0f32, 96.0, (3, 10, 2), &dev).unwrap();
        assert_eq!(
            q.flow(&start).unwrap().unwrap().dims(),
            &[3, cfg.flow_queries, cfg.d_model]
        );
        assert_eq!(
            q.future(3).unwrap().unwrap().dims(),
            &[3, 2 * cfg.tokens_per_view(), cfg.d_model]
        );
        assert_eq!(q.action(3).unwrap().unwrap().dims(), &[3, 1, cfg.d_model]);
        let mut none = cfg.clone();
        none.variant = Variant::None;
        none.pretraining = true;
        let q = Queries::new(
            &none,
            VarBuilder::from_varmap(&VarMap::new(), DType::F32, &dev),
        )
        .unwrap();
        assert!(
            q.flow(&start).unwrap().is_none()
                && q.future(1).unwrap().is_none()
                && q.action(1).unwrap().is_none()
        );
    }
}
