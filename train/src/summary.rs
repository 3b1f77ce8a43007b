//! What a run reports (`metrics.json`): steps, time, and the test figures of its best
//! checkpoint, pooled and per recording.

use crate::terrain_error::TerrainRow;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Figures of a finished run (its `metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Steps done.
    pub steps: usize,
    /// Wall time of this invocation's training loop, validation and checkpoints included (s).
    pub train_seconds: f64,
    /// Step of the checkpoint the test figures are of: the best by validation MSE (the last
    /// step when there was no validation split).
    pub evaluated_step: usize,
    /// Loss of each step.
    pub losses: Vec<f32>,
    /// The test figures, pooled over every recording's test keyframes.
    #[serde(flatten)]
    pub figures: TestFigures,
    /// Median ms of one forward pass at batch 1 on the run's backend.
    pub inference_ms_per_frame: Option<f64>,
    /// The test figures of each recording (with one recording, the figures above again).
    pub per_dataset: Vec<DatasetFigures>,
}

/// Test figures of one recording of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetFigures {
    /// The recording's folder.
    pub dataset: PathBuf,
    /// Held out whole (`data.test_datasets`) rather than split by keyframe.
    pub held_out: bool,
    /// Test keyframes.
    pub test_keyframes: usize,
    /// Its test figures.
    #[serde(flatten)]
    pub figures: TestFigures,
}

/// The test figures of a run's best checkpoint on some test keyframes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TestFigures {
    /// MSE against the labels.
    pub test_mse_labels: Option<f64>,
    /// MSE against `gt/` (all pixels with gt != 0).
    pub test_mse_gt: Option<f64>,
    /// MSE against `gt/` of predicting the training labels' mean COT everywhere.
    pub baseline_mse_gt: Option<f64>,
    /// MSE against `gt/` on the pixels the label set labels: how well the labels were learnt.
    #[serde(default)]
    pub test_mse_gt_labelled: Option<f64>,
    /// MSE against `gt/` on the pixels the label set leaves unknown: how well the network
    /// extrapolates past its labels (no loss ever reaches them).
    #[serde(default)]
    pub test_mse_gt_unlabelled: Option<f64>,
    /// MSE against `gt/` on the pixels with a depth return, the only ones a BEV map can place
    /// (the far field beyond the camera's range has none).
    #[serde(default)]
    pub test_mse_gt_with_depth: Option<f64>,
    /// MAE against `gt/` per surface class, where the dataset has `gt/class/` (the first
    /// mode's).
    pub test_mae_per_terrain: Vec<TerrainRow>,
    /// With several locomotion modes, each mode's MSE against its own gt beside its mean-COT
    /// baseline (the figures above pool the modes); empty for one mode.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub per_mode: Vec<ModeFigures>,
}

/// One locomotion mode's test figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeFigures {
    /// The mode.
    pub mode: cotnav_data::mode::Mode,
    /// MSE of its COT channel against its gt (`gt/` or `gt/modes/<mode>/`).
    pub test_mse_gt: Option<f64>,
    /// MSE against the same gt of predicting the mode's mean training label everywhere.
    pub baseline_mse_gt: Option<f64>,
}
