//! A map folder: `cot.npy` (float32 2 x rows x cols: COT, NaN where unobserved; camera distance,
//! infinite where unobserved), `map.json` (origin, resolution, frame, layout) and `cot.png`.

use crate::cot_map::CotMap;
use crate::render::map_image;
use crate::true_raster::MapAccuracy;
use cotnav_data::atomic::{write_file_atomic, Existing, StagedDir};
use cotnav_data::error::{DataError, Result};
use npyz::WriterBuilder;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `map.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    /// Coordinate frame of the cells (the dataset's world frame, z up).
    pub frame: String,
    /// World x, y of the lower-left corner of cell (row 0, col 0).
    pub origin_m: [f64; 2],
    /// Cell size.
    pub resolution_m: f64,
    /// Rows (y).
    pub rows: usize,
    /// Columns (x).
    pub cols: usize,
    /// How `cot.npy` indexes cells.
    pub layout: String,
    /// Where the COT came from (`gt`, `labels/<set>`, `run <dir>`).
    pub source: String,
    /// Keyframes merged.
    pub keyframes: usize,
    /// Cells observed.
    pub observed_cells: usize,
    /// COT at or above which a cell is non-traversable.
    pub non_traversable_cot: f64,
    /// Against the synthetic world's true raster, where the dataset has one.
    pub truth: Option<MapAccuracy>,
}

/// The plan of a map folder (`cotnav plan`): start, goal and both paths.
pub const PLAN_JSON: &str = "plan.json";

/// The picture of the plan: both paths over the map, start and goal marked.
pub const PLAN_PNG: &str = "plan.png";

/// The layout sentence written into `map.json`.
pub const LAYOUT: &str = "cot.npy[0, row, col] is the COT (NaN: unobserved) and cot.npy[1, row, col] the camera distance in metres of the observation it came from, of the cell with x = origin_m[0] + (col + 0.5) * resolution_m, y = origin_m[1] + (row + 0.5) * resolution_m";

/// Writes `cot.npy`, `map.json` and `cot.png` of `map` into `dir` (each atomically).
pub fn write(
    out: &Path,
    existing: Existing,
    map: &CotMap,
    source: &str,
    keyframes: usize,
    non_traversable_cot: f64,
    truth: Option<MapAccuracy>,
) -> Result<MapInfo> {
    let staged = StagedDir::create(out, existing, "cotnav map")?;
    let dir = staged.path();
    let path = dir.join("cot.npy");
    let mut bytes = Vec::new();
    let io = |e: std::io::Error| DataError::io(&path, e);
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[2, map.rows as u64, map.cols as u64])
        .writer(&mut bytes)
        .begin_nd()
        .map_err(io)?;
    writer
        .extend(map.cot.iter().chain(&map.distance).copied())
        .map_err(io)?;
    writer.finish().map_err(io)?;
    write_file_atomic(&path, &bytes)?;
    let (x, y) = map.origin_m();
    let info = MapInfo {
        frame: "world".into(),
        origin_m: [x, y],
        resolution_m: map.resolution,
        rows: map.rows,
        cols: map.cols,
        layout: LAYOUT.into(),
        source: source.into(),
        keyframes,
        observed_cells: map.observed(),
        non_traversable_cot,
        truth,
    };
    let json = dir.join("map.json");
    let text = serde_json::to_string_pretty(&info)
        .map_err(|e| DataError::format(&json, "serialisation", e.to_string()))?;
    write_file_atomic(&json, text.as_bytes())?;
    cotnav_data::images::write_rgb(&dir.join("cot.png"), &map_image(map, &[], &[]))?;
    staged.commit()?;
    Ok(info)
}

/// Reads a map folder written by [`write`].
pub fn read(dir: &Path) -> Result<(CotMap, MapInfo)> {
    let json = dir.join("map.json");
    let text = std::fs::read_to_string(&json).map_err(|e| DataError::io(&json, e))?;
    let info: MapInfo = serde_json::from_str(&text)
        .map_err(|e| DataError::format(&json, format!("line {}", e.line()), e.to_string()))?;
    let path = dir.join("cot.npy");
    let bytes = std::fs::read(&path).map_err(|e| DataError::io(&path, e))?;
    let file = npyz::NpyFile::new(&bytes[..]).map_err(|e| DataError::io(&path, e))?;
    let expected = [2, info.rows as u64, info.cols as u64];
    if file.shape() != expected {
        return Err(DataError::format(
            &path,
            "shape",
            format!("{:?} as map.json says, found {:?}", expected, file.shape()),
        ));
    }
    let values: Vec<f32> = file
        .into_vec()
        .map_err(|e| DataError::format(&path, "data", format!("float32 values: {e}")))?;
    let n = info.rows * info.cols;
    let origin = (
        (info.origin_m[0] / info.resolution_m).round() as i64,
        (info.origin_m[1] / info.resolution_m).round() as i64,
    );
    let map = CotMap::from_layers(
        info.resolution_m,
        origin,
        info.cols,
        info.rows,
        values[..n].to_vec(),
        values[n..].to_vec(),
    );
    Ok((map, info))
}
