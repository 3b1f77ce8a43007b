//! `world/`: the world's true bird's-eye-view COT raster (`cot.npy`, float32 rows x cols, of the
//! first mode; with several modes also `cot_<mode>.npy` for each), its surface raster
//! (`classes.npy`, uint8) and `map.json` saying how cells map to the world; the reference the
//! BEV map of paper §III-G is measured against.

use super::locomotion::Locomotion;
use super::terrain::Grid;
use super::world::{cot_raster, World};
use cotnav_data::atomic::write_file_atomic;
use cotnav_data::error::{DataError, Result};
use cotnav_data::gt::Surface;
use npyz::WriterBuilder;
use std::path::Path;

/// Writes `cot.npy` (the first of `modes`), `classes.npy` and `map.json` of `world` into
/// `dir`, and with several modes `cot_<mode>.npy` for each.
pub fn write(
    dir: &Path,
    world: &World,
    modes: &[Locomotion],
    resolution_m: f64,
    robot_top_m: f64,
    non_traversable_cot: f64,
) -> Result<()> {
    let fine = world.terrain.grid();
    let grid = Grid::covering(fine.origin, fine.max(), resolution_m);
    // The surfaces once; each mode's COT from them.
    let classes = world.surface_raster(&grid, robot_top_m);
    write_npy(&dir.join("classes.npy"), &classes, grid.rows, grid.cols)?;
    for (i, &mode) in modes.iter().enumerate() {
        let cot = cot_raster(&classes, mode, non_traversable_cot);
        if i == 0 {
            write_npy(&dir.join("cot.npy"), &cot, grid.rows, grid.cols)?;
        }
        if modes.len() > 1 {
            let name = format!("cot_{}.npy", mode.mode());
            write_npy(&dir.join(name), &cot, grid.rows, grid.cols)?;
        }
    }
    let surfaces: Vec<_> = Surface::ALL
        .iter()
        .map(|s| {
            serde_json::json!({
                "index": s.index(),
                "name": s.name(),
                "cot": s.cot(non_traversable_cot),
                "traversable": s.terrain_cot().is_some(),
            })
        })
        .collect();
    let mut map = serde_json::json!({
        "frame": "world",
        "origin_m": grid.origin,
        "resolution_m": resolution_m,
        "rows": grid.rows,
        "cols": grid.cols,
        "layout": "cot.npy[row, col] is the cell with x = origin_m[0] + (col + 0.5) * resolution_m, y = origin_m[1] + (row + 0.5) * resolution_m",
        "non_traversable_cot": non_traversable_cot,
        "robot_top_above_ground_m": robot_top_m,
        "surfaces": surfaces,
    });
    if modes.len() > 1 {
        map["modes"] = modes
            .iter()
            .map(|&mode| {
                let cot: serde_json::Map<String, serde_json::Value> = Surface::ALL
                    .iter()
                    .map(|&s| {
                        (
                            s.name().to_string(),
                            mode.cot(s, non_traversable_cot).into(),
                        )
                    })
                    .collect();
                serde_json::json!({
                    "name": mode.mode(),
                    "raster": format!("cot_{}.npy", mode.mode()),
                    "cot": cot,
                })
            })
            .collect();
    }
    let path = dir.join("map.json");
    let text = serde_json::to_string_pretty(&map)
        .map_err(|e| DataError::format(&path, "serialisation", e.to_string()))?;
    write_file_atomic(&path, text.as_bytes())
}

fn write_npy<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    data: &[T],
    rows: usize,
    cols: usize,
) -> Result<()> {
    let mut bytes = Vec::new();
    let io = |e: std::io::Error| DataError::io(path, e);
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows as u64, cols as u64])
        .writer(&mut bytes)
        .begin_nd()
        .map_err(io)?;
    writer.extend(data.iter().copied()).map_err(io)?;
    writer.finish().map_err(io)?;
    write_file_atomic(path, &bytes)
}
