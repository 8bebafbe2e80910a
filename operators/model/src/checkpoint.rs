//! Checkpoints as a folder (LeRobot's split): `model.safetensors` (weights, named
//! as the modules name them), `config.yaml` (the [`Config`]) and
//! `normalization.json` ([`NormStats`], the statistics the processor applies).
//! Loading checks every tensor: a missing, extra or wrongly shaped one is an error
//! that names it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use serde::{Deserialize, Serialize};

use crate::{Config, Policy};

/// Per-dimension mean and standard deviation of proprio and actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormStats {
    /// Proprio mean (arm dims, then gripper).
    pub proprio_mean: Vec<f32>,
    /// Proprio standard deviation.
    pub proprio_std: Vec<f32>,
    /// Action mean (arm dims, then gripper).
    pub action_mean: Vec<f32>,
    /// Action standard deviation.
    pub action_std: Vec<f32>,
}

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The config or statistics file does not parse.
    #[error("{path}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The model needs a tensor the file lacks.
    #[error("{path}: no tensor `{name}`; the checkpoint was written for another config")]
    Missing {
        /// The weights file.
        path: PathBuf,
        /// The tensor.
        name: String,
    },
    /// A tensor has another shape than the config implies.
    #[error("{path}: tensor `{name}` has shape {found:?}, the config needs {expected:?}")]
    WrongShape {
        /// The weights file.
        path: PathBuf,
        /// The tensor.
        name: String,
        /// Shape the model has.
        expected: Vec<usize>,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// The file holds a tensor the model does not have.
    #[error(
        "{path}: tensor `{name}` is not part of this model; the checkpoint was written for another config"
    )]
    Unexpected {
        /// The weights file.
        path: PathBuf,
        /// The tensor.
        name: String,
    },
    /// candle failed.
    #[error("{0}")]
    Candle(#[from] candle_core::Error),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Write weights, config and statistics into `dir` (created).
pub fn save(
    dir: &Path,
    cfg: &Config,
    varmap: &VarMap,
    stats: &NormStats,
) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    varmap.save(dir.join("model.safetensors"))?;
    let yaml = serde_yaml::to_string(cfg).map_err(|e| CheckpointError::Parse {
        path: dir.join("config.yaml"),
        reason: e.to_string(),
    })?;
    std::fs::write(dir.join("config.yaml"), yaml).map_err(io(&dir.join("config.yaml")))?;
    let json = serde_json::to_string_pretty(stats).map_err(|e| CheckpointError::Parse {
        path: dir.join("normalization.json"),
        reason: e.to_string(),
    })?;
    std::fs::write(dir.join("normalization.json"), json)
        .map_err(io(&dir.join("normalization.json")))
}

/// A loaded checkpoint.
pub struct Checkpoint {
    /// Its config.
    pub config: Config,
    /// Its weights (trainable: resume from here).
    pub varmap: VarMap,
    /// The model on a frozen copy of those weights (no gradient tracked, so it
    /// runs the inference kernels, see [`frozen`]): for inference only.
    pub policy: Policy,
    /// Its normalisation statistics.
    pub stats: NormStats,
}

/// Read a checkpoint folder written by [`save`].
pub fn load(dir: &Path, device: &Device) -> Result<Checkpoint, CheckpointError> {
    let cfg_path = dir.join("config.yaml");
    let text = std::fs::read_to_string(&cfg_path).map_err(io(&cfg_path))?;
    let config = Config::from_yaml(&text).map_err(|e| CheckpointError::Parse {
        path: cfg_path.clone(),
        reason: e.to_string(),
    })?;
    let stats_path = dir.join("normalization.json");
    let text = std::fs::read_to_string(&stats_path).map_err(io(&stats_path))?;
    let stats: NormStats = serde_json::from_str(&text).map_err(|e| CheckpointError::Parse {
        path: stats_path.clone(),
        reason: e.to_string(),
    })?;
    let varmap = VarMap::new();
    Policy::new(
        &config,
        VarBuilder::from_varmap(&varmap, DType::F32, device),
    )?;
    load_weights(&dir.join("model.safetensors"), &varmap, device)?;
    let policy = Policy::new(&config, frozen(&varmap, device))?;
    Ok(Checkpoint {
        config,
        varmap,
        policy,
        stats,
    })
}

/// The weights of `varmap` as plain tensors that no gradient is tracked through
/// (they share the variables' storage). A model built on them is for inference,
/// and takes the inference kernels ([`crate::kernels`]).
pub fn frozen(varmap: &VarMap, device: &Device) -> VarBuilder<'static> {
    let data = varmap.data().lock().unwrap_or_else(|e| e.into_inner());
    let tensors: HashMap<String, Tensor> = data
        .iter()
        .map(|(name, var)| (name.clone(), var.as_tensor().detach()))
        .collect();
    VarBuilder::from_tensors(tensors, DType::F32, device)
}

/// Set every variable of `varmap` from `path`, checking names and shapes.
pub fn load_weights(path: &Path, varmap: &VarMap, device: &Device) -> Result<(), CheckpointError> {
    if !path.exists() {
        return Err(CheckpointError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        });
    }
    let mut file: HashMap<String, Tensor> = candle_core::safetensors::load(path, device)?;
    let data = varmap
        .data()
        .lock()
        .map_err(|_| candle_core::Error::Msg("varmap lock poisoned".into()))?;
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for name in names {
        let var = &data[name];
        let t = file.remove(name).ok_or_else(|| CheckpointError::Missing {
            path: path.to_path_buf(),
            name: name.clone(),
        })?;
        if t.dims() != var.as_tensor().dims() {
            return Err(CheckpointError::WrongShape {
                path: path.to_path_buf(),
                name: name.clone(),
                expected: var.as_tensor().dims().to_vec(),
                found: t.dims().to_vec(),
            });
        }
        var.set(&t.to_dtype(var.as_tensor().dtype())?)?;
    }
    let mut extra: Vec<String> = file.into_keys().collect();
    extra.sort();
    match extra.into_iter().next() {
        Some(name) => Err(CheckpointError::Unexpected {
            path: path.to_path_buf(),
            name,
        }),
        None => Ok(()),
    }
}
