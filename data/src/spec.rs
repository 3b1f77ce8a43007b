//! `dataset.toml`: the robot, the camera and the frame conventions of a dataset (docs/architecture.md
//! §Dataset directory, schema version 1).

use crate::camera::Camera;
use crate::error::{DataError, Result};
use crate::mode::Mode;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The dataset format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// The robot's body, as the label generator needs it (paper §III-C: mass for COT = P / (m g v),
/// width for the path ribbon, height for the non-traversable box).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Total mass m in COT = P / (m g v).
    pub mass_kg: f64,
    /// Body width: the width of the path ribbon.
    pub width_m: f64,
    /// Body length along the driving direction.
    pub length_m: f64,
    /// Body height above its lowest point.
    pub height_m: f64,
    /// Height of the base frame above the ground the robot stands on.
    pub base_height_m: f64,
}

impl Robot {
    /// The `[robot]` table of the TOML file at `path` (a `dataset.toml`, or a file of the
    /// robot's own for `cotnav ingest --robot`).
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
        let value: toml::Value = toml::from_str(&text)
            .map_err(|e| DataError::format(path, "file", format!("not TOML: {}", e.message())))?;
        let table = value
            .get("robot")
            .ok_or_else(|| DataError::format(path, "[robot]", "no [robot] table; expected one"))?;
        table.clone().try_into().map_err(|e: toml::de::Error| {
            DataError::format(
                path,
                "[robot]",
                format!(
                    "{}; expected mass_kg, width_m, length_m, height_m, base_height_m",
                    e.message().trim()
                ),
            )
        })
    }

    /// Mass times gravity, the denominator's m g of COT (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * crate::GRAVITY_MPS2
    }
}

/// What measured the depth images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthSource {
    /// A depth camera registered to the RGB (stereo or time of flight): dense.
    #[default]
    Camera,
    /// A LiDAR's scans projected into the camera (`cotnav ingest bag --depth-from-cloud`).
    Lidar,
}

/// The `[depth]` table of `dataset.toml`: where the depth comes from and whether it is sparse
/// (most pixels without a return, as a projected LiDAR leaves them). Absent means a dense
/// depth camera.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthInfo {
    /// What measured it.
    pub source: DepthSource,
    /// Whether most pixels have no depth: label generation then takes the missing depth from
    /// the cloud (`cloud.ply`) rendered into the keyframe.
    pub sparse: bool,
}

impl DepthInfo {
    /// Depth from a LiDAR projected into the camera: sparse.
    pub fn lidar() -> Self {
        DepthInfo {
            source: DepthSource::Lidar,
            sparse: true,
        }
    }

    /// Whether this is the default, a dense depth camera (the table is then not written).
    pub fn is_dense_camera(&self) -> bool {
        *self == DepthInfo::default()
    }
}

/// The `[modes]` table of `dataset.toml`: the robot's ground locomotion modes (paper: M4 drives,
/// crawls, ...) and the energy of switching between them. Absent means one mode, `drive`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModesInfo {
    /// The modes, the first being the one of power samples without a `mode`.
    pub names: Vec<Mode>,
    /// Energy of a switch between two modes, over m g in metres (COT x metres), for planning.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_energy_m: Option<f64>,
    /// Height of the tallest step each mode crosses (m), `[modes.climb_m]`: cloud points higher
    /// above the local ground are obstacles to that mode in its labels; a mode not listed
    /// takes the labels' `obstacle_min_height_m`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub climb_m: BTreeMap<Mode, f64>,
}

impl ModesInfo {
    /// Whether this is the default, the single mode `drive` (the table is then not written).
    pub fn is_single(&self) -> bool {
        *self == ModesInfo::default()
    }
}

/// Everything `dataset.toml` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSpec {
    /// Dataset format version; must be [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The robot's body.
    pub robot: Robot,
    /// The RGB-D camera: intrinsics, depth encoding and mounting on the base.
    pub camera: Camera,
    /// Where the depth images come from (absent: a dense depth camera).
    #[serde(default, skip_serializing_if = "DepthInfo::is_dense_camera")]
    pub depth: DepthInfo,
    /// The robot's locomotion modes (absent: `drive` alone).
    #[serde(default, skip_serializing_if = "ModesInfo::is_single")]
    pub modes: ModesInfo,
}

impl DatasetSpec {
    /// Reads and validates `dataset.toml`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
        let spec: DatasetSpec = toml::from_str(&text).map_err(|e| {
            let at = match e.span() {
                Some(span) => format!("line {}", text[..span.start].lines().count().max(1)),
                None => "document".into(),
            };
            DataError::format(path, at, e.message().to_string())
        })?;
        if spec.format_version != FORMAT_VERSION {
            return Err(DataError::format(
                path,
                "field format_version",
                format!("found {}, expected {FORMAT_VERSION}", spec.format_version),
            ));
        }
        if let Some((field, expected)) = spec.first_invalid_field() {
            return Err(DataError::format(path, format!("field {field}"), expected));
        }
        Ok(spec)
    }

    /// The robot's locomotion modes: `[modes] names`, or `drive` alone.
    pub fn mode_names(&self) -> Vec<Mode> {
        match self.modes.names.is_empty() {
            true => vec![Mode::drive()],
            false => self.modes.names.clone(),
        }
    }

    /// Writes `dataset.toml` atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self)
            .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
        crate::atomic::write_file_atomic(path, text.as_bytes())
    }

    /// The first field whose value cannot be right, with what was expected.
    pub fn first_invalid_field(&self) -> Option<(&'static str, String)> {
        let r = &self.robot;
        let c = &self.camera;
        let positive = [
            ("robot.mass_kg", r.mass_kg),
            ("robot.width_m", r.width_m),
            ("robot.length_m", r.length_m),
            ("robot.height_m", r.height_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Some((field, format!("found {value}, expected a positive number")));
            }
        }
        if !(r.base_height_m.is_finite() && r.base_height_m >= 0.0) {
            return Some((
                "robot.base_height_m",
                format!("found {}, expected a number >= 0", r.base_height_m),
            ));
        }
        if let Some(problem) = c
            .first_invalid_intrinsic()
            .or_else(|| c.first_invalid_depth_range())
        {
            return Some(problem);
        }
        let names = &self.modes.names;
        if !self.modes.is_single() && names.is_empty() {
            return Some(("modes.names", "expected at least one mode".into()));
        }
        if let Some(twice) = names
            .iter()
            .enumerate()
            .find(|(i, m)| names[..*i].contains(m))
        {
            return Some(("modes.names", format!("mode `{}` is listed twice", twice.1)));
        }
        if let Some(e) = self.modes.switch_energy_m {
            if !(e.is_finite() && e >= 0.0) {
                return Some((
                    "modes.switch_energy_m",
                    format!("found {e}, expected an energy >= 0 (over m g, in metres)"),
                ));
            }
        }
        let modes = self.mode_names();
        for (mode, &height) in &self.modes.climb_m {
            if !modes.contains(mode) {
                let listed: Vec<&str> = modes.iter().map(|m| m.as_str()).collect();
                return Some((
                    "modes.climb_m",
                    format!(
                        "`{mode}` is not one of the modes ({}); expected a climb height per listed mode",
                        listed.join(", ")
                    ),
                ));
            }
            if !(height.is_finite() && height >= 0.0) {
                return Some((
                    "modes.climb_m",
                    format!("{mode}: found {height}, expected a step height >= 0 (m)"),
                ));
            }
        }
        if !c.base_t_camera.to_tum().is_valid() {
            return Some((
                "camera.base_T_camera.quaternion_xyzw",
                "expected a unit quaternion".into(),
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_file_is_read_and_a_bad_one_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("robot.toml");
        let read = |text: &str| {
            std::fs::write(&path, text).unwrap();
            Robot::read(&path).map_err(|e| e.to_string())
        };
        let full = "[robot]\nmass_kg = 3.0\nwidth_m = 0.34\nlength_m = 0.7\nheight_m = 0.33\nbase_height_m = 0.08\n";
        let robot = read(full).unwrap();
        assert_eq!((robot.mass_kg, robot.base_height_m), (3.0, 0.08));
        let partial = read("[robot]\nmass_kg = 3.0\n").unwrap_err();
        assert!(
            partial.contains("robot.toml: [robot]: missing field"),
            "{partial}"
        );
        assert!(partial.contains("expected mass_kg, width_m"), "{partial}");
        let none = read("[camera]\nwidth = 1\n").unwrap_err();
        assert!(
            none.contains("robot.toml: [robot]: no [robot] table"),
            "{none}"
        );
    }
}
