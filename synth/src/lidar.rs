//! A spinning LiDAR in the synthetic world (an Ouster OS1-64 by default, as on RELLIS-3D's
//! Warthog): organised scans of `beams` x `columns` ranges cast against the same relief and
//! obstacles the camera sees, with Gaussian range noise, written as `lidar/` for the bag
//! writers (`scripts/reference/dataset_to_bag.py --layout rellis`).
//!
//! Each scan is taken at one instant (the pose at its stamp): a real sensor sweeps its columns
//! over the 100 ms of a turn, which the projection in `cotnav ingest` does not undo either.

use super::obstacle::Primitive;
use super::render::cast;
use super::world::World;
use cotnav_data::atomic::write_file_atomic;
use cotnav_data::camera::Mounting;
use cotnav_data::error::{DataError, Result};
use cotnav_data::pose::Pose;
use nalgebra::{Point3, Vector3};
use npyz::WriterBuilder;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::f64::consts::PI;
use std::path::Path;

/// Columns per azimuth bin of obstacle candidates.
const BIN_COLUMNS: usize = 16;

/// The sensor: its beam pattern, range, noise and mounting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LidarParams {
    /// Beams (rows of a scan), evenly spread over `elevation_deg`.
    pub beams: usize,
    /// Columns of a scan (azimuth steps over a full turn).
    pub columns: usize,
    /// Scans per second.
    pub rate_hz: f64,
    /// Elevation of the lowest and the highest beam (degrees, up positive).
    pub elevation_deg: [f64; 2],
    /// Returns nearer than this are dropped (the sensor's blind zone).
    pub min_range_m: f64,
    /// Farthest return.
    pub max_range_m: f64,
    /// Standard deviation of the range error.
    pub range_sigma_m: f64,
    /// base_T_lidar: the sensor frame (x forward, y left, z up) on the robot's base.
    #[serde(rename = "base_T_lidar")]
    pub base_t_lidar: Mounting,
}

impl Default for LidarParams {
    /// An Ouster OS1-64 (±16.6° vertical field, 1024 columns at 10 Hz, ~1 cm range precision)
    /// on a mast above the camera.
    fn default() -> Self {
        LidarParams {
            beams: 64,
            columns: 1024,
            rate_hz: 10.0,
            elevation_deg: [-16.6, 16.6],
            min_range_m: 0.5,
            max_range_m: 120.0,
            range_sigma_m: 0.01,
            base_t_lidar: Mounting {
                translation: [0.1, 0.0, 0.75],
                quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
            },
        }
    }
}

impl LidarParams {
    /// Unit direction of (beam, column) in the sensor frame: beam 0 is the lowest, column 0
    /// looks backwards and columns turn clockwise seen from above, as an Ouster's do.
    pub fn direction(&self, beam: usize, column: usize) -> Vector3<f64> {
        let [lo, hi] = self.elevation_deg;
        let step = if self.beams > 1 {
            (hi - lo) / (self.beams - 1) as f64
        } else {
            0.0
        };
        let elevation = (lo + step * beam as f64).to_radians();
        let azimuth = PI - 2.0 * PI * column as f64 / self.columns as f64;
        Vector3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        )
    }

    /// One scan from `world_t_lidar`: `beams * columns` points in the sensor frame, row-major
    /// by beam, NaN where the beam returns nothing (sky, beyond range, the blind zone).
    pub fn scan(&self, world: &World, world_t_lidar: &Pose, rng: &mut impl Rng) -> Vec<[f32; 3]> {
        let bins = self.bin_obstacles(world, world_t_lidar);
        let origin = Point3::from(world_t_lidar.translation());
        let rotation = world_t_lidar.0.rotation;
        let noise = Normal::new(0.0, self.range_sigma_m.max(0.0)).expect("finite sigma");
        let mut points = Vec::with_capacity(self.beams * self.columns);
        for beam in 0..self.beams {
            for column in 0..self.columns {
                let dir = self.direction(beam, column);
                let candidates = &bins[column / BIN_COLUMNS];
                let hit = cast(
                    world,
                    &origin,
                    &(rotation * dir),
                    candidates,
                    self.max_range_m,
                );
                let range = hit.map(|h| h.t + noise.sample(rng));
                points.push(match range {
                    Some(r) if r >= self.min_range_m && r <= self.max_range_m => {
                        let p = dir * r;
                        [p.x as f32, p.y as f32, p.z as f32]
                    }
                    _ => [f32::NAN; 3],
                });
            }
        }
        points
    }

    /// Per bin of [`BIN_COLUMNS`] columns, the obstacles whose bounding sphere lies within
    /// range and may cover its azimuths.
    fn bin_obstacles<'w>(&self, world: &'w World, world_t_lidar: &Pose) -> Vec<Vec<&'w Primitive>> {
        let n_bins = self.columns.div_ceil(BIN_COLUMNS);
        let mut bins: Vec<Vec<&Primitive>> = vec![Vec::new(); n_bins];
        let lidar_t_world = world_t_lidar.inverse();
        let column_of = |azimuth: f64| (PI - azimuth) / (2.0 * PI) * self.columns as f64;
        for p in world.primitives() {
            let (centre, r) = p.shape.bounding_sphere();
            let c = lidar_t_world.transform_point(&centre);
            if c.coords.norm() - r > self.max_range_m {
                continue;
            }
            let horizontal = c.x.hypot(c.y);
            if horizontal <= r * 1.01 + 1e-6 {
                bins.iter_mut().for_each(|b| b.push(p));
                continue;
            }
            let half = (r / horizontal).asin();
            let centre_column = column_of(c.y.atan2(c.x));
            let spread = half / (2.0 * PI) * self.columns as f64;
            let (first, last) = (
                (centre_column - spread).floor() as i64 - 1,
                (centre_column + spread).ceil() as i64 + 1,
            );
            let columns = self.columns as i64;
            for column in first..=last {
                let bin = column.rem_euclid(columns) as usize / BIN_COLUMNS;
                // This primitive is the last one a bin took if it took it already.
                if bins[bin].last().is_none_or(|q| !std::ptr::eq(*q, p)) {
                    bins[bin].push(p);
                }
            }
        }
        bins
    }
}

/// `lidar/lidar.toml`: the sensor that took the scans.
#[derive(Serialize)]
struct LidarToml<'a> {
    layout: &'static str,
    lidar: &'a LidarParams,
}

/// Writes a scan as `path` (`.npy`, float32 `[beams, columns, 3]`).
pub fn write_scan(path: &Path, params: &LidarParams, points: &[[f32; 3]]) -> Result<()> {
    let mut bytes = Vec::new();
    let io = |e: std::io::Error| DataError::io(path, e);
    let mut writer = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[params.beams as u64, params.columns as u64, 3])
        .writer(&mut bytes)
        .begin_nd()
        .map_err(io)?;
    writer
        .extend(points.iter().flat_map(|p| p.iter().copied()))
        .map_err(io)?;
    writer.finish().map_err(io)?;
    write_file_atomic(path, &bytes)
}

/// Writes `lidar/lidar.toml` and `lidar/scans.csv` (timestamp, file) into `dir`.
pub fn write_index(dir: &Path, params: &LidarParams, stamps: &[f64]) -> Result<()> {
    let path = dir.join("lidar.toml");
    let text = toml::to_string(&LidarToml {
        layout: "scans.csv lists each scan's stamp and .npy file: float32 [beams, columns, 3] points (x, y, z) in the sensor frame, NaN for no return; beam 0 is the lowest",
        lidar: params,
    })
    .map_err(|e| DataError::format(&path, "serialisation", e.to_string()))?;
    write_file_atomic(&path, text.as_bytes())?;
    let mut csv = String::from("timestamp,file\n");
    for (i, t) in stamps.iter().enumerate() {
        csv.push_str(&format!("{t:.9},{}\n", scan_file(i)));
    }
    write_file_atomic(&dir.join("scans.csv"), csv.as_bytes())
}

/// The file name of scan `index` (0-based) under `lidar/`.
pub fn scan_file(index: usize) -> String {
    format!("{:06}.npy", index + 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Preset, SynthConfig, SynthPlan};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn beams_span_the_field_and_columns_turn_clockwise_from_behind() {
        let p = LidarParams::default();
        let low = p.direction(0, 0);
        let high = p.direction(63, 0);
        assert!((low.z.asin().to_degrees() + 16.6).abs() < 1e-9);
        assert!((high.z.asin().to_degrees() - 16.6).abs() < 1e-9);
        assert!(low.x < -0.9, "column 0 looks backwards: {low}");
        // A quarter turn later the beam looks left (+y); half a turn, forwards.
        let quarter = p.direction(32, 256);
        assert!(quarter.y > 0.99, "{quarter}");
        assert!(p.direction(32, 512).x > 0.99);
    }

    #[test]
    fn downward_beams_hit_the_ground_at_the_mounting_height() {
        let config = SynthConfig::preset(Preset::Tiny, 3);
        let plan = SynthPlan::new(&config, None).unwrap();
        let params = LidarParams {
            range_sigma_m: 0.0,
            ..LidarParams::default()
        };
        let base = plan.trajectory[0].world_t_base;
        let world_t_lidar = base.compose(&params.base_t_lidar.pose());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let points = params.scan(&plan.world, &world_t_lidar, &mut rng);
        assert_eq!(points.len(), 64 * 1024);
        let relief = &plan.world.terrain.relief;
        let mut checked = 0;
        // The lowest beam forwards: the ground where the point lies, seen in the world.
        for p in &points[500..524] {
            if p[0].is_nan() {
                continue;
            }
            let world =
                world_t_lidar.transform_point(&Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            let ground = relief.height(world.x, world.y);
            if (world.z - ground).abs() < 1e-3 {
                checked += 1;
            }
        }
        assert!(
            checked > 12,
            "{checked} of 24 forward returns on the ground"
        );
        // The upward beams of an open world see mostly sky.
        let sky = points[63 * 1024..].iter().filter(|p| p[0].is_nan()).count();
        assert!(
            sky > 300,
            "{sky} of 1024 upper-beam columns without a return"
        );
    }
}
