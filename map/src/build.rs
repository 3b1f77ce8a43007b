//! Building the global map (paper §III-G): keyframes in order, in chunks whose local BEVs are
//! projected in parallel (rayon) and merged in keyframe order, so the map is the same on any
//! number of threads and memory stays bounded by the map, not the keyframe count.

use crate::cot_map::CotMap;
use crate::local_bev::LocalBev;
use cotnav_data::camera::Camera;
use cotnav_data::error::Result;
use cotnav_data::frame::Frame;
use cotnav_data::images::{decode_cot, read_gray16};
use cotnav_data::pose::Pose;
use cotnav_data::Dataset;
use rayon::prelude::*;
use std::path::Path;

/// Keyframes per chunk: enough to keep every core busy, few enough to bound memory.
pub const CHUNK: usize = 32;

/// The frames of a chunk of keyframe indices, in order.
pub type FrameSource<'a> = dyn FnMut(&[usize]) -> Result<Vec<Frame>> + 'a;

/// Per-pixel COT (row-major, 0 = unknown) of a COT PNG (`labels/<set>/` or `gt/`).
pub fn read_cot_png(path: &Path, size: (u32, u32)) -> Result<Vec<f32>> {
    let image = read_gray16(path, Some(size))?;
    Ok(image
        .as_raw()
        .iter()
        .map(|&v| decode_cot(v).unwrap_or(0.0) as f32)
        .collect())
}

/// Per-pixel metric depth of keyframe `k` of `dataset` (0 = no return).
pub fn read_depth(dataset: &Dataset, k: usize) -> Result<Vec<f32>> {
    let camera = &dataset.spec.camera;
    let depth = dataset.read_depth(&dataset.keyframes[k])?;
    Ok(depth
        .as_raw()
        .iter()
        .map(|&v| camera.depth_m(v).unwrap_or(0.0) as f32)
        .collect())
}

/// The map at `resolution` of keyframes seen by `camera` from `poses` (world_T_camera), points
/// above `ceiling_m` over the camera left out: `frames(chunk)` gives each chunk's frames (called
/// in order, one chunk at a time); `on_chunk(done)` reports progress.
pub fn build_map(
    camera: &Camera,
    poses: &[Pose],
    resolution: f64,
    ceiling_m: f64,
    frames: &mut FrameSource,
    on_chunk: &dyn Fn(usize),
) -> Result<CotMap> {
    let mut map = CotMap::new(resolution);
    let all: Vec<usize> = (0..poses.len()).collect();
    for chunk in all.chunks(CHUNK) {
        let frames = frames(chunk)?;
        let locals: Vec<LocalBev> = chunk
            .par_iter()
            .zip(frames.par_iter())
            .map(|(&k, f)| {
                LocalBev::project(camera, &poses[k], &f.cot, &f.depth, resolution, ceiling_m)
            })
            .collect();
        for local in &locals {
            map.merge(local);
        }
        on_chunk(chunk.last().map_or(0, |k| k + 1));
    }
    Ok(map)
}

/// The map of `dataset` from per-keyframe COT PNGs in `dir` (`gt/` or `labels/<set>/`).
pub fn map_from_pngs(
    dataset: &Dataset,
    dir: &Path,
    resolution: f64,
    on_chunk: &dyn Fn(usize),
) -> Result<CotMap> {
    let size = dataset.image_size();
    let mut frames = |chunk: &[usize]| {
        chunk
            .par_iter()
            .map(|&k| {
                let path = dir.join(format!("{}.png", dataset.keyframes[k].file_stem()));
                Ok(Frame {
                    cot: read_cot_png(&path, size)?,
                    depth: read_depth(dataset, k)?,
                })
            })
            .collect()
    };
    map_dataset(dataset, resolution, &mut frames, on_chunk)
}

/// The map at `resolution` of every keyframe of `dataset`, `frames(chunk)` giving their COT and
/// depth (a network's predictions, label images), from the keyframes' camera poses.
pub fn map_dataset(
    dataset: &Dataset,
    resolution: f64,
    frames: &mut FrameSource,
    on_chunk: &dyn Fn(usize),
) -> Result<CotMap> {
    let poses: Vec<Pose> = dataset.keyframes.iter().map(|k| k.world_t_camera).collect();
    let ceiling = crate::local_bev::ceiling_m(&dataset.spec);
    build_map(
        &dataset.spec.camera,
        &poses,
        resolution,
        ceiling,
        frames,
        on_chunk,
    )
}
