//! What recordings share on their way to a dataset: poses from TUM files, interpolation of the
//! base trajectory, and the RTAB-Map-style keyframe choice (a new keyframe every `distance_m` of
//! camera travel or `angle_deg` of rotation, among RGB frames with a depth image within
//! `max_gap_s` and a pose).

use cotnav_data::error::{DataError, Result};
use cotnav_data::pose::Pose;
use cotnav_data::trajectory::TrajectorySample;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::collections::BTreeMap;
use std::path::Path;

/// When an RGB frame becomes a keyframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyframeRules {
    /// Camera travel since the last keyframe (m).
    pub distance_m: f64,
    /// Camera rotation since the last keyframe (degrees).
    pub angle_deg: f64,
    /// Largest RGB-to-depth stamp difference (s).
    pub max_gap_s: f64,
}

/// A chosen keyframe: its RGB and depth frame indices, stamp and camera pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chosen {
    /// Index of the RGB frame (in recording order).
    pub rgb: usize,
    /// Index of the depth frame associated with it.
    pub depth: usize,
    /// The RGB stamp (s).
    pub stamp: f64,
    /// world_T_camera.
    pub pose: Pose,
}

/// The pose at `t` interpolated in `trajectory` (sorted), if inside it.
pub fn pose_at(trajectory: &[TrajectorySample], t: f64) -> Option<Pose> {
    let i = trajectory.partition_point(|s| s.timestamp < t);
    if i == trajectory.len() {
        return None;
    }
    let b = &trajectory[i];
    if i == 0 {
        return (b.timestamp == t).then_some(b.world_t_base);
    }
    let a = &trajectory[i - 1];
    let f = (t - a.timestamp) / (b.timestamp - a.timestamp);
    Some(Pose(a.world_t_base.0.lerp_slerp(&b.world_t_base.0, f)))
}

/// The pose of a position and an orientation quaternion (x, y, z, w), as ROS messages and TUM
/// files give them (the quaternion normalised), or what is wrong with them: a position that is
/// not finite, or a quaternion that is not or is zero (as a source that has no orientation
/// yet may publish it), which no rotation normalises to.
pub fn pose_of(position: [f64; 3], orientation: [f64; 4]) -> std::result::Result<Pose, String> {
    let [x, y, z, w] = orientation;
    let quaternion = Quaternion::new(w, x, y, z);
    if !position.iter().all(|v| v.is_finite()) {
        return Err(format!("position {position:?}; expected finite metres"));
    }
    let norm = quaternion.norm();
    if !(norm.is_finite() && norm > 1e-6) {
        return Err(format!(
            "orientation {orientation:?} (x, y, z, w); expected a rotation quaternion, not zero"
        ));
    }
    Ok(Pose(Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_quaternion(quaternion),
    )))
}

/// Sorts `samples` by `stamp` and drops each that repeats the stamp of the one before it (a
/// message recorded twice, or a source publishing one reading twice), keeping the first;
/// returns how many were dropped. dataset v1's tables need strictly increasing stamps.
pub fn sort_by_stamp<T>(samples: &mut Vec<T>, stamp: impl Fn(&T) -> f64) -> u64 {
    samples.sort_by(|a, b| stamp(a).total_cmp(&stamp(b)));
    let before = samples.len();
    samples.dedup_by(|later, earlier| stamp(later) == stamp(earlier));
    (before - samples.len()) as u64
}

/// Reads a TUM pose file (`timestamp tx ty tz qx qy qz qw` per line, `#` comments).
pub fn read_tum(path: &Path) -> Result<Vec<TrajectorySample>> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    let mut samples = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|s| s.parse().ok())
            .collect();
        if v.len() != 8 || v.iter().any(|x| !x.is_finite()) {
            return Err(DataError::format(
                path,
                format!("line {}", n + 1),
                "8 numbers: timestamp tx ty tz qx qy qz qw",
            ));
        }
        let world_t_base = pose_of([v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]])
            .map_err(|why| DataError::format(path, format!("line {}", n + 1), why))?;
        samples.push(TrajectorySample {
            timestamp: v[0],
            world_t_base,
        });
    }
    Ok(samples)
}

/// The error of a recording where [`select`] chose nothing: at `path`, `at`, with the count of
/// frames skipped by each reason.
pub fn none_chosen(
    path: impl AsRef<Path>,
    at: impl Into<String>,
    rules: &KeyframeRules,
    skipped: &BTreeMap<String, u64>,
) -> DataError {
    let why: Vec<String> = skipped
        .iter()
        .map(|(why, n)| format!("{n} skipped: {why}"))
        .collect();
    DataError::format(
        path,
        at,
        format!(
            "at least one RGB frame with a depth image within --max-gap {} s and a pose ({})",
            rules.max_gap_s,
            why.join("; ")
        ),
    )
}

/// Chooses keyframes among RGB frames (`rgb` stamps, any order) with the depth frames `depth`,
/// the base poses `trajectory` (sorted) and the camera mounting `mount`; returns them in stamp
/// order and the count of frames skipped by reason.
pub fn select(
    rgb: &[f64],
    depth: &[f64],
    trajectory: &[TrajectorySample],
    mount: &Pose,
    rules: &KeyframeRules,
) -> (Vec<Chosen>, BTreeMap<String, u64>) {
    let mut depth_sorted: Vec<(f64, usize)> =
        depth.iter().enumerate().map(|(i, &t)| (t, i)).collect();
    depth_sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut order: Vec<usize> = (0..rgb.len()).collect();
    order.sort_by(|&a, &b| rgb[a].total_cmp(&rgb[b]));
    let mut chosen: Vec<Chosen> = Vec::new();
    let mut skipped = BTreeMap::new();
    let mut skip = |why: &str| *skipped.entry(why.to_string()).or_insert(0) += 1;
    for i in order {
        let t = rgb[i];
        // dataset v1's keyframes need strictly increasing stamps: a frame recorded twice is
        // one keyframe.
        if chosen.last().is_some_and(|last| last.stamp == t) {
            skip("repeating the stamp of the keyframe before");
            continue;
        }
        let j = depth_sorted.partition_point(|d| d.0 < t);
        let nearest = [j.wrapping_sub(1), j]
            .into_iter()
            .filter_map(|k| depth_sorted.get(k))
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()));
        let Some(&(_, depth_index)) = nearest.filter(|d| (d.0 - t).abs() <= rules.max_gap_s) else {
            skip("no depth image within the gap");
            continue;
        };
        let Some(base) = pose_at(trajectory, t) else {
            skip("outside the pose log");
            continue;
        };
        let pose = base.compose(mount);
        if let Some(last) = chosen.last() {
            let moved = (pose.translation() - last.pose.translation()).norm();
            let turned = last.pose.0.rotation.angle_to(&pose.0.rotation).to_degrees();
            if moved < rules.distance_m && turned < rules.angle_deg {
                skip("closer than the keyframe distance and angle");
                continue;
            }
        }
        chosen.push(Chosen {
            rgb: i,
            depth: depth_index,
            stamp: t,
            pose,
        });
    }
    (chosen, skipped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_sorted_by_stamp_and_a_repeated_stamp_keeps_its_first_sample() {
        let mut samples = vec![(2.0, 'a'), (1.0, 'b'), (2.0, 'c'), (3.0, 'd'), (1.0, 'e')];
        assert_eq!(sort_by_stamp(&mut samples, |s| s.0), 2);
        assert_eq!(samples, [(1.0, 'b'), (2.0, 'a'), (3.0, 'd')]);
    }

    #[test]
    fn a_frame_recorded_twice_is_one_keyframe() {
        let still = pose_of([0.0; 3], [0.0, 0.0, 0.0, 1.0]).unwrap();
        let trajectory: Vec<TrajectorySample> = [0.0, 1.0]
            .map(|timestamp| TrajectorySample {
                timestamp,
                world_t_base: still,
            })
            .into();
        let stamps = [0.1, 0.2, 0.2, 0.3];
        let every_frame = KeyframeRules {
            distance_m: 0.0,
            angle_deg: 0.0,
            max_gap_s: 0.01,
        };
        let (chosen, skipped) = select(&stamps, &stamps, &trajectory, &still, &every_frame);
        let kept: Vec<(usize, f64)> = chosen.iter().map(|c| (c.rgb, c.stamp)).collect();
        assert_eq!(kept, [(0, 0.1), (1, 0.2), (3, 0.3)]);
        assert_eq!(
            skipped,
            BTreeMap::from([("repeating the stamp of the keyframe before".to_string(), 1)])
        );
    }

    #[test]
    fn a_pose_is_normalised_and_one_without_a_rotation_is_refused_by_line() {
        // A quaternion of norm 2 is the same rotation as its unit quaternion.
        let pose = pose_of([1.0, 2.0, 3.0], [0.0, 0.0, 2.0_f64.sqrt(), 2.0_f64.sqrt()]).unwrap();
        let turned = pose.0.rotation.angle() - std::f64::consts::FRAC_PI_2;
        assert!(turned.abs() < 1e-12, "{turned}");
        assert_eq!(pose.translation().x, 1.0);
        assert!(pose_of([f64::INFINITY, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
            .unwrap_err()
            .contains("expected finite metres"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.txt");
        std::fs::write(
            &path,
            "0.0 0 0 0 0 0 0 1\n# no fix yet\n0.1 0 0 0 0 0 0 0\n",
        )
        .unwrap();
        let err = read_tum(&path).unwrap_err().to_string();
        assert!(
            err.ends_with(
                "poses.txt: line 3: orientation [0.0, 0.0, 0.0, 0.0] (x, y, z, w); expected a \
                 rotation quaternion, not zero"
            ),
            "{err}"
        );
    }
}
