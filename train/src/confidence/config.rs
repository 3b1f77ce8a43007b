//! The config of `cotnav confidence` (TOML, unknown keys refused; defaults from the paper §IV-B
//! and docs/architecture.md §Labels).

use crate::backend::{Backend, ComputeDevice};
use crate::error::{OnFile, Result, TrainError};
use cotnav_labels::MaskSource;
use cotnav_model::{ModelKind, ModelSize};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The error e of a mask that the confidence c(e) is computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MaskScore {
    /// The paper's SE(S_i) = (μ_L1 − μ_L2)² of the two latent codes.
    Latent,
    /// The mean channel-summed squared reconstruction error over the mask.
    Reconstruction,
}

/// How the errors of the traversable masks are modelled for c(e).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ErrorDistribution {
    /// The paper's Gaussian on e.
    Normal,
    /// A Gaussian on ln e (squared errors are positive and right-skewed).
    Lognormal,
}

/// Training and decision parameters of the confidence extension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConfidenceConfig {
    /// Seed of the initial weights and the shuffles.
    pub seed: u64,
    /// Autoencoder size: tiny or paper (c1 = 64, c2 = 128).
    pub size: ModelSize,
    /// Masks: sam or builtin (default: the source SL-SAM was made with).
    pub masks: Option<MaskSource>,
    /// Passes over the keyframes.
    pub epochs: usize,
    /// Stop after this many steps instead, when set.
    pub steps: Option<usize>,
    /// Keyframes per step.
    pub batch_size: usize,
    /// AdamW learning rate (constant).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// The error e of a mask: `reconstruction` (default), the mean channel-summed squared
    /// reconstruction error over the mask, or `latent`, the paper's SE(S_i) = (μ_L1 − μ_L2)².
    pub score: MaskScore,
    /// How the traversable masks' errors are modelled: `lognormal` (default: the paper's
    /// Gaussian on ln e, as squared errors are positive and right-skewed) or `normal` (the
    /// paper's c(e) on e).
    pub error_model: ErrorDistribution,
    /// Masks with confidence at or below this become non-traversable.
    pub confidence_threshold: f64,
    /// Masks smaller than this share of the image are ignored.
    pub min_mask_share: f64,
    /// Share of a mask's pixels with a traversable label that makes it a traversable mask.
    pub min_traversable_share: f64,
    /// Backend (flex, or tch where built in).
    pub backend: Backend,
    /// Device of the backend.
    pub device: ComputeDevice,
}

impl Default for ConfidenceConfig {
    fn default() -> Self {
        ConfidenceConfig {
            seed: 1,
            size: ModelSize::Tiny,
            masks: None,
            epochs: 5,
            steps: None,
            batch_size: 4,
            lr: 1e-4,
            weight_decay: 0.01,
            // Chosen on the suite of worlds (docs/design-changes.md): of the pixels turned
            // non-traversable with gt, 59.7 % are gt obstacles pooled over six worlds with
            // these, 28.4 % with the paper's latent SE and Gaussian.
            score: MaskScore::Reconstruction,
            error_model: ErrorDistribution::Lognormal,
            confidence_threshold: 0.1,
            min_mask_share: 0.01,
            min_traversable_share: 0.01,
            backend: Backend::Flex,
            device: ComputeDevice::Cpu,
        }
    }
}

impl ConfidenceConfig {
    /// Reads a config file (or the defaults without one), with `section.key=value` overrides.
    pub fn read(path: Option<&Path>, overrides: &[String]) -> Result<Self> {
        let text = match path {
            Some(p) => std::fs::read_to_string(p).on_file(p, "cannot be read")?,
            None => String::new(),
        };
        let origin = path.map_or("the defaults".to_string(), |p| p.display().to_string());
        let config: ConfidenceConfig =
            crate::config::parse_with_overrides(&text, &origin, overrides)?;
        let refuse = |message: String| {
            let from = crate::config::source_of(&origin, overrides);
            Err(TrainError::Config(format!("{from}: {message}")))
        };
        if let Err(e) = ModelKind::NestedAutoencoder.check_size(config.size) {
            return refuse(format!("size: {e}"));
        }
        if config.batch_size == 0 || config.lr <= 0.0 || config.lr.is_nan() {
            return refuse("batch_size, lr: expected batch_size >= 1 and lr > 0".to_string());
        }
        if !(0.0..1.0).contains(&config.confidence_threshold) {
            return refuse(format!(
                "confidence_threshold: {}; expected 0 <= threshold < 1",
                config.confidence_threshold
            ));
        }
        crate::backend::device(config.backend, config.device)?;
        Ok(config)
    }
}
