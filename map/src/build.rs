//! Building the global map from a dataset (paper §III-G): keyframes in order, in chunks whose
//! local BEVs are projected in parallel (rayon) and merged in keyframe order, so the map is the
//! same on any number of threads and memory stays bounded by the map, not the keyframe count.

use crate::cot_map::CotMap;
use crate::local_bev::{ceiling_m, LocalBev};
use cotnav_data::error::Result;
use cotnav_data::images::{decode_cot, read_gray16};
use cotnav_data::Dataset;
use rayon::prelude::*;
use std::path::Path;

/// The per-pixel COT of each keyframe index of a chunk (row-major, 0 = unknown), in order.
pub type CotSource<'a> = dyn FnMut(&[usize]) -> Result<Vec<Vec<f32>>> + 'a;

/// Keyframes per chunk: enough to keep every core busy, few enough to bound memory.
pub const CHUNK: usize = 32;

/// Per-pixel COT (row-major, 0 = unknown) of a COT PNG (`labels/<set>/` or `gt/`).
pub fn read_cot_png(path: &Path, size: (u32, u32)) -> Result<Vec<f32>> {
    let image = read_gray16(path, Some(size))?;
    Ok(image
        .as_raw()
        .iter()
        .map(|&v| decode_cot(v).unwrap_or(0.0) as f32)
        .collect())
}

/// Per-pixel metric depth of keyframe `k` (0 = no return).
fn depth_of(dataset: &Dataset, k: usize) -> Result<Vec<f32>> {
    let camera = &dataset.spec.camera;
    let depth = dataset.read_depth(&dataset.keyframes[k])?;
    Ok(depth
        .as_raw()
        .iter()
        .map(|&v| camera.depth_m(v).unwrap_or(0.0) as f32)
        .collect())
}

/// The map of `dataset` at `resolution`: `cot_of(chunk)` gives the per-pixel COT of each keyframe
/// index in the chunk (called in order, one chunk at a time); `on_chunk(done)` reports progress.
pub fn build_map(
    dataset: &Dataset,
    resolution: f64,
    cot_of: &mut CotSource,
    on_chunk: &dyn Fn(usize),
) -> Result<CotMap> {
    let mut map = CotMap::new(resolution);
    let all: Vec<usize> = (0..dataset.keyframes.len()).collect();
    let ceiling = ceiling_m(&dataset.spec);
    for chunk in all.chunks(CHUNK) {
        let cots = cot_of(chunk)?;
        let locals = chunk
            .par_iter()
            .zip(cots.par_iter())
            .map(|(&k, cot)| {
                let depth = depth_of(dataset, k)?;
                Ok(LocalBev::project(
                    &dataset.spec.camera,
                    &dataset.keyframes[k].world_t_camera,
                    cot,
                    &depth,
                    resolution,
                    ceiling,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        for local in &locals {
            map.merge(local);
        }
        on_chunk(chunk.last().map_or(0, |k| k + 1));
    }
    Ok(map)
}
