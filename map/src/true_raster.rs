//! The synthetic world's true BEV raster (`world/cot.npy`, `world/map.json`) and how far a built
//! map is from it: MAE over the observed cells and their coverage of the world.

use crate::cells::{centre_of, Cell};
use crate::cot_map::CotMap;
use cotnav_data::error::{DataError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The true raster as a map: every cell observed.
pub fn read(world_dir: &Path) -> Result<CotMap> {
    read_file(world_dir, "cot.npy")
}

/// The true raster of locomotion mode `mode` (`world/cot_<mode>.npy` of a multimodal world).
pub fn read_mode(world_dir: &Path, mode: &cotnav_data::mode::Mode) -> Result<CotMap> {
    read_file(world_dir, &format!("cot_{mode}.npy"))
}

fn read_file(world_dir: &Path, file: &str) -> Result<CotMap> {
    let json = world_dir.join("map.json");
    let text = std::fs::read_to_string(&json).map_err(|e| DataError::io(&json, e))?;
    let info: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| DataError::format(&json, format!("line {}", e.line()), e.to_string()))?;
    let field = |name: &str| {
        info[name]
            .as_f64()
            .ok_or_else(|| DataError::format(&json, name, "a number"))
    };
    let resolution = field("resolution_m")?;
    let (rows, cols) = (field("rows")? as usize, field("cols")? as usize);
    let origin_m = |i: usize| {
        info["origin_m"][i]
            .as_f64()
            .ok_or_else(|| DataError::format(&json, "origin_m", "[x, y] in metres"))
    };
    let origin: Cell = (
        (origin_m(0)? / resolution).round() as i64,
        (origin_m(1)? / resolution).round() as i64,
    );
    let path = world_dir.join(file);
    let bytes = std::fs::read(&path).map_err(|e| DataError::io(&path, e))?;
    let file = npyz::NpyFile::new(&bytes[..]).map_err(|e| DataError::io(&path, e))?;
    if file.shape() != [rows as u64, cols as u64] {
        return Err(DataError::format(
            &path,
            "shape",
            format!(
                "[{rows}, {cols}] as map.json says, found {:?}",
                file.shape()
            ),
        ));
    }
    let cot: Vec<f32> = file
        .into_vec()
        .map_err(|e| DataError::format(&path, "data", format!("float32 values: {e}")))?;
    let distance = vec![0.0; cot.len()];
    Ok(CotMap::from_layers(
        resolution, origin, cols, rows, cot, distance,
    ))
}

/// A built map against the true raster.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MapAccuracy {
    /// Observed cells inside the raster.
    pub compared_cells: usize,
    /// Their share of the raster's cells, %.
    pub coverage_pct: f64,
    /// Mean absolute COT error over them.
    pub mae: f64,
    /// Share of them within 0.1 of the truth, %.
    pub within_0_1_pct: f64,
}

/// How far `map` is from `truth` over the cells `map` observed (same resolution required).
pub fn accuracy(map: &CotMap, truth: &CotMap) -> MapAccuracy {
    assert!(
        (map.resolution - truth.resolution).abs() < 1e-9,
        "maps of one resolution"
    );
    let (mut n, mut sum, mut close) = (0usize, 0.0, 0usize);
    for row in 0..map.rows {
        for col in 0..map.cols {
            let c = map.cot[row * map.cols + col];
            if !c.is_finite() {
                continue;
            }
            let cell = map.cell_at(col, row);
            let (x, y) = centre_of(cell, map.resolution);
            let Some(k) = truth.index(crate::cells::cell_of(x, y, truth.resolution)) else {
                continue;
            };
            let error = (c - truth.cot[k]).abs() as f64;
            n += 1;
            sum += error;
            close += usize::from(error <= 0.1);
        }
    }
    MapAccuracy {
        compared_cells: n,
        coverage_pct: 100.0 * n as f64 / (truth.cols * truth.rows).max(1) as f64,
        mae: if n > 0 { sum / n as f64 } else { f64::NAN },
        within_0_1_pct: 100.0 * close as f64 / n.max(1) as f64,
    }
}
