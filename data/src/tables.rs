//! Dataset v1's file names and its four tables as written (docs/architecture.md §Dataset directory),
//! each row with its line, before the checks of [`crate::check`] and [`crate::dataset`].

use crate::csv_table::{read_rows, read_table, Line};
use crate::error::{DataError, Result};
use crate::keyframe::{KeyframeRow, KEYFRAME_COLUMNS};
use crate::power::{PowerSample, POWER_COLUMNS, POWER_OPTIONAL_COLUMNS};
use crate::spec::DatasetSpec;
use crate::trajectory::{TrajectoryRow, TRAJECTORY_COLUMNS};
use std::path::Path;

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
    /// Folder of synthetic surface class images ([`crate::gt::Surface`]).
    pub const GT_CLASS: &str = "gt/class";
    /// Folder of synthetic sunlight images ([`crate::gt::Sunlight`]).
    pub const GT_SHADOW: &str = "gt/shadow";
    /// Folder of synthetic RGB images of each keyframe rendered without its cast shadows (the
    /// same sensor noise): the twin in which a shadow's place is seen lit.
    pub const GT_UNSHADOWED: &str = "gt/unshadowed";
    /// Folder of the synthetic true COT images of every mode after the first
    /// (`gt/modes/<mode>/<id>.png`; the first mode's are in `gt/`).
    pub const GT_MODES: &str = "gt/modes";
    /// Folder of the synthetic world's true rasters (COT, classes, heights).
    pub const WORLD: &str = "world";
    /// Folder of a synthetic LiDAR's scans (`cotnav synth --lidar`).
    pub const LIDAR: &str = "lidar";
    /// Folder of SAM mask files.
    pub const MASKS: &str = "masks";
    /// Folder of generated label sets.
    pub const LABELS: &str = "labels";
    /// A label set's folder of the labels of every mode after the first
    /// (`labels/<set>/modes/<mode>/<id>.png`; the first mode's are in `labels/<set>/`).
    pub const LABEL_MODES: &str = "modes";
    /// A label set's figures, in its folder.
    pub const LABEL_STATS: &str = "stats.json";
    /// A label set's overlay pictures, in its folder.
    pub const PREVIEW: &str = "preview";
    /// C-SAM's scored masks, in `labels/c-sam/`.
    pub const C_SAM_MASKS: &str = "masks.csv";
    /// C-SAM's error histogram and decision boundary, in `labels/c-sam/`.
    pub const C_SAM_PICTURE: &str = "confidence.png";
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

/// The rows of the table at `path` if every one parsed; its errors go to `errors`.
fn rows<T: serde::de::DeserializeOwned>(
    path: &Path,
    required: &[&str],
    optional: &[&str],
    errors: &mut Vec<DataError>,
) -> Option<Vec<Line<T>>> {
    match read_rows(path, required, optional) {
        Ok((rows, bad)) if bad.is_empty() => Some(rows),
        Ok((_, bad)) => {
            errors.extend(bad);
            None
        }
        Err(e) => {
            errors.push(e);
            None
        }
    }
}

impl RawTables {
    /// Parses the four tables of the dataset in `root`, each file read whatever the others hold:
    /// the tables if every one parsed, and every error met (each unreadable file, each bad row).
    pub fn read_all(root: &Path) -> (Option<Self>, Vec<DataError>) {
        let mut errors = Vec::new();
        let keyframes = rows(
            &root.join(files::KEYFRAMES),
            &KEYFRAME_COLUMNS,
            &[],
            &mut errors,
        );
        let trajectory = rows(
            &root.join(files::TRAJECTORY),
            &TRAJECTORY_COLUMNS,
            &[],
            &mut errors,
        );
        let power = rows(
            &root.join(files::POWER),
            &POWER_COLUMNS,
            &POWER_OPTIONAL_COLUMNS,
            &mut errors,
        );
        let spec = DatasetSpec::read(&root.join(files::SPEC)).map_err(|e| errors.insert(0, e));
        let tables = match (spec, keyframes, trajectory, power) {
            (Ok(spec), Some(keyframes), Some(trajectory), Some(power)) => Some(RawTables {
                spec,
                keyframes,
                trajectory,
                power,
            }),
            _ => None,
        };
        (tables, errors)
    }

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
