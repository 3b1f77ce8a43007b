//! A run's folder (`runs/<name>/`): its checkpoints (model, optimizer and progress, written
//! atomically as `best` and `latest`), and the trained network read back from it.

use crate::config::TrainConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::network::Network;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::{BurnpackStore, ModuleSnapshot};
use cotnav_kernels::FusedAdamW;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Progress of a run, saved with each checkpoint.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Steps done.
    pub step: usize,
    /// Best validation MSE so far.
    pub best_validation_mse: Option<f64>,
    /// The training loss of every step done, so a resumed run reports its whole curve
    /// (checkpoints written before this field read as empty).
    #[serde(default)]
    pub losses: Vec<f32>,
}

/// A run folder `output_dir/name` with its checkpoint files.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    pub(crate) fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// The model and optimizer files of checkpoint `tag` at `step`.
    pub(crate) fn checkpoint_files(&self, tag: &str, step: usize) -> (PathBuf, PathBuf) {
        (
            self.file(&format!("{tag}-{step:08}.model.bpk")),
            self.file(&format!("{tag}-{step:08}.optim.bpk")),
        )
    }

    /// Writes checkpoint `tag`: model and optimizer files named by the step, then
    /// `{tag}.state.json`, renamed into place last, which commits them; older files of the tag
    /// are removed after. A run killed at any point leaves a complete checkpoint.
    pub(crate) fn write_checkpoint(
        &self,
        tag: &str,
        model: &Network,
        optimizer: &ModuleOptimizer,
        state: &TrainState,
    ) -> Result<()> {
        let (model_path, optim_path) = self.checkpoint_files(tag, state.step);
        let tmp = self.file(&format!(".{tag}.model.bpk.tmp"));
        let mut store = BurnpackStore::from_file(&tmp)
            .overwrite(true)
            .auto_extension(false);
        // `valid` first merges batch norms' pending running-statistics updates.
        model
            .valid()
            .save_into(&mut store)
            .on_file(&tmp, "the model cannot be saved")?;
        rename(&tmp, &model_path)?;
        let tmp = self.file(&format!(".{tag}.optim.bpk.tmp"));
        optimizer
            .save(&tmp)
            .map_err(|e| TrainError::Checkpoint(format!("{}: {e:?}", tmp.display())))?;
        rename(&tmp, &optim_path)?;
        cotnav_data::atomic::write_file_atomic(
            &self.file(&format!("{tag}.state.json")),
            serde_json::to_string_pretty(state)
                .expect("the training state serialises")
                .as_bytes(),
        )?;
        let keep = [model_path, optim_path];
        let prefix = format!("{tag}-");
        let entries = std::fs::read_dir(&self.root).on_file(&self.root, "cannot be listed")?;
        for entry in entries {
            let path = entry.on_file(&self.root, "cannot be listed")?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.starts_with(&prefix) && name.ends_with(".bpk") && !keep.contains(&path) {
                std::fs::remove_file(&path).on_file(&path, "cannot be removed")?;
            }
        }
        Ok(())
    }

    /// The model file of checkpoint `tag`, if one was written.
    pub fn model_file(&self, tag: &str) -> Result<Option<PathBuf>> {
        let state_path = self.file(&format!("{tag}.state.json"));
        if !state_path.is_file() {
            return Ok(None);
        }
        let state = read_state(&state_path)?;
        Ok(Some(self.checkpoint_files(tag, state.step).0))
    }

    /// The tensors of checkpoint `tag`'s model by name, as stored (parameter ids in the file
    /// are random, so runs compare by name).
    pub fn weights(&self, tag: &str) -> Result<Vec<(String, Vec<u8>)>> {
        use burn::store::ModuleStore;
        let path = self.model_file(tag)?.ok_or_else(|| {
            TrainError::Checkpoint(format!("{}: no `{tag}` checkpoint", self.root.display()))
        })?;
        let mut store = BurnpackStore::from_file(&path).auto_extension(false);
        let tensors = store
            .get_all_tensors()
            .on_file(&path, "cannot be read as a burnpack")?;
        tensors
            .iter()
            .map(|(k, t)| {
                let bytes = t.to_bytes().on_file(&path, &format!("tensor {k}"))?;
                Ok((k.clone(), bytes.to_vec()))
            })
            .collect()
    }

    pub(crate) fn read_checkpoint(
        &self,
        tag: &str,
        model: Network,
        optimizer: ModuleOptimizer,
    ) -> Result<Option<(Network, ModuleOptimizer, TrainState)>> {
        let state_path = self.file(&format!("{tag}.state.json"));
        if !state_path.is_file() {
            return Ok(None);
        }
        let state = read_state(&state_path)?;
        let (path, optim_path) = self.checkpoint_files(tag, state.step);
        let model = load_weights(model, &path)?;
        let optimizer = optimizer
            .load(&optim_path)
            .map_err(|e| TrainError::Checkpoint(format!("{}: {e:?}", optim_path.display())))?;
        Ok(Some((model, optimizer, state)))
    }
}

/// The step of the `latest` checkpoint of the run folder `root`, if it has one.
pub fn latest_step(root: &Path) -> Result<Option<usize>> {
    let path = root.join("latest.state.json");
    match path.is_file() {
        true => Ok(Some(read_state(&path)?.step)),
        false => Ok(None),
    }
}

/// A checkpoint's `{tag}.state.json`.
fn read_state(path: &Path) -> Result<TrainState> {
    let bytes = std::fs::read(path).on_file(path, "cannot be read")?;
    serde_json::from_slice(&bytes).on_file(path, "expected a checkpoint's training state")
}

/// Renames a finished temporary file into place.
fn rename(from: &Path, to: &Path) -> Result<()> {
    std::fs::rename(from, to).on_file(to, "cannot be renamed into place")
}

/// Loads the burnpack checkpoint at `path` into `model`, refusing one that does not fit it.
pub fn load_weights<M: ModuleSnapshot>(mut model: M, path: &Path) -> Result<M> {
    if !path.is_file() {
        return Err(TrainError::Checkpoint(format!(
            "{}: no such checkpoint file",
            path.display()
        )));
    }
    // burn's own check lists every missing tensor (tens of KB for a wrong network); this one
    // counts them and names the first.
    let mut store = BurnpackStore::from_file(path)
        .auto_extension(false)
        .allow_partial(true)
        .validate(false);
    let applied = model
        .load_from(&mut store)
        .on_file(path, "cannot be read as a burnpack")?;
    if !applied.missing.is_empty() || !applied.errors.is_empty() || applied.applied.is_empty() {
        let first = applied.missing.first().map_or(String::new(), |(name, _)| {
            format!(", the first missing `{name}`")
        });
        return Err(TrainError::Checkpoint(format!(
            "{}: the checkpoint does not fit the network ({} tensors missing{first}, {} errors); it was written for another network or size: give the --model and --size it was trained with (its run's config.toml names them)",
            path.display(),
            applied.missing.len(),
            applied.errors.len()
        )));
    }
    Ok(model)
}

/// A trained run's network: its config, and the checkpoint it was read from.
pub struct TrainedNetwork {
    /// The run's config (with any overrides).
    pub config: TrainConfig,
    /// The network, on the config's device.
    pub model: Network,
    /// `best` or `latest`.
    pub tag: &'static str,
    /// Step of the checkpoint.
    pub step: usize,
}

/// The network of the run in `run_dir` at its `best` checkpoint, else `latest`.
pub fn trained_network(run_dir: &Path, overrides: &[String]) -> Result<TrainedNetwork> {
    let config = TrainConfig::read(&run_dir.join("config.toml"), overrides)?;
    let run = RunDir {
        root: run_dir.to_path_buf(),
    };
    let device = config.device()?;
    let fresh = || crate::network::network(&config.model, &device);
    let optimizer = || FusedAdamW::new(1e-4).init();
    for tag in ["best", "latest"] {
        if let Some((model, _, state)) = run.read_checkpoint(tag, fresh(), optimizer())? {
            return Ok(TrainedNetwork {
                config,
                model,
                tag,
                step: state.step,
            });
        }
    }
    Err(TrainError::Checkpoint(format!(
        "{}: no checkpoint (best or latest)",
        run_dir.display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;
    use cotnav_model::{ModelKind, ModelSize};

    /// A U-Net checkpoint loaded into the AsymFormer is refused in one short line naming the
    /// count, the first missing tensor and what to do, not burn's list of every tensor.
    #[test]
    fn a_checkpoint_of_another_network_is_refused_in_one_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("unet.bpk");
        let device = Device::default();
        let unet = Network::new(ModelKind::UNetResNet, ModelSize::Small, 1, &device).unwrap();
        let mut store = BurnpackStore::from_file(&path).auto_extension(false);
        unet.save_into(&mut store).unwrap();
        let fits = Network::new(ModelKind::UNetResNet, ModelSize::Small, 1, &device).unwrap();
        assert!(load_weights(fits, &path).is_ok());
        let other = Network::new(ModelKind::AsymFormer, ModelSize::Tiny, 1, &device).unwrap();
        let err = load_weights(other, &path).err().unwrap().to_string();
        assert!(err.len() < 600, "{} bytes: {err}", err.len());
        assert!(
            err.contains("tensors missing, the first missing `"),
            "{err}"
        );
        assert!(
            err.contains("give the --model and --size it was trained with"),
            "{err}"
        );
    }
}
