//! AdamW (decoupled weight decay) whose moment estimates can be saved and read
//! back, so a resumed run continues exactly where it stopped. candle-nn's AdamW
//! keeps its moments private, which would restart them at zero on resume.

use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

/// AdamW settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamWConfig {
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.01,
        }
    }
}

/// The optimiser over named variables.
pub struct AdamW {
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    /// Steps taken.
    pub step: usize,
    cfg: AdamWConfig,
}

impl AdamW {
    /// Over `vars` (sorted by name, so a saved state lines up on reload).
    pub fn new(mut vars: Vec<(String, Var)>, cfg: AdamWConfig) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let m = vars
            .iter()
            .map(|(_, v)| v.as_tensor().zeros_like())
            .collect::<Result<Vec<_>>>()?;
        let v = m.clone();
        Ok(Self {
            vars,
            m,
            v,
            step: 0,
            cfg,
        })
    }

    /// The variables.
    pub fn vars(&self) -> Vec<Var> {
        self.vars.iter().map(|(_, v)| v.clone()).collect()
    }

    /// One update at learning rate `lr`. Variables without a gradient are left alone.
    pub fn step(&mut self, grads: &GradStore, lr: f64) -> Result<()> {
        self.step += 1;
        let c = self.cfg;
        let bc1 = 1.0 - c.beta1.powi(self.step as i32);
        let bc2 = 1.0 - c.beta2.powi(self.step as i32);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let m = ((&self.m[i] * c.beta1)? + (g * (1.0 - c.beta1))?)?;
            let v = ((&self.v[i] * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
            let update = ((&m / bc1)? / ((&v / bc2)?.sqrt()? + c.eps)?)?;
            let decayed = (var.as_tensor() * (1.0 - lr * c.weight_decay))?;
            var.set(&(decayed - (update * lr)?)?)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(())
    }

    /// Save the moments and the step count (`<name>.m`, `<name>.v`, `step`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map = std::collections::HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            map.insert(format!("{name}.m"), self.m[i].clone());
            map.insert(format!("{name}.v"), self.v[i].clone());
        }
        let dev = self
            .m
            .first()
            .map(|t| t.device().clone())
            .unwrap_or(candle_core::Device::Cpu);
        map.insert("step".into(), Tensor::new(&[self.step as u32], &dev)?);
        candle_core::safetensors::save(&map, path)
    }

    /// Read moments saved by [`save`](Self::save); every variable must be there.
    pub fn load(&mut self, path: &Path) -> Result<()> {
        let dev = self
            .m
            .first()
            .map(|t| t.device().clone())
            .unwrap_or(candle_core::Device::Cpu);
        let map = candle_core::safetensors::load(path, &dev)?;
        let get = |key: &str, like: &Tensor| -> Result<Tensor> {
            let t = map.get(key).ok_or_else(|| {
                candle_core::Error::Msg(format!("{}: no `{key}`", path.display()))
            })?;
            if t.dims() != like.dims() {
                candle_core::bail!(
                    "{}: `{key}` has shape {:?}, the model needs {:?}",
                    path.display(),
                    t.dims(),
                    like.dims()
                );
            }
            Ok(t.clone())
        };
        for i in 0..self.vars.len() {
            let name = self.vars[i].0.clone();
            self.m[i] = get(&format!("{name}.m"), &self.m[i])?;
            self.v[i] = get(&format!("{name}.v"), &self.v[i])?;
        }
        let step = map
            .get("step")
            .ok_or_else(|| candle_core::Error::Msg(format!("{}: no `step`", path.display())))?;
        self.step = step.to_vec1::<u32>()?[0] as usize;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};

    #[test]
    fn adamw_minimises_a_quadratic_and_resumes_identically() {
        let dev = Device::Cpu;
        let make = || Var::from_tensor(&Tensor::new(&[3f32, -2.0], &dev).unwrap()).unwrap();
        let loss = |x: &Var| x.as_tensor().sqr().unwrap().sum_all().unwrap();
        let cfg = AdamWConfig {
            weight_decay: 0.0,
            ..Default::default()
        };
        let x = make();
        let mut opt = AdamW::new(vec![("x".into(), x.clone())], cfg).unwrap();
        for _ in 0..5 {
            opt.step(&loss(&x).backward().unwrap(), 0.1).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("opt.safetensors");
        opt.save(&path).unwrap();
        // A second optimiser resumed from the saved state takes the same next step.
        let y = Var::from_tensor(&x.as_tensor().copy().unwrap()).unwrap();
        let mut resumed = AdamW::new(vec![("x".into(), y.clone())], cfg).unwrap();
        resumed.load(&path).unwrap();
        assert_eq!(resumed.step, 5);
        opt.step(&loss(&x).backward().unwrap(), 0.1).unwrap();
        resumed.step(&loss(&y).backward().unwrap(), 0.1).unwrap();
        let (a, b) = (
            x.as_tensor().to_vec1::<f32>().unwrap(),
            y.as_tensor().to_vec1::<f32>().unwrap(),
        );
        assert_eq!(a, b);
        for _ in 0..200 {
            opt.step(&loss(&x).backward().unwrap(), 0.1).unwrap();
        }
        let end = loss(&x)
            .to_dtype(DType::F32)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(end < 1e-2, "{end}");
    }
}
