//! `cotnav ingest tum`: a TUM RGB-D benchmark layout (`rgb.txt`, `depth.txt` listing
//! `timestamp file` lines, `groundtruth.txt` of camera poses `timestamp tx ty tz qx qy qz qw`,
//! 16-bit depth PNGs at 5000 units per metre) plus a battery CSV, into a dataset v1 folder.

use super::bag_ingest::{repeated_counts, IngestSummary};
use super::keyframes::{none_chosen, read_tum, select, sort_by_stamp, KeyframeRules};
use super::output::{check_camera, commit_dataset, stage};
use super::rectify::{CalibratedCamera, Distortion, Intrinsics, Rectification};
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::csv_table::read_table;
use cotnav_data::dataset::Dataset;
use cotnav_data::error::{DataError, Result};
use cotnav_data::fusion::{keyframe_voxels, CloudFusion};
use cotnav_data::images::{read_gray16, read_rgb, write_gray16, write_rgb, Gray16Image};
use cotnav_data::pose::Pose;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::{DatasetSpec, Robot, FORMAT_VERSION};
use cotnav_data::trajectory::TrajectorySample;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Depth PNG units per metre of the TUM RGB-D benchmark.
pub const TUM_DEPTH_FACTOR: f64 = 5000.0;

/// fx, fy, cx, cy of the TUM RGB-D benchmark's ROS default calibration, for its 640x480 images.
pub const TUM_INTRINSICS: [f64; 4] = [525.0, 525.0, 319.5, 239.5];
/// The image size (width, height) [`TUM_INTRINSICS`] belong to.
pub const TUM_IMAGE_SIZE: (u32, u32) = (640, 480);

/// How to read a TUM folder.
#[derive(Debug, Clone)]
pub struct TumOptions {
    /// Battery log: a CSV with `timestamp,voltage_v,current_a[,speed_mps][,mode]` (cotnav's
    /// power.csv).
    pub power: PathBuf,
    /// Pinhole intrinsics fx, fy, cx, cy of the (registered) images; `None` takes
    /// [`TUM_INTRINSICS`], which only 640x480 images may.
    pub intrinsics: Option<[f64; 4]>,
    /// The lens distortion of the images (the freiburg1 and freiburg2 cameras' d0-d4 are
    /// plumb_bob's): each image is rectified into the pinhole camera of `intrinsics`; `None`
    /// takes the images as they are.
    pub distortion: Option<Distortion>,
    /// Depth PNG units per metre (5000 in the benchmark).
    pub depth_factor: f64,
    /// The camera's optical frame on the base: groundtruth.txt's camera poses become base poses.
    pub base_t_camera: Mounting,
    /// The robot's body.
    pub robot: Robot,
    /// Keyframe choice.
    pub rules: KeyframeRules,
    /// Valid depth range (m).
    pub min_depth_m: f64,
    /// Valid depth range (m).
    pub max_depth_m: f64,
    /// The robot's locomotion modes, the first being that of samples without a `mode` (empty:
    /// the single mode `drive`); the power CSV's optional `mode` column must name one of them.
    pub modes: Vec<cotnav_data::mode::Mode>,
}

/// A TUM `timestamp file` list (`rgb.txt`, `depth.txt`).
pub fn read_list(path: &Path) -> Result<Vec<(f64, PathBuf)>> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut parts = line.split_whitespace();
        let stamp = parts
            .next()
            .and_then(|t| t.parse::<f64>().ok())
            .filter(|t| t.is_finite());
        match (stamp, parts.next()) {
            (Some(t), Some(file)) => out.push((t, PathBuf::from(file))),
            _ => {
                return Err(DataError::format(
                    path,
                    format!("line {}", n + 1),
                    "`timestamp file`",
                ))
            }
        }
    }
    Ok(out)
}

/// Ingests the TUM folder `dir` into `out` (replacing it only if `replace`).
pub fn ingest_tum(
    dir: &Path,
    out: &Path,
    options: &TumOptions,
    replace: bool,
) -> Result<IngestSummary> {
    let rgb = read_list(&dir.join("rgb.txt"))?;
    let depth = read_list(&dir.join("depth.txt"))?;
    let mount = options.base_t_camera.pose();
    let inverse = Pose(mount.0.inverse());
    let mut trajectory: Vec<TrajectorySample> = read_tum(&dir.join("groundtruth.txt"))?
        .into_iter()
        .map(|s| TrajectorySample {
            timestamp: s.timestamp,
            world_t_base: s.world_t_base.compose(&inverse),
        })
        .collect();
    let repeated_poses = sort_by_stamp(&mut trajectory, |s| s.timestamp);
    let rows = read_table::<PowerSample>(
        &options.power,
        &["timestamp", "voltage_v", "current_a"],
        &["speed_mps", "mode"],
    )?;
    let lines: Vec<u64> = rows.iter().map(|r| r.line).collect();
    let values: Vec<PowerSample> = rows.iter().map(|r| r.value.clone()).collect();
    crate::modes::check_power_modes(&values, &lines, &options.modes, &options.power)?;
    if let Some(bad) = rows.iter().find(|r| {
        let p = &r.value;
        !(p.timestamp.is_finite() && p.voltage_v.is_finite() && p.current_a.is_finite())
    }) {
        return Err(DataError::format(
            &options.power,
            format!("line {}", bad.line),
            "finite timestamp, voltage_v and current_a",
        ));
    }
    let mut power: Vec<PowerSample> = rows.into_iter().map(|r| r.value).collect();
    let repeated_power = sort_by_stamp(&mut power, |p| p.timestamp);
    let rgb_stamps: Vec<f64> = rgb.iter().map(|r| r.0).collect();
    let depth_stamps: Vec<f64> = depth.iter().map(|d| d.0).collect();
    let (chosen, skipped) = select(
        &rgb_stamps,
        &depth_stamps,
        &trajectory,
        &mount,
        &options.rules,
    );
    let first = chosen
        .first()
        .ok_or_else(|| none_chosen(dir.join("rgb.txt"), "frames", &options.rules, &skipped))?;
    let probe_path = dir.join(&rgb[first.rgb].1);
    let probe = read_rgb(&probe_path, None)?;
    let [fx, fy, cx, cy] = match options.intrinsics {
        Some(given) => given,
        None if probe.dimensions() == TUM_IMAGE_SIZE => TUM_INTRINSICS,
        None => {
            return Err(DataError::format(
                probe_path,
                "image size",
                format!(
                    "found {}x{}; the TUM default intrinsics {TUM_INTRINSICS:?} are for {}x{} images: give --intrinsics fx,fy,cx,cy of this camera",
                    probe.width(),
                    probe.height(),
                    TUM_IMAGE_SIZE.0,
                    TUM_IMAGE_SIZE.1
                ),
            ))
        }
    };
    let camera = Camera {
        width: probe.width(),
        height: probe.height(),
        fx,
        fy,
        cx,
        cy,
        depth_scale: 0.001,
        min_depth_m: options.min_depth_m,
        max_depth_m: options.max_depth_m,
        base_t_camera: options.base_t_camera,
    };
    check_camera(
        dir,
        "--intrinsics",
        "fx,fy,cx,cy of the camera, and the size of its first image",
        &camera,
    )?;
    let calibrated = CalibratedCamera::monocular(
        camera.width,
        camera.height,
        Intrinsics { fx, fy, cx, cy },
        options.distortion,
    );
    let rectification = options
        .distortion
        .is_some()
        .then(|| Rectification::new(&calibrated));
    let (staged, keyframes) = stage(out, replace, &chosen)?;
    let root = staged.path().to_path_buf();
    let size = (camera.width, camera.height);
    let scale = 1000.0 / options.depth_factor;
    let mut fusion = CloudFusion::new();
    for (chunk, keys) in chosen.chunks(32).zip(keyframes.chunks(32)) {
        let voxels = chunk
            .par_iter()
            .zip(keys)
            .map(|(c, k)| {
                let image = read_rgb(&dir.join(&rgb[c.rgb].1), Some(size))?;
                let raw = read_gray16(&dir.join(&depth[c.depth].1), Some(size))?;
                let millimetres: Vec<u16> = raw
                    .as_raw()
                    .iter()
                    .map(|&v| camera.depth_raw(v as f64 * scale / 1000.0))
                    .collect();
                let depth_mm =
                    Gray16Image::from_raw(size.0, size.1, millimetres).expect("image size");
                let (image, depth_mm) = match &rectification {
                    Some(map) => (map.rgb(&image), map.depth(&depth_mm)),
                    None => (image, depth_mm),
                };
                write_rgb(&root.join(&k.rgb), &image)?;
                write_gray16(&root.join(&k.depth), &depth_mm)?;
                Ok(keyframe_voxels(
                    &camera,
                    &k.world_t_camera,
                    &depth_mm,
                    &image,
                    0.05,
                    (camera.width / 160).max(1),
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        for v in &voxels {
            fusion.add(v);
        }
    }
    let dataset = Dataset {
        root: root.clone(),
        spec: DatasetSpec {
            format_version: FORMAT_VERSION,
            robot: options.robot.clone(),
            camera,
            depth: Default::default(),
            modes: crate::modes::modes_info(&options.modes),
        },
        keyframes,
        trajectory,
        power,
    };
    commit_dataset(staged, &dataset, &fusion.into_cloud())?;
    let messages = [
        ("rgb.txt", rgb.len()),
        ("depth.txt", depth.len()),
        ("groundtruth.txt", dataset.trajectory.len()),
        ("power", dataset.power.len()),
    ]
    .into_iter()
    .map(|(k, n)| (k.to_string(), n as u64))
    .collect();
    Ok(IngestSummary {
        messages,
        keyframes: dataset.keyframes.len(),
        skipped,
        repeated: repeated_counts(repeated_poses, repeated_power),
        bytes: 0,
        rectified_shift_px: rectification.map(|_| calibrated.largest_shift_px()),
        mounts_from_tf: Vec::new(),
    })
}
