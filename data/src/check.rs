//! `cotnav check`: every problem of a dataset folder, each naming the file, the line or field,
//! and what was expected (docs/architecture.md §Dataset directory).

use crate::csv_table::Line;
use crate::error::DataError;
use crate::images;
use crate::pose::{TumPose, UNIT_QUATERNION_TOLERANCE};
use crate::tables::{files, RawTables};
use rayon::prelude::*;
use std::fmt;
use std::path::{Path, PathBuf};

/// One thing wrong with a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The file, relative to the dataset folder.
    pub file: PathBuf,
    /// Where in it: `line 12, field qw`, `image size`, ...
    pub at: String,
    /// What was found and what was expected.
    pub expected: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.file.display(), self.at, self.expected)
    }
}

impl Problem {
    fn new(file: impl Into<PathBuf>, at: impl Into<String>, expected: impl Into<String>) -> Self {
        Problem {
            file: file.into(),
            at: at.into(),
            expected: expected.into(),
        }
    }

    fn from_error(root: &Path, error: DataError) -> Self {
        match error {
            DataError::Format { path, at, expected } => {
                Problem::new(relative(root, &path), at, expected)
            }
            DataError::Io { path, error } => Problem::new(
                relative(root, &path),
                "file",
                format!("cannot be read: {error}"),
            ),
        }
    }
}

fn relative(root: &Path, path: &Path) -> PathBuf {
    path.strip_prefix(root).unwrap_or(path).to_path_buf()
}

/// Every problem of the dataset in `root`: tables, images, ground truth and the cloud.
pub fn check_dataset(root: &Path) -> Vec<Problem> {
    let (raw, mut problems) = read_and_check_tables(root);
    if let Some(raw) = &raw {
        problems.extend(image_problems(root, raw));
    }
    if let Err(e) = crate::PointCloud::read(&root.join(files::CLOUD)) {
        problems.push(Problem::from_error(root, e));
    }
    problems
}

/// The problems of the dataset in `root` that its tables alone show (`dataset.toml`, the CSV
/// tables and their rows), without reading an image: what a writer checks before it commits.
pub fn check_tables(root: &Path) -> Vec<Problem> {
    read_and_check_tables(root).1
}

/// The tables of `root` where they could be read, and the problems of reading and of checking
/// them.
fn read_and_check_tables(root: &Path) -> (Option<RawTables>, Vec<Problem>) {
    let (raw, errors) = RawTables::read_all(root);
    let mut problems: Vec<Problem> = errors
        .into_iter()
        .map(|e| Problem::from_error(root, e))
        .collect();
    if let Some(raw) = &raw {
        problems.extend(camera_problems(&raw.spec.camera));
        problems.extend(table_problems(raw));
    }
    (raw, problems)
}

/// Problems of `dataset.toml`'s `[camera]`: positive focal lengths, and a principal point inside
/// the image (intrinsics of another image size, such as TUM's 640x480 default on smaller
/// images, put it outside and every label after it would be wrong).
pub fn camera_problems(camera: &crate::Camera) -> Vec<Problem> {
    let mut problems = Vec::new();
    for (field, value) in [("fx", camera.fx), ("fy", camera.fy)] {
        if !(value.is_finite() && value > 0.0) {
            problems.push(Problem::new(
                files::SPEC,
                format!("[camera] {field}"),
                format!("found {value}; expected a positive focal length in pixels"),
            ));
        }
    }
    for (field, value, side, name) in [
        ("cx", camera.cx, camera.width, "width"),
        ("cy", camera.cy, camera.height, "height"),
    ] {
        if !(value.is_finite() && value >= 0.0 && value <= side as f64) {
            problems.push(Problem::new(
                files::SPEC,
                format!("[camera] {field}"),
                format!(
                    "found {value}, outside the image's {name} of {side} px; expected the principal point inside the image (intrinsics of this image size)"
                ),
            ));
        }
    }
    problems
}

/// Problems of the tables alone: timestamps, poses, battery values and time coverage.
pub fn table_problems(raw: &RawTables) -> Vec<Problem> {
    let mut problems = Vec::new();
    let kf = files::KEYFRAMES;
    let tr = files::TRAJECTORY;
    let pw = files::POWER;
    if raw.keyframes.is_empty() {
        problems.push(Problem::new(
            kf,
            "file",
            "no keyframe rows; expected at least one",
        ));
    }
    if raw.trajectory.len() < 2 {
        problems.push(Problem::new(
            tr,
            "file",
            "fewer than 2 rows; expected a trajectory",
        ));
    }
    if raw.power.len() < 2 {
        problems.push(Problem::new(
            pw,
            "file",
            "fewer than 2 rows; expected a battery log",
        ));
    }
    monotonic(
        kf,
        raw.keyframes.iter().map(|r| (r.line, r.value.timestamp)),
        &mut problems,
    );
    monotonic(
        tr,
        raw.trajectory.iter().map(|r| (r.line, r.value.timestamp)),
        &mut problems,
    );
    monotonic(
        pw,
        raw.power.iter().map(|r| (r.line, r.value.timestamp)),
        &mut problems,
    );
    for row in &raw.keyframes {
        pose_problems(kf, row.line, &row.value.tum(), &mut problems);
    }
    for row in &raw.trajectory {
        pose_problems(tr, row.line, &row.value.tum(), &mut problems);
    }
    let mut ids = std::collections::HashMap::new();
    for row in &raw.keyframes {
        if let Some(first) = ids.insert(row.value.id, row.line) {
            problems.push(Problem::new(
                kf,
                format!("line {}, field id", row.line),
                format!(
                    "id {} repeats line {first}; expected unique ids",
                    row.value.id
                ),
            ));
        }
    }
    let modes = raw.spec.mode_names();
    for row in &raw.power {
        battery_problems(row, &mut problems);
        if let Some(mode) = row.value.mode.as_ref().filter(|m| !modes.contains(m)) {
            let listed: Vec<String> = modes.iter().map(|m| m.to_string()).collect();
            problems.push(Problem::new(
                pw,
                format!("line {}, field mode", row.line),
                format!(
                    "mode `{mode}` is not one of dataset.toml's modes ({}); expected one of them, or a [modes] names list that has it",
                    listed.join(", ")
                ),
            ));
        }
    }
    if let (Some(first), Some(last)) = (raw.trajectory.first(), raw.trajectory.last()) {
        let (t0, t1) = (first.value.timestamp, last.value.timestamp);
        for row in &raw.keyframes {
            let t = row.value.timestamp;
            if t < t0 || t > t1 {
                problems.push(Problem::new(
                    kf,
                    format!("line {}, field timestamp", row.line),
                    format!(
                        "{t} lies outside the trajectory's time span [{t0}, {t1}] of {tr}; expected a keyframe during the drive"
                    ),
                ));
            }
        }
    }
    problems
}

fn monotonic(file: &str, times: impl Iterator<Item = (u64, f64)>, problems: &mut Vec<Problem>) {
    let mut previous: Option<(u64, f64)> = None;
    for (line, t) in times {
        if !t.is_finite() {
            problems.push(Problem::new(
                file,
                format!("line {line}, field timestamp"),
                format!("found {t}; expected a finite time in seconds"),
            ));
            continue;
        }
        if let Some((prev_line, prev)) = previous {
            if t <= prev {
                problems.push(Problem::new(
                    file,
                    format!("line {line}, field timestamp"),
                    format!(
                        "{t} is not after {prev} on line {prev_line}; expected strictly increasing timestamps"
                    ),
                ));
            }
        }
        previous = Some((line, t));
    }
}

fn pose_problems(file: &str, line: u64, pose: &TumPose, problems: &mut Vec<Problem>) {
    let translation = [("tx", pose.tx), ("ty", pose.ty), ("tz", pose.tz)];
    for (field, value) in translation {
        if !value.is_finite() {
            problems.push(Problem::new(
                file,
                format!("line {line}, field {field}"),
                format!("found {value}; expected a finite position in metres"),
            ));
        }
    }
    let norm = pose.quaternion_norm();
    if !norm.is_finite() || (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
        problems.push(Problem::new(
            file,
            format!("line {line}, fields qx,qy,qz,qw"),
            format!(
                "quaternion norm is {norm}; expected a unit quaternion (norm 1 within {UNIT_QUATERNION_TOLERANCE})"
            ),
        ));
    }
}

fn battery_problems(row: &Line<crate::PowerSample>, problems: &mut Vec<Problem>) {
    let pw = files::POWER;
    let s = &row.value;
    if !(s.voltage_v.is_finite() && s.voltage_v > 0.0) {
        problems.push(Problem::new(
            pw,
            format!("line {}, field voltage_v", row.line),
            format!("found {}; expected a positive, finite voltage", s.voltage_v),
        ));
    }
    if !(s.current_a.is_finite() && s.current_a >= 0.0) {
        problems.push(Problem::new(
            pw,
            format!("line {}, field current_a", row.line),
            format!(
                "found {}; expected a finite current >= 0 (positive while drawing power)",
                s.current_a
            ),
        ));
    }
    if let Some(v) = s.speed_mps {
        if !(v.is_finite() && v >= 0.0) {
            problems.push(Problem::new(
                pw,
                format!("line {}, field speed_mps", row.line),
                format!("found {v}; expected a finite speed >= 0"),
            ));
        }
    }
}

/// Problems of the keyframes' images and of `gt/`: missing files, undecodable data, wrong size
/// or type.
pub fn image_problems(root: &Path, raw: &RawTables) -> Vec<Problem> {
    let size = (raw.spec.camera.width, raw.spec.camera.height);
    let gt_dir = root.join(files::GT);
    let has_gt = gt_dir.is_dir();
    raw.keyframes
        .par_iter()
        .flat_map_iter(|row| {
            let k = &row.value;
            let mut found = Vec::new();
            let mut image = |rel: &Path, field: &str, kind: Kind| {
                let path = root.join(rel);
                if !path.is_file() {
                    found.push(Problem::new(
                        files::KEYFRAMES,
                        format!("line {}, field {field}", row.line),
                        format!(
                            "{} does not exist; expected {}",
                            rel.display(),
                            kind.describe()
                        ),
                    ));
                    return;
                }
                let result = match kind {
                    Kind::Rgb => images::read_rgb(&path, Some(size)).map(|_| ()),
                    Kind::Depth | Kind::Cot => images::read_gray16(&path, Some(size)).map(|_| ()),
                };
                if let Err(e) = result {
                    found.push(Problem::from_error(root, e));
                }
            };
            image(Path::new(&k.rgb), "rgb", Kind::Rgb);
            image(Path::new(&k.depth), "depth", Kind::Depth);
            if has_gt {
                let rel = PathBuf::from(files::GT).join(format!("{:06}.png", k.id));
                image(&rel, "id (gt image)", Kind::Cot);
            }
            found
        })
        .collect()
}

#[derive(Clone, Copy)]
enum Kind {
    Rgb,
    Depth,
    Cot,
}

impl Kind {
    fn describe(self) -> &'static str {
        match self {
            Kind::Rgb => "an 8-bit RGB PNG",
            Kind::Depth => "a 16-bit depth PNG",
            Kind::Cot => "a 16-bit COT PNG",
        }
    }
}
