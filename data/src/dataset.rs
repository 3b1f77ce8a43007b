//! A dataset folder, version 1 (DESIGN.md §Dataset directory): opening it with every table
//! parsed and validated, and writing its tables.

use crate::check::{self, Problem};
use crate::csv_table::{read_table, write_table, Line};
use crate::error::{DataError, Result};
use crate::images::{self, Gray16Image, RgbImage};
use crate::keyframe::{Keyframe, KeyframeRow, KEYFRAME_COLUMNS};
use crate::power::{PowerSample, POWER_COLUMNS, POWER_OPTIONAL_COLUMNS};
use crate::spec::DatasetSpec;
use crate::trajectory::{TrajectoryRow, TrajectorySample, TRAJECTORY_COLUMNS};
use crate::PointCloud;
use std::path::{Path, PathBuf};

/// File names of dataset v1, relative to its folder.
pub mod files {
    /// Robot, camera and conventions.
    pub const SPEC: &str = "dataset.toml";
    /// Keyframe table.
    pub const KEYFRAMES: &str = "keyframes.csv";
    /// Base trajectory table.
    pub const TRAJECTORY: &str = "trajectory.csv";
    /// Battery log.
    pub const POWER: &str = "power.csv";
    /// World-frame point cloud.
    pub const CLOUD: &str = "cloud.ply";
    /// Folder of synthetic ground truth COT images.
    pub const GT: &str = "gt";
    /// Folder of SAM mask files.
    pub const MASKS: &str = "masks";
    /// Folder of generated label sets.
    pub const LABELS: &str = "labels";
}

/// The tables of a dataset as written, each row with its line, before semantic checks.
#[derive(Debug, Clone)]
pub struct RawTables {
    /// `dataset.toml`.
    pub spec: DatasetSpec,
    /// `keyframes.csv` rows.
    pub keyframes: Vec<Line<KeyframeRow>>,
    /// `trajectory.csv` rows.
    pub trajectory: Vec<Line<TrajectoryRow>>,
    /// `power.csv` rows.
    pub power: Vec<Line<PowerSample>>,
}

impl RawTables {
    /// Parses the four tables of the dataset in `root`.
    pub fn read(root: &Path) -> Result<Self> {
        Ok(RawTables {
            spec: DatasetSpec::read(&root.join(files::SPEC))?,
            keyframes: read_table(&root.join(files::KEYFRAMES), &KEYFRAME_COLUMNS, &[])?,
            trajectory: read_table(&root.join(files::TRAJECTORY), &TRAJECTORY_COLUMNS, &[])?,
            power: read_table(
                &root.join(files::POWER),
                &POWER_COLUMNS,
                &POWER_OPTIONAL_COLUMNS,
            )?,
        })
    }
}

/// A validated dataset: robot and camera, keyframes, trajectory and battery log; images and the
/// cloud are read on demand.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The dataset folder.
    pub root: PathBuf,
    /// Robot and camera.
    pub spec: DatasetSpec,
    /// Keyframes in time order.
    pub keyframes: Vec<Keyframe>,
    /// Base trajectory in time order.
    pub trajectory: Vec<TrajectorySample>,
    /// Battery samples in time order.
    pub power: Vec<PowerSample>,
}

impl Dataset {
    /// Opens the dataset in `root`, failing on the first table problem
    /// (as `cotnav check` would list it).
    pub fn open(root: &Path) -> Result<Self> {
        let raw = RawTables::read(root)?;
        if let Some(problem) = check::table_problems(&raw).into_iter().next() {
            return Err(problem.into_error(root));
        }
        Ok(Dataset {
            root: root.to_path_buf(),
            keyframes: raw
                .keyframes
                .iter()
                .map(|r| r.value.to_keyframe())
                .collect(),
            trajectory: raw.trajectory.iter().map(|r| r.value.to_sample()).collect(),
            power: raw.power.iter().map(|r| r.value).collect(),
            spec: raw.spec,
        })
    }

    /// Writes `dataset.toml` and the three tables into `root` (images are written by whoever
    /// made them).
    pub fn write_tables(&self, root: &Path) -> Result<()> {
        self.spec.write(&root.join(files::SPEC))?;
        write_table(
            &root.join(files::KEYFRAMES),
            self.keyframes.iter().map(KeyframeRow::from_keyframe),
        )?;
        write_table(
            &root.join(files::TRAJECTORY),
            self.trajectory.iter().map(TrajectoryRow::from_sample),
        )?;
        write_table(&root.join(files::POWER), self.power.iter().copied())
    }

    /// The image size of dataset.toml, (width, height).
    pub fn image_size(&self) -> (u32, u32) {
        (self.spec.camera.width, self.spec.camera.height)
    }

    /// Reads a keyframe's RGB image, checking its size.
    pub fn read_rgb(&self, keyframe: &Keyframe) -> Result<RgbImage> {
        images::read_rgb(&self.root.join(&keyframe.rgb), Some(self.image_size()))
    }

    /// Reads a keyframe's 16-bit depth image, checking its size.
    pub fn read_depth(&self, keyframe: &Keyframe) -> Result<Gray16Image> {
        images::read_gray16(&self.root.join(&keyframe.depth), Some(self.image_size()))
    }

    /// Path of a keyframe's ground-truth COT image (synthetic worlds).
    pub fn gt_path(&self, keyframe: &Keyframe) -> PathBuf {
        self.root
            .join(files::GT)
            .join(format!("{}.png", keyframe.file_stem()))
    }

    /// Reads a keyframe's ground-truth COT image, checking its size.
    pub fn read_gt(&self, keyframe: &Keyframe) -> Result<Gray16Image> {
        images::read_gray16(&self.gt_path(keyframe), Some(self.image_size()))
    }

    /// Reads `cloud.ply`.
    pub fn read_cloud(&self) -> Result<PointCloud> {
        PointCloud::read(&self.root.join(files::CLOUD))
    }
}

impl Problem {
    /// This problem as an error on the dataset in `root`.
    pub fn into_error(self, root: &Path) -> DataError {
        DataError::format(root.join(&self.file), self.at, self.expected)
    }
}
