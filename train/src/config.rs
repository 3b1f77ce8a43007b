//! The training config (one TOML file; every key has a default written here, unknown keys are
//! rejected) and `--set section.key=value` overrides from the command line.

use crate::augment::AugmentParams;
use crate::backend::{Backend, ComputeDevice};
use crate::error::{OnFile, Result, TrainError};
use crate::loss::CotLoss;
use cotnav_labels::{LabelParams, LabelSet};
use cotnav_model::{ModelKind, ModelSize};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where the training data comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// A dataset folder; without it and `datasets`, the synthetic world below is generated
    /// into `cache_dir`.
    pub dataset: Option<PathBuf>,
    /// More recordings trained on beside `dataset`, each split by keyframe like it (each with
    /// its own camera and robot).
    pub datasets: Vec<PathBuf>,
    /// Recordings held out whole: never trained on, every keyframe a test keyframe.
    pub test_datasets: Vec<PathBuf>,
    /// Synthetic preset used without `dataset`: tiny, demo or paper.
    pub synthetic_preset: String,
    /// Seed of the synthetic world.
    pub synthetic_seed: u64,
    /// Folder for generated worlds.
    pub cache_dir: PathBuf,
    /// Label set to train on: sl, sl-sam, un-sam or c-sam.
    pub label_set: LabelSet,
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            dataset: None,
            datasets: Vec::new(),
            test_datasets: Vec::new(),
            synthetic_preset: "demo".into(),
            synthetic_seed: 1,
            cache_dir: PathBuf::from("runs/cache"),
            label_set: LabelSet::SlSam,
        }
    }
}

/// Which network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// unet-resnet or asymformer.
    pub kind: ModelKind,
    /// small (unet-resnet only: a quarter-width ResNet-18, 0.9 M parameters), tiny (CPU tests)
    /// or paper.
    pub size: ModelSize,
    /// The locomotion modes the network has a COT channel for, in order: filled by `train`
    /// from the recordings' `[modes]` when they have several (absent: one channel, the single
    /// mode).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<cotnav_data::mode::Mode>,
    /// How the RGB input is lit for the network: `recorded` (the paper) or `local-mean` (each
    /// pixel over the brightness around it, part of the network's graph; see
    /// [`cotnav_model::InputLight`]).
    #[serde(default, skip_serializing_if = "cotnav_model::InputLight::is_recorded")]
    pub light: cotnav_model::InputLight,
}

impl ModelConfig {
    /// Refuses a kind or size cotnav does not train, naming the config key.
    pub fn check(&self) -> Result<()> {
        if !self.kind.predicts_cot() {
            return Err(TrainError::Config(format!(
                "model.kind: `{}` is C-SAM's autoencoder (trained by `cotnav confidence`); expected unet-resnet or asymformer",
                self.kind
            )));
        }
        if let Err(e) = self.kind.check_size(self.size) {
            return Err(TrainError::Config(format!("model.size: {e}")));
        }
        Ok(())
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            kind: ModelKind::UNetResNet,
            size: ModelSize::Tiny,
            modes: Vec::new(),
            light: cotnav_model::InputLight::Recorded,
        }
    }
}

/// Optimisation (paper §IV-B: AdamW, lr 1e-4 constant, weight decay 0.01).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimConfig {
    /// Samples per step.
    pub batch_size: usize,
    /// Passes over the training split.
    pub epochs: usize,
    /// Stop after this many steps instead, when set.
    pub steps: Option<usize>,
    /// Peak learning rate (the whole run's, with the constant schedule).
    pub lr: f64,
    /// How the learning rate moves over the run.
    pub schedule: LrSchedule,
    /// Steps of linear warm-up from 0 to `lr` before the schedule starts.
    pub warmup_steps: usize,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// The masked error trained on (the paper's MAE, or MSE).
    pub loss: CotLoss,
    /// Steps between checkpoints (one is also written at each epoch's end).
    pub checkpoint_every: usize,
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            batch_size: 4,
            epochs: 10,
            steps: None,
            lr: 1e-4,
            schedule: LrSchedule::Constant,
            warmup_steps: 0,
            weight_decay: 0.01,
            loss: CotLoss::Mae,
            checkpoint_every: 100,
        }
    }
}

/// The learning-rate schedule of a run (the paper's is constant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrSchedule {
    /// `lr` at every step.
    Constant,
    /// Half a cosine from `lr` after the warm-up towards 0 (reached one step past the last).
    Cosine,
}

impl OptimConfig {
    /// The learning rate of step `step` (0-based) of a run of `total` steps.
    pub fn lr_at(&self, step: usize, total: usize) -> f64 {
        if step < self.warmup_steps {
            return self.lr * (step + 1) as f64 / self.warmup_steps as f64;
        }
        match self.schedule {
            LrSchedule::Constant => self.lr,
            LrSchedule::Cosine => {
                let span = total.saturating_sub(self.warmup_steps).max(1) as f64;
                let t = (step - self.warmup_steps) as f64 / span;
                self.lr * 0.5 * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos())
            }
        }
    }
}

/// A whole training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Run name: the run folder is `output_dir/name`.
    pub name: String,
    /// Parent of run folders.
    pub output_dir: PathBuf,
    /// Seed of the split, the shuffles, the augmentations and the initial weights.
    pub seed: u64,
    /// Network input height (a multiple of 32; images are cropped or padded to it).
    pub height: usize,
    /// Network input width (a multiple of 32).
    pub width: usize,
    /// Backend: flex (pure-Rust CPU), or tch (LibTorch) where built with `--features tch`.
    pub backend: Backend,
    /// Device of the backend: cpu, cuda or cuda:N (tch only).
    pub device: ComputeDevice,
    /// Data.
    pub data: DataConfig,
    /// Network.
    pub model: ModelConfig,
    /// Optimisation.
    pub optim: OptimConfig,
    /// Augmentations (paper §IV-B).
    pub augment: AugmentParams,
    /// Parameters of the label sets cotnav makes itself for a run (the synthetic world's, and
    /// the suite's and the ablation's): the keys of `cotnav label --params`. A set made with
    /// other parameters is remade; a dataset folder's own labels are used as they are.
    pub labels: LabelParams,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            name: "demo".into(),
            output_dir: PathBuf::from("runs"),
            seed: 1,
            height: 96,
            width: 160,
            backend: Backend::Flex,
            device: ComputeDevice::Cpu,
            data: DataConfig::default(),
            model: ModelConfig::default(),
            optim: OptimConfig::default(),
            augment: AugmentParams::default(),
            labels: LabelParams::default(),
        }
    }
}

/// Where a config's values came from, for errors found after parsing: `origin`, and the
/// `--set` overrides applied on top of it.
pub(crate) fn source_of(origin: &str, overrides: &[String]) -> String {
    if overrides.is_empty() {
        origin.to_string()
    } else {
        format!("{origin} with --set {}", overrides.join(" --set "))
    }
}

/// Deserialises TOML `text` with `overrides` (`section.key=value`) applied on top; `origin`
/// names the text in errors.
pub(crate) fn parse_with_overrides<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &str,
    overrides: &[String],
) -> Result<T> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        TrainError::Config(format!("{origin}: not valid TOML: {}", e.message().trim()))
    })?;
    for o in overrides {
        let (key, value) = o
            .split_once('=')
            .ok_or_else(|| TrainError::Config(format!("--set {o}: expected section.key=value")))?;
        set_key(&mut table, key.trim(), value.trim())?;
    }
    // The path of the offending key (`model.kind`) goes into the message, and the blame goes to
    // the `--set` that wrote the key when one did, else to the file.
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        let message = e.inner().message().trim().to_string();
        let set_key = overrides
            .iter()
            .filter_map(|o| o.split_once('=').map(|(k, _)| k.trim()))
            .find(|key| {
                let (parent, last) = key.rsplit_once('.').unwrap_or((".", key));
                *key == path
                    || (parent == path && message.contains(&format!("unknown field `{last}`")))
            });
        match (set_key, path.as_str()) {
            (Some(key), _) => TrainError::Config(format!("--set {key}: {message}")),
            (None, ".") => TrainError::Config(format!("{origin}: {message}")),
            (None, _) => TrainError::Config(format!("{origin}: {path}: {message}")),
        }
    })
}

/// Replaces `key` (dotted path) of `table` by `value` parsed as a TOML value, or as a string
/// when it is not one (`data.label_set=sl`).
fn set_key(table: &mut toml::Table, key: &str, value: &str) -> Result<()> {
    let parsed: toml::Value = format!("v = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().filter(|k| !k.is_empty()).ok_or_else(|| {
        TrainError::Config(format!("--set {key}={value}: expected section.key=value"))
    })?;
    let mut current = table;
    for part in parts {
        current = current
            .entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| TrainError::Config(format!("--set {key}: `{part}` is not a section")))?;
    }
    current.insert(last.to_string(), parsed);
    Ok(())
}

impl TrainConfig {
    /// Parses a config from TOML text with `overrides` (`section.key=value`) applied on top;
    /// `origin` names the text in errors.
    pub fn parse(text: &str, origin: &str, overrides: &[String]) -> Result<Self> {
        let config: TrainConfig = parse_with_overrides(text, origin, overrides)?;
        config.check().map_err(|e| match e {
            TrainError::Config(message) => {
                TrainError::Config(format!("{}: {message}", source_of(origin, overrides)))
            }
            other => other,
        })?;
        Ok(config)
    }

    /// Reads a config file with overrides.
    pub fn read(path: &Path, overrides: &[String]) -> Result<Self> {
        let text = std::fs::read_to_string(path).on_file(path, "cannot be read")?;
        Self::parse(&text, &path.display().to_string(), overrides)
    }

    /// The checks that need no data: sizes, names, numbers.
    pub fn check(&self) -> Result<()> {
        if let Some(e) = cotnav_model::unet_resnet::input_error(self.height, self.width) {
            return Err(TrainError::Config(format!(
                "height/width: {e} (each keyframe is cropped or padded with zeros to it, so any such size trains)"
            )));
        }
        self.model.check()?;
        if self.optim.steps == Some(0) || (self.optim.steps.is_none() && self.optim.epochs == 0) {
            return Err(TrainError::Config(
                "optim.steps / optim.epochs: expected at least 1 step".into(),
            ));
        }
        if self.optim.batch_size == 0 || self.optim.lr.is_nan() || self.optim.lr <= 0.0 {
            return Err(TrainError::Config(
                "optim: expected batch_size >= 1 and lr > 0".into(),
            ));
        }
        crate::backend::device(self.backend, self.device)?;
        let folders = [
            ("data.dataset", self.data.dataset.as_slice()),
            ("data.datasets", &self.data.datasets),
            ("data.test_datasets", &self.data.test_datasets),
        ];
        for (key, roots) in folders {
            for d in roots {
                if !d.join(cotnav_data::dataset::files::SPEC).is_file() {
                    return Err(TrainError::Config(format!(
                        "{key}: {} is not a dataset folder (no dataset.toml)",
                        d.display()
                    )));
                }
            }
        }
        Ok(())
    }

    /// The configured backend's device.
    pub fn device(&self) -> Result<burn::tensor::Device> {
        crate::backend::device(self.backend, self.device)
    }

    /// The config as TOML, every default spelled out (saved in the run folder).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self)
            .map_err(|e| TrainError::Config(format!("the config cannot be written as TOML: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_documented_defaults_and_round_trips() {
        let config = TrainConfig::parse("", "test.toml", &[]).unwrap();
        assert_eq!(config, TrainConfig::default());
        assert_eq!((config.optim.lr, config.optim.weight_decay), (1e-4, 0.01));
        let again = TrainConfig::parse(&config.to_toml().unwrap(), "saved.toml", &[]).unwrap();
        assert_eq!(again, config);
    }

    #[test]
    fn the_learning_rate_warms_up_linearly_then_follows_the_schedule() {
        let mut optim = OptimConfig {
            lr: 1e-3,
            warmup_steps: 4,
            ..OptimConfig::default()
        };
        let at = |o: &OptimConfig, step| o.lr_at(step, 12);
        assert_eq!((at(&optim, 0), at(&optim, 3)), (2.5e-4, 1e-3));
        assert_eq!((at(&optim, 4), at(&optim, 11)), (1e-3, 1e-3));
        optim.schedule = LrSchedule::Cosine;
        // 8 steps after the warm-up: lr (1 + cos(pi k / 8)) / 2 at the k-th.
        assert_eq!(at(&optim, 4), 1e-3);
        assert!((at(&optim, 8) - 0.5e-3).abs() < 1e-12);
        let last = 1e-3 * 0.5 * (1.0 + (7.0 * std::f64::consts::PI / 8.0).cos());
        assert!((at(&optim, 11) - last).abs() < 1e-12, "{}", at(&optim, 11));
        let parsed = TrainConfig::parse(
            "[optim]\nschedule = \"cosine\"\nwarmup_steps = 4\n",
            "t.toml",
            &[],
        )
        .unwrap();
        assert_eq!(parsed.optim.schedule, LrSchedule::Cosine);
        let bad = TrainConfig::parse("[optim]\nschedule = \"step\"\n", "t.toml", &[]);
        assert!(format!("{:#}", bad.unwrap_err()).contains("cosine"));
    }

    #[test]
    fn the_documented_defaults_are_the_defaults() {
        let readme = include_str!("../../configs/README.md");
        let block = readme
            .split("```toml\n")
            .nth(1)
            .and_then(|rest| rest.split("```").next())
            .expect("configs/README.md has a toml block");
        let documented = TrainConfig::parse(block, "configs/README.md", &[]).unwrap();
        assert_eq!(documented, TrainConfig::default());
        let written: toml::Table = block.parse().unwrap();
        let defaults = toml::Table::try_from(TrainConfig::default()).unwrap();
        assert_eq!(written, defaults, "every key is written out");
    }

    #[test]
    fn overrides_take_toml_values_or_plain_strings() {
        let text = "[optim]\nlr = 0.001\n";
        let overrides = vec![
            "optim.lr=3e-4".to_string(),
            "data.label_set=sl".to_string(),
            "model.kind = \"asymformer\"".to_string(),
            "model.light=local-mean".to_string(),
        ];
        let config = TrainConfig::parse(text, "test.toml", &overrides).unwrap();
        assert_eq!(config.model.light, cotnav_model::InputLight::LocalMean);
        assert_eq!(
            TrainConfig::default().model.light,
            cotnav_model::InputLight::Recorded
        );
        let written = toml::to_string(&config).unwrap();
        assert!(written.contains("light = \"local-mean\""), "{written}");
        assert!(!toml::to_string(&TrainConfig::default())
            .unwrap()
            .contains("light = \""));
        assert_eq!(config.optim.lr, 3e-4);
        assert_eq!(config.data.label_set, LabelSet::Sl);
        assert_eq!(config.model.kind, ModelKind::AsymFormer);
    }

    #[test]
    fn bad_configs_are_refused_with_the_key_named() {
        let err = |text: &str| {
            TrainConfig::parse(text, "c.toml", &[])
                .unwrap_err()
                .to_string()
        };
        assert!(
            err("[optim]\nlearning_rate = 1e-3\n").contains("unknown field `learning_rate`"),
            "{}",
            err("[optim]\nlearning_rate = 1e-3\n")
        );
        assert!(err("height = 120\n").contains("height/width: input of 120x160"));
        assert!(err("[model]\nkind = \"resnet\"\n")
            .contains("c.toml: model.kind: unknown variant `resnet`, expected one of `unet-resnet`, `asymformer`"));
        assert!(err("[model]\nlight = \"shade\"\n").contains(
            "c.toml: model.light: unknown variant `shade`, expected `recorded` or `local-mean`"
        ));
        assert!(err("[data]\nlabel_set = \"sam\"\n").contains(
            "data.label_set: unknown variant `sam`, expected one of `sl`, `sl-sam`, `un-sam`, `c-sam`"
        ));
        assert!(err("[model]\nkind = \"nested-autoencoder\"\n")
            .contains("model.kind: `nested-autoencoder` is C-SAM's autoencoder"));
        assert!(err("[data]\ndataset = \"/nonexistent/cotnav\"\n")
            .contains("data.dataset: /nonexistent/cotnav is not a dataset folder"));
        assert!(err("[data]\ntest_datasets = [\"/nonexistent/held\"]\n")
            .contains("data.test_datasets: /nonexistent/held is not a dataset folder"));
        assert!(err("[model]\nkind = \"asymformer\"\nsize = \"small\"\n")
            .contains("model.size: `small`; expected tiny, paper for asymformer"));
        assert!(err("backend = \"torch\"\n")
            .contains("c.toml: backend: unknown variant `torch`, expected `flex` or `tch`"));
        assert!(err("device = \"gpu\"\n")
            .contains("c.toml: device: unknown device `gpu`; expected cpu, cuda or cuda:N"));
        assert!(
            err("[augment]\nflip_p = \"often\"\n").contains("c.toml: augment.flip_p: invalid type")
        );
        // A bad `--set` is blamed on the flag, not on the file.
        let typo = TrainConfig::parse("", "c.toml", &["optim.step=3".to_string()]).unwrap_err();
        assert!(
            typo.to_string()
                .starts_with("--set optim.step: unknown field `step`"),
            "{typo}"
        );
        let kind = TrainConfig::parse("", "c.toml", &["model.kind=resnet".to_string()]);
        assert!(kind
            .unwrap_err()
            .to_string()
            .starts_with("--set model.kind: unknown variant `resnet`"));
        let top = TrainConfig::parse("", "c.toml", &["heigth=96".to_string()]).unwrap_err();
        assert!(
            top.to_string().starts_with("--set heigth: unknown field"),
            "{top}"
        );
        let set = TrainConfig::parse("", "c.toml", &["optim.lr".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            set.contains("--set optim.lr: expected section.key=value"),
            "{set}"
        );
    }
}
