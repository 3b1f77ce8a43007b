//! The network of the live pipeline behind one trait, so the robot can run what it has: burn
//! (a trained run on its backend, flex or LibTorch).

use crate::error::RobotError;
use cotnav_train::checkpoint::{trained_network, TrainedNetwork};
use cotnav_train::predict::predict_samples;
use cotnav_train::samples::Sample;
use std::path::Path;

/// Runs a COT network on one RGB-D frame at a time.
pub trait CotEngine {
    /// What runs the network (for `run.json`).
    fn describe(&self) -> String;

    /// The COT per pixel of `sample` (row-major at its size).
    fn predict(&mut self, sample: &Sample) -> Result<Vec<f32>, RobotError>;
}

/// A trained run's network through burn on the run's backend and device.
pub struct BurnEngine {
    trained: TrainedNetwork,
    device: burn::tensor::Device,
    max_depth_m: f32,
    describe: String,
}

impl BurnEngine {
    /// The network of the run in `run_dir` (its best checkpoint, else the latest), with depth
    /// normalised by `max_depth_m` (the recording's valid range, as training did).
    pub fn open(run_dir: &Path, max_depth_m: f64) -> Result<Self, RobotError> {
        let trained = trained_network(run_dir, &[])?;
        let device = trained.config.device()?;
        let describe = format!(
            "burn {} ({} {} checkpoint, step {}) of {}",
            trained.config.backend,
            trained.config.model.kind,
            trained.tag,
            trained.step,
            run_dir.display()
        );
        Ok(BurnEngine {
            trained,
            device,
            max_depth_m: max_depth_m as f32,
            describe,
        })
    }
}

impl CotEngine for BurnEngine {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn predict(&mut self, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        let mut cot = predict_samples(
            &self.trained,
            std::slice::from_ref(sample),
            self.max_depth_m,
            &self.device,
        )
        .map_err(RobotError::Engine)?;
        Ok(cot.pop().unwrap_or_default())
    }
}
