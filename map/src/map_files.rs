//! A map folder: `cot.npy` (float32 2 x rows x cols: COT, NaN where unobserved; camera distance,
//! infinite where unobserved), `map.json` (origin, resolution, frame, layout) and `cot.png`.
//! A map of several locomotion modes lists them in `map.json`'s `modes`; `cot.npy` is the
//! first mode's layer and `cot_<mode>.npy` (the same layout, the same grid) each other's.

use crate::cot_map::CotMap;
use crate::render::map_image;
use crate::true_raster::MapAccuracy;
use cotnav_data::atomic::{write_file_atomic, Existing, StagedDir};
use cotnav_data::error::{DataError, Result};
use cotnav_data::mode::Mode;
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
    /// The locomotion modes of its layers, the first in `cot.npy`; empty for a single-mode map
    /// (absent in maps written before modes).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<Mode>,
    /// Energy of a switch between modes over m g in metres, from the dataset's `[modes]
    /// switch_energy_m`: `cotnav plan --modes`'s default switch cost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch_energy_m: Option<f64>,
}

/// The file of mode `index` (0: the first) of a map whose modes are `modes`.
pub fn layer_file(modes: &[Mode], index: usize) -> String {
    match index {
        0 => "cot.npy".into(),
        _ => format!("cot_{}.npy", modes[index]),
    }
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
    write_modes(
        out,
        existing,
        &[map],
        &[],
        None,
        source,
        keyframes,
        non_traversable_cot,
        truth,
    )
}

/// Writes one layer (`cot.npy` layout) of `map` to `path`.
fn write_layer(path: &Path, map: &CotMap) -> Result<()> {
    let mut bytes = Vec::new();
    let io = |e: std::io::Error| DataError::io(path, e);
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
    write_file_atomic(path, &bytes)
}

/// Writes a map of locomotion modes `modes` (empty: one unnamed mode), one layer of `maps` per
/// mode on one grid, as [`write`] writes one; `cot.png` and the observed cells are the first
/// mode's.
#[allow(clippy::too_many_arguments)]
pub fn write_modes(
    out: &Path,
    existing: Existing,
    maps: &[&CotMap],
    modes: &[Mode],
    switch_energy_m: Option<f64>,
    source: &str,
    keyframes: usize,
    non_traversable_cot: f64,
    truth: Option<MapAccuracy>,
) -> Result<MapInfo> {
    let map = maps[0];
    assert!(
        modes.is_empty() || modes.len() == maps.len(),
        "a layer per mode"
    );
    assert!(
        maps.iter()
            .all(|m| (m.origin, m.cols, m.rows) == (map.origin, map.cols, map.rows)),
        "one grid for every mode"
    );
    let staged = StagedDir::create(out, existing, "cotnav map")?;
    let dir = staged.path();
    for (index, layer) in maps.iter().enumerate() {
        write_layer(&dir.join(layer_file(modes, index)), layer)?;
    }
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
        modes: modes.to_vec(),
        switch_energy_m,
    };
    let json = dir.join("map.json");
    let text = serde_json::to_string_pretty(&info)
        .map_err(|e| DataError::format(&json, "serialisation", e.to_string()))?;
    write_file_atomic(&json, text.as_bytes())?;
    cotnav_data::images::write_rgb(&dir.join("cot.png"), &map_image(map, &[], &[]))?;
    staged.commit()?;
    Ok(info)
}

/// Reads a map folder written by [`write`] (the first mode's layer of a map of modes).
pub fn read(dir: &Path) -> Result<(CotMap, MapInfo)> {
    let info = read_info(dir)?;
    Ok((read_layer(dir, &info, 0)?, info))
}

/// Reads every layer of a map folder, one per mode of its `map.json` (one for a single-mode
/// map).
pub fn read_modes(dir: &Path) -> Result<(Vec<CotMap>, MapInfo)> {
    let info = read_info(dir)?;
    let layers = (0..info.modes.len().max(1))
        .map(|index| read_layer(dir, &info, index))
        .collect::<Result<_>>()?;
    Ok((layers, info))
}

fn read_info(dir: &Path) -> Result<MapInfo> {
    let json = dir.join("map.json");
    let text = std::fs::read_to_string(&json).map_err(|e| DataError::io(&json, e))?;
    serde_json::from_str(&text)
        .map_err(|e| DataError::format(&json, format!("line {}", e.line()), e.to_string()))
}

/// The layer of mode `index` of the map folder `dir` described by `info`.
fn read_layer(dir: &Path, info: &MapInfo, index: usize) -> Result<CotMap> {
    let path = dir.join(layer_file(&info.modes, index));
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
    Ok(CotMap::from_layers(
        info.resolution_m,
        origin,
        info.cols,
        info.rows,
        values[..n].to_vec(),
        values[n..].to_vec(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_of_two_modes_round_trips_and_reads_as_its_first_mode() {
        let dir = tempfile::tempdir().unwrap();
        let layer = |base: f32| {
            let cot: Vec<f32> = (0..12).map(|k| base + k as f32 * 0.01).collect();
            CotMap::from_layers(0.1, (-3, 2), 4, 3, cot, vec![2.0; 12])
        };
        let (drive, crawl) = (layer(0.6), layer(1.1));
        let modes = vec![Mode::drive(), "crawl".parse().unwrap()];
        let out = dir.path().join("map");
        write_modes(
            &out,
            Existing::Refuse,
            &[&drive, &crawl],
            &modes,
            None,
            "test",
            0,
            2.0,
            None,
        )
        .unwrap();
        assert!(out.join("cot.npy").is_file() && out.join("cot_crawl.npy").is_file());
        let (layers, info) = read_modes(&out).unwrap();
        assert_eq!(info.modes, modes);
        assert_eq!(
            (layers[0].cot.clone(), layers[1].cot.clone()),
            (drive.cot.clone(), crawl.cot)
        );
        assert_eq!(layers[1].origin, (-3, 2));
        let (first, _) = read(&out).unwrap();
        assert_eq!(first.cot, drive.cot);
        // A single-mode map has no `modes` in map.json and reads as one layer.
        let single = dir.path().join("single");
        write(&single, Existing::Refuse, &drive, "test", 0, 2.0, None).unwrap();
        let text = std::fs::read_to_string(single.join("map.json")).unwrap();
        assert!(!text.contains("modes"));
        assert_eq!(read_modes(&single).unwrap().0.len(), 1);
        // A missing layer is named.
        std::fs::remove_file(out.join("cot_crawl.npy")).unwrap();
        let error = read_modes(&out).unwrap_err().to_string();
        assert!(error.contains("cot_crawl.npy"), "{error}");
    }
}
