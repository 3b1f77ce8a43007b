//! The local bird's-eye view of one keyframe (paper §III-G): every pixel with a COT and a depth in
//! the camera's valid range back-projected with the keyframe pose and binned into map cells,
//! keeping per cell the observation closest to the camera. Points above the robot's top (tree
//! crowns, overhangs) do not block it and are left out, as in the world's true raster.

use crate::cells::{cell_of, Cell};
use cotnav_data::camera::Camera;
use cotnav_data::pose::Pose;
use rayon::prelude::*;

/// One keyframe's observations: a dense window of cells around the camera, each with the COT
/// and camera distance of its closest observation (`f32::INFINITY` where unobserved).
#[derive(Debug, Clone)]
pub struct LocalBev {
    /// Lattice cell of the window's first column and row.
    pub origin: Cell,
    /// Window width in cells.
    pub cols: usize,
    /// Window height in cells.
    pub rows: usize,
    /// COT per cell (row-major, row = y).
    pub cot: Vec<f32>,
    /// Distance from the camera of the kept observation per cell.
    pub distance: Vec<f32>,
}

/// The windows [`LocalBev::project_in`] fills, kept between frames (a live pipeline's), so a
/// frame's window is cleared rather than allocated and faulted in anew.
#[derive(Debug, Default)]
pub struct BevScratch {
    /// One window per band of rows; the first holds the result.
    bands: Vec<LocalBev>,
}

impl LocalBev {
    /// Projects `cot` (per pixel, row-major, 0 = unknown) with `depth_m` (per pixel, metres along
    /// the optical axis, 0 = no return) of a camera at `world_t_camera`, leaving out points more
    /// than `ceiling_m` above the camera's height (the robot's top: see [`ceiling_m`]).
    pub fn project(
        camera: &Camera,
        world_t_camera: &Pose,
        cot: &[f32],
        depth_m: &[f32],
        resolution: f64,
        ceiling_m: f64,
    ) -> Self {
        let mut scratch = BevScratch::default();
        Self::project_in(
            &mut scratch,
            camera,
            world_t_camera,
            cot,
            depth_m,
            resolution,
            ceiling_m,
        );
        scratch.bands.swap_remove(0)
    }

    /// [`LocalBev::project`] into `scratch`'s windows; the result is the first.
    pub fn project_in<'a>(
        scratch: &'a mut BevScratch,
        camera: &Camera,
        world_t_camera: &Pose,
        cot: &[f32],
        depth_m: &[f32],
        resolution: f64,
        ceiling_m: f64,
    ) -> &'a LocalBev {
        let centre = world_t_camera.translation();
        let reach = (camera.max_depth_m * 1.5 / resolution).ceil() as i64 + 1;
        let middle = cell_of(centre.x, centre.y, resolution);
        let origin = (middle.0 - reach, middle.1 - reach);
        let side = (2 * reach + 1) as usize;
        let width = camera.width as usize;
        let rotation = world_t_camera.0.rotation.to_rotation_matrix();
        let (r, t) = (*rotation.matrix(), world_t_camera.0.translation.vector);
        let top = centre.z + ceiling_m;
        // The ray through each column and row, scaled so that its z is 1 (as back_project does).
        let xs: Vec<f64> = (0..width)
            .map(|u| (u as f64 - camera.cx) / camera.fx)
            .collect();
        let height = cot.len() / width.max(1);
        let ys: Vec<f64> = (0..height)
            .map(|v| (v as f64 - camera.cy) / camera.fy)
            .collect();
        // Bands of rows projected in parallel, then merged in row order with the same strict
        // rule: the first pixel (in row-major order) of the least distance wins, as when one
        // thread goes through them all.
        let band = height.div_ceil(rayon::current_num_threads().max(1)).max(1);
        let bands = height.div_ceil(band).max(1);
        scratch.bands.resize_with(bands, || LocalBev {
            origin,
            cols: 0,
            rows: 0,
            cot: Vec::new(),
            distance: Vec::new(),
        });
        scratch.bands.truncate(bands);
        // Cells by multiplication, not a division per coordinate and pixel.
        let inverse = 1.0 / resolution;
        scratch
            .bands
            .par_iter_mut()
            .enumerate()
            .for_each(|(n, part)| {
                part.clear(origin, side);
                let (first, last) = (n * band, ((n + 1) * band).min(height));
                for (v, &y) in ys.iter().enumerate().take(last).skip(first) {
                    for (u, &x) in xs.iter().enumerate() {
                        let i = v * width + u;
                        let (c, d) = (cot[i], depth_m[i]);
                        if c <= 0.0 || !c.is_finite() || !camera.depth_in_range(d as f64) {
                            continue;
                        }
                        let d = d as f64;
                        let p_camera = nalgebra::Vector3::new(x * d, y * d, d);
                        let p = r * p_camera + t;
                        if p.z > top {
                            continue;
                        }
                        part.observe(p.x, p.y, c, p_camera.norm() as f32, inverse);
                    }
                }
            });
        let (result, rest) = scratch.bands.split_first_mut().expect("a band");
        for part in rest.iter() {
            for k in 0..part.distance.len() {
                if part.distance[k] < result.distance[k] {
                    result.distance[k] = part.distance[k];
                    result.cot[k] = part.cot[k];
                }
            }
        }
        result
    }

    /// Makes this an empty window of `side` x `side` cells at `origin`, reusing its buffers.
    fn clear(&mut self, origin: Cell, side: usize) {
        (self.origin, self.cols, self.rows) = (origin, side, side);
        self.cot.clear();
        self.cot.resize(side * side, 0.0);
        self.distance.clear();
        self.distance.resize(side * side, f32::INFINITY);
    }

    /// Keeps (`cot`, `distance`) in the cell of world (x, y) (`inverse` = 1 / resolution) if it
    /// is the nearest there yet.
    fn observe(&mut self, x: f64, y: f64, cot: f32, distance: f32, inverse: f64) {
        let (ix, iy) = (floor(x * inverse), floor(y * inverse));
        let (col, row) = (ix - self.origin.0, iy - self.origin.1);
        if col < 0 || row < 0 || col >= self.cols as i64 || row >= self.rows as i64 {
            return;
        }
        let k = row as usize * self.cols + col as usize;
        if distance < self.distance[k] {
            self.distance[k] = distance;
            self.cot[k] = cot;
        }
    }

    /// The observed cells: (cell, COT, distance).
    pub fn observations(&self) -> impl Iterator<Item = (Cell, f32, f32)> + '_ {
        self.distance
            .iter()
            .enumerate()
            .filter(|(_, d)| d.is_finite())
            .map(|(k, &d)| {
                let cell = (
                    self.origin.0 + (k % self.cols) as i64,
                    self.origin.1 + (k / self.cols) as i64,
                );
                (cell, self.cot[k], d)
            })
    }
}

/// ⌊v⌋ for map coordinates, without a call to libm's `floor` (the baseline x86-64 target has no
/// rounding instruction, and the call was a third of a frame's projection).
fn floor(v: f64) -> i64 {
    let i = v as i64;
    if (i as f64) > v {
        i - 1
    } else {
        i
    }
}

/// Height of the robot's top relative to its camera (negative: below it), from `dataset.toml`:
/// the ground is `base_height_m + mount z` below the camera, the top `base_height_m + height_m`
/// above the ground.
pub fn ceiling_m(spec: &cotnav_data::spec::DatasetSpec) -> f64 {
    let mount = spec.camera.base_t_camera.pose().translation().z;
    spec.robot.height_m - mount
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_data::camera::Mounting;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    fn camera() -> Camera {
        Camera {
            width: 3,
            height: 1,
            fx: 1.0,
            fy: 1.0,
            cx: 1.0,
            cy: -0.25,
            depth_scale: 0.001,
            min_depth_m: 0.3,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.5], 0.0),
        }
    }

    #[test]
    fn pixels_land_where_their_depth_puts_them_and_high_points_are_left_out() {
        // A camera 1 m above the origin looking straight down (optical z = world -z, x = x).
        let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let pose = Pose(Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            down,
        ));
        // Pixels u = 0, 1, 2 at depth 1 m: x = -1, 0, 1 and y = -0.25 on the ground; the third
        // has no COT.
        let bev = LocalBev::project(
            &camera(),
            &pose,
            &[0.6, 1.2, 0.0],
            &[1.0, 1.0, 1.0],
            0.5,
            0.0,
        );
        let mut seen: Vec<_> = bev.observations().collect();
        seen.sort_by_key(|o| o.0);
        assert_eq!(seen.len(), 2);
        assert_eq!((seen[0].0, seen[0].1), ((-2, -1), 0.6));
        assert_eq!((seen[1].0, seen[1].1), ((0, -1), 1.2));
        assert!((seen[0].2 - 2.0625f32.sqrt()).abs() < 1e-6);
        assert!((seen[1].2 - 1.0625f32.sqrt()).abs() < 1e-6);
        // With the robot's top 1.5 m below the camera, ground 1 m below is above it: left out.
        let none = LocalBev::project(
            &camera(),
            &pose,
            &[0.6, 1.2, 0.0],
            &[1.0, 1.0, 1.0],
            0.5,
            -1.5,
        );
        assert_eq!(none.observations().count(), 0);
        // Depth outside the camera's range is not an observation.
        let short = LocalBev::project(
            &camera(),
            &pose,
            &[0.6, 1.2, 0.0],
            &[0.1, 11.0, 1.0],
            0.5,
            0.0,
        );
        assert_eq!(short.observations().count(), 0);
    }
}
