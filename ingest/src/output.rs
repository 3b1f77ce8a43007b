//! The output of an ingest: a staged folder with `rgb/` and `depth/` and the keyframes numbered
//! from 1; at the end the tables, `dataset.toml` and `cloud.ply`, and the rename into place.

use super::keyframes::Chosen;
use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::camera::Camera;
use cotnav_data::check::check_tables;
use cotnav_data::cloud::PointCloud;
use cotnav_data::dataset::{files, Dataset};
use cotnav_data::error::{DataError, Result};
use cotnav_data::keyframe::Keyframe;
use std::path::Path;

/// Refuses, before anything is written, a camera whose dataset could not be opened:
/// intrinsics no projection can use (named as read at `intrinsics_from` of `path`, `hint` saying
/// where they come from) or a depth range that cannot be right (`--min-depth`, `--max-depth`).
pub fn check_camera(path: &Path, intrinsics_from: &str, hint: &str, camera: &Camera) -> Result<()> {
    if let Some((field, expected)) = camera.first_invalid_intrinsic() {
        return Err(DataError::format(
            path,
            intrinsics_from,
            format!("{field}: {expected} ({hint})"),
        ));
    }
    if let Some((field, expected)) = camera.first_invalid_depth_range() {
        return Err(DataError::format(
            path,
            format!(
                "--min-depth {} --max-depth {}",
                camera.min_depth_m, camera.max_depth_m
            ),
            format!("{field}: {expected}"),
        ));
    }
    Ok(())
}

/// A staged folder for `out` (replacing it only if `replace`) and the keyframes of `chosen`,
/// with their images at the conventional paths.
pub fn stage(out: &Path, replace: bool, chosen: &[Chosen]) -> Result<(StagedDir, Vec<Keyframe>)> {
    let staged = StagedDir::create(out, Existing::from_force(replace), "cotnav ingest")?;
    for dir in ["rgb", "depth"] {
        let path = staged.path().join(dir);
        std::fs::create_dir_all(&path).map_err(|e| DataError::io(&path, e))?;
    }
    let keyframes = chosen
        .iter()
        .enumerate()
        .map(|(n, c)| Keyframe::with_default_paths(n as u32 + 1, c.stamp, c.pose))
        .collect();
    Ok((staged, keyframes))
}

/// Writes `dataset`'s tables and `cloud` into the staged folder and commits it, unless the
/// tables have a problem `cotnav check` would report: then nothing is committed.
pub fn commit_dataset(staged: StagedDir, dataset: &Dataset, cloud: &PointCloud) -> Result<()> {
    let root = staged.path().to_path_buf();
    dataset.write_tables(&root)?;
    let problems = check_tables(&root);
    if !problems.is_empty() {
        let listed: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
        return Err(DataError::format(
            staged.target(),
            "the dataset it would write",
            format!(
                "tables that `cotnav check` accepts, found {} problem(s), so nothing was \
                 written: {}",
                problems.len(),
                listed.join("; ")
            ),
        ));
    }
    cloud.write(&root.join(files::CLOUD))?;
    staged.commit()?;
    Ok(())
}
