//! A dataset folder, version 1 (docs/architecture.md §Dataset directory): opening it with every table
//! parsed and validated, and writing its tables.

use crate::check::{self, Problem};
use crate::csv_table::write_table;
use crate::error::{DataError, Result};
use crate::images::{self, Gray16Image, RgbImage};
use crate::keyframe::{Keyframe, KeyframeRow, KEYFRAME_COLUMNS};
use crate::power::{PowerSample, POWER_COLUMNS};
use crate::spec::DatasetSpec;
pub use crate::tables::{files, RawTables};
use crate::trajectory::{TrajectoryRow, TrajectorySample, TRAJECTORY_COLUMNS};
use crate::PointCloud;
use std::path::{Path, PathBuf};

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
            power: raw.power.into_iter().map(|r| r.value).collect(),
            spec: raw.spec,
        })
    }

    /// Writes `dataset.toml` and the three tables into `root` (images are written by whoever
    /// made them).
    pub fn write_tables(&self, root: &Path) -> Result<()> {
        self.spec.write(&root.join(files::SPEC))?;
        write_table(
            &root.join(files::KEYFRAMES),
            &KEYFRAME_COLUMNS,
            self.keyframes.iter().map(KeyframeRow::from_keyframe),
        )?;
        write_table(
            &root.join(files::TRAJECTORY),
            &TRAJECTORY_COLUMNS,
            self.trajectory.iter().map(TrajectoryRow::from_sample),
        )?;
        write_table(&root.join(files::POWER), &POWER_COLUMNS, &self.power)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Mounting};
    use crate::csv_table::{read_table, Line};
    use crate::images::{read_gray16, read_gray8, read_rgb, write_gray16, write_gray8, write_rgb};
    use crate::power::{POWER_COLUMNS, POWER_OPTIONAL_COLUMNS};
    use crate::spec::{Robot, FORMAT_VERSION};
    use crate::Pose;
    use nalgebra::{UnitQuaternion, Vector3};

    fn spec() -> DatasetSpec {
        DatasetSpec {
            format_version: FORMAT_VERSION,
            robot: Robot {
                mass_kg: 3.0,
                width_m: 0.34,
                length_m: 0.7,
                height_m: 0.33,
                base_height_m: 0.08,
            },
            camera: Camera {
                width: 4,
                height: 3,
                fx: 2.5,
                fy: 2.5,
                cx: 1.5,
                cy: 1.0,
                depth_scale: 0.001,
                min_depth_m: 0.3,
                max_depth_m: 10.0,
                base_t_camera: Mounting::looking_forward([0.2, 0.0, 0.6], 0.3),
            },
            depth: Default::default(),
            modes: Default::default(),
        }
    }

    fn pose(i: f64) -> Pose {
        Pose::new(
            Vector3::new(i * 0.3, -i * 0.1, 0.1 + i * 1e-3),
            UnitQuaternion::from_euler_angles(0.01 * i, -0.02, 0.3 * i),
        )
    }

    #[test]
    fn tables_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let dataset = Dataset {
            root: dir.path().to_path_buf(),
            spec: spec(),
            keyframes: (0..3)
                .map(|i| Keyframe::with_default_paths(i + 1, 10.0 + i as f64 / 3.0, pose(i as f64)))
                .collect(),
            trajectory: (0..40)
                .map(|i| TrajectorySample {
                    timestamp: 9.9 + i as f64 / 30.0,
                    world_t_base: pose(i as f64 / 10.0),
                })
                .collect(),
            power: (0..10)
                .map(|i| PowerSample {
                    timestamp: 10.0 + i as f64 * 0.02,
                    voltage_v: 16.5 - i as f64 * 1e-3,
                    current_a: 1.25 + i as f64 * 0.1,
                    speed_mps: Some(0.8),
                    mode: None,
                })
                .collect(),
        };
        dataset.write_tables(dir.path()).unwrap();
        let raw = RawTables::read(dir.path()).unwrap();
        assert_eq!(raw.spec, dataset.spec);
        assert_eq!(raw.keyframes[2].line, 4, "rows are numbered by file line");
        let back: Vec<Keyframe> = raw
            .keyframes
            .iter()
            .map(|r| r.value.to_keyframe())
            .collect();
        assert_eq!(back.len(), dataset.keyframes.len());
        for (a, b) in back.iter().zip(&dataset.keyframes) {
            assert_eq!(
                (a.id, a.timestamp, &a.rgb, &a.depth),
                (b.id, b.timestamp, &b.rgb, &b.depth)
            );
            assert_eq!(a.world_t_camera.to_tum(), b.world_t_camera.to_tum());
        }
        let trajectory: Vec<_> = raw.trajectory.iter().map(|r| r.value.to_sample()).collect();
        assert_eq!(trajectory.len(), dataset.trajectory.len());
        for (a, b) in trajectory.iter().zip(&dataset.trajectory) {
            assert_eq!(a.timestamp, b.timestamp);
            assert_eq!(a.world_t_base.to_tum(), b.world_t_base.to_tum());
        }
        let power: Vec<_> = raw.power.iter().map(|r| r.value.clone()).collect();
        assert_eq!(power, dataset.power);
        let opened = Dataset::open(dir.path()).unwrap();
        assert_eq!(opened.keyframes.len(), 3);
    }

    #[test]
    fn power_without_speed_column_reads_as_none() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("power.csv");
        std::fs::write(&path, "timestamp,voltage_v,current_a\n1.0,16.0,2.0\n").unwrap();
        let rows: Vec<Line<PowerSample>> =
            read_table(&path, &POWER_COLUMNS, &POWER_OPTIONAL_COLUMNS).unwrap();
        assert_eq!(rows[0].value.speed_mps, None);
        assert_eq!(rows[0].value.power_w(), 32.0);
    }

    #[test]
    fn a_table_without_rows_keeps_its_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("power.csv");
        write_table(&path, &POWER_COLUMNS, Vec::<PowerSample>::new()).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "timestamp,voltage_v,current_a\n"
        );
        let rows: Vec<Line<PowerSample>> =
            read_table(&path, &POWER_COLUMNS, &POWER_OPTIONAL_COLUMNS).unwrap();
        assert!(rows.is_empty());
    }

    #[test]
    fn a_missing_column_is_named_with_the_expected_header() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("power.csv");
        std::fs::write(&path, "timestamp,volts,current_a\n1.0,16.0,2.0\n").unwrap();
        let err =
            read_table::<PowerSample>(&path, &POWER_COLUMNS, &POWER_OPTIONAL_COLUMNS).unwrap_err();
        let message = err.to_string();
        assert!(
            message.contains("power.csv: line 1 (header): missing column `voltage_v`"),
            "{message}"
        );
    }

    #[test]
    fn a_malformed_number_names_its_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("power.csv");
        std::fs::write(
            &path,
            "timestamp,voltage_v,current_a\n1.0,16.0,2.0\n1.1,sixteen,2.0\n",
        )
        .unwrap();
        let err =
            read_table::<PowerSample>(&path, &POWER_COLUMNS, &POWER_OPTIONAL_COLUMNS).unwrap_err();
        let message = err.to_string();
        assert!(message.contains("line 3, field `voltage_v`"), "{message}");
    }

    #[test]
    fn images_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = RgbImage::from_fn(4, 3, |x, y| image::Rgb([x as u8 * 60, y as u8 * 80, 7]));
        let depth = Gray16Image::from_fn(4, 3, |x, y| {
            image::Luma([x as u16 * 1000 + y as u16 * 7 + 300])
        });
        let class = image::GrayImage::from_fn(4, 3, |x, y| image::Luma([(x + y) as u8]));
        write_rgb(&dir.path().join("a.png"), &rgb).unwrap();
        write_gray16(&dir.path().join("b.png"), &depth).unwrap();
        write_gray8(&dir.path().join("c.png"), &class).unwrap();
        assert_eq!(
            read_rgb(&dir.path().join("a.png"), Some((4, 3))).unwrap(),
            rgb
        );
        assert_eq!(
            read_gray16(&dir.path().join("b.png"), Some((4, 3))).unwrap(),
            depth
        );
        assert_eq!(
            read_gray8(&dir.path().join("c.png"), Some((4, 3))).unwrap(),
            class
        );
        let wrong = read_gray16(&dir.path().join("b.png"), Some((5, 3)))
            .unwrap_err()
            .to_string();
        assert!(
            wrong.contains("found 4x3 (width x height), expected 5x3"),
            "{wrong}"
        );
        let typed = read_gray16(&dir.path().join("a.png"), None)
            .unwrap_err()
            .to_string();
        assert!(typed.contains("expected 16-bit greyscale"), "{typed}");
    }

    #[test]
    fn cloud_round_trips_with_and_without_colour() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cloud.ply");
        let coloured = PointCloud {
            points: vec![[0.5, -1.25, 3.0], [1e-3, 2.0, -0.5]],
            colors: Some(vec![[255, 0, 7], [1, 2, 3]]),
        };
        coloured.write(&path).unwrap();
        let header = std::fs::read(&path).unwrap();
        assert!(header.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
        assert_eq!(PointCloud::read(&path).unwrap(), coloured);
        let plain = PointCloud {
            points: coloured.points.clone(),
            colors: None,
        };
        plain.write(&path).unwrap();
        assert_eq!(PointCloud::read(&path).unwrap(), plain);
    }
}
