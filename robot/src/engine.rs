//! The network of the live pipeline behind one trait, so the robot can run what it has: burn
//! (a trained run on its backend, flex or LibTorch); and COT images standing in for a network
//! (a label set or a synthetic world's gt/), to run and time the rest of the pipeline alone.

use crate::error::RobotError;
use cotnav_data::Keyframe;
use cotnav_map::build::read_cot_png;
use cotnav_train::checkpoint::{trained_network, TrainedNetwork};
use cotnav_train::predict::predict_samples;
use cotnav_train::samples::Sample;
use std::path::{Path, PathBuf};

/// Runs a COT network on one RGB-D frame at a time.
pub trait CotEngine {
    /// What runs the network (for `run.json`).
    fn describe(&self) -> String;

    /// The COT per pixel of `sample`, the frame of `keyframe` (row-major at its size).
    fn predict(&mut self, keyframe: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError>;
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

    fn predict(&mut self, _: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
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

/// COT images in place of a network: `<dir>/<keyframe>.png` (a label set, or a synthetic
/// world's `gt/`), for timing and checking the pipeline without inference.
pub struct ImagesEngine {
    dir: PathBuf,
}

impl ImagesEngine {
    /// The COT images of folder `dir`.
    pub fn new(dir: &Path) -> Self {
        ImagesEngine {
            dir: dir.to_path_buf(),
        }
    }
}

impl CotEngine for ImagesEngine {
    fn describe(&self) -> String {
        format!("COT images of {}", self.dir.display())
    }

    fn predict(&mut self, keyframe: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        let path = self.dir.join(format!("{}.png", keyframe.file_stem()));
        Ok(read_cot_png(
            &path,
            (sample.width as u32, sample.height as u32),
        )?)
    }
}
