//! The figures of `cotnav bench map` and `cotnav bench plan`: keyframes/s of building the global
//! map at 640x480 (projection and merge from frames in memory, and with the COT and depth PNGs
//! decoded as `cotnav map --labels` does; with a caller's per-frame COT, e.g. a network's) and
//! the time of planning on a large map.

use crate::build::{build_map, FrameSource};
use crate::cot_map::CotMap;
use crate::planner::{plan, search, CostGrid, Objective, PlanError, PlanOptions};
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::error::Result;
use cotnav_data::frame::Frame;
use cotnav_data::images::{encode_cot, Gray16Image};
use cotnav_data::pose::Pose;
use cotnav_data::timing::{repeat, Timing};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Map cell size of the benchmarks, metres.
const RESOLUTION_M: f64 = 0.1;

/// Points more than this above the camera are left out (the robot's height over its camera).
const CEILING_M: f64 = 0.41 - 0.71;

/// A drive over flat ground: a RealSense-D455-like camera at 640x480, 0.71 m above the ground,
/// pitched 20° down, moving 0.3 m per keyframe along a gentle curve, seeing one frame of depth and
/// a COT pattern.
pub struct MapScene {
    /// The camera.
    pub camera: Camera,
    /// Keyframe poses (world_T_camera).
    pub poses: Vec<Pose>,
    /// What every keyframe sees: flat ground's depth (0 above the horizon or out of range) and a
    /// checkered COT of 0.55-1.45.
    pub ground: Frame,
}

/// Times of mapping one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct MappingTimes {
    /// Keyframes mapped.
    pub keyframes: usize,
    /// Projection and merge of every keyframe, frames in memory.
    pub in_memory: Timing,
    /// The same with each keyframe's COT and depth PNG decoded first.
    pub decoded: Timing,
    /// Cells the map observed.
    pub observed_cells: usize,
}

/// Times of planning across one map.
#[derive(Debug, Clone)]
pub struct PlanTimes {
    /// Map side in cells.
    pub size: usize,
    /// The energy-optimal search alone (one thread).
    pub energy_alone: Timing,
    /// The shortest-path search alone (one thread).
    pub shortest_alone: Timing,
    /// `plan` (both paths, corner to corner).
    pub both: Timing,
    /// The energy-optimal path.
    pub energy: crate::planner::Path,
    /// The shortest path.
    pub shortest: crate::planner::Path,
}

impl MapScene {
    /// The scene with `frames` keyframes.
    pub fn new(frames: usize) -> Self {
        let camera = Camera {
            width: 640,
            height: 480,
            fx: 385.0,
            fy: 385.0,
            cx: 319.5,
            cy: 239.5,
            depth_scale: 0.001,
            min_depth_m: 0.3,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.2, 0.0, 0.63], 20f64.to_radians()),
        };
        let poses = (0..frames).map(|k| pose(&camera, k)).collect();
        let ground = ground_frame(&camera, &pose(&camera, 0));
        MapScene {
            camera,
            poses,
            ground,
        }
    }

    /// The map of the first `n` keyframes, `frames(chunk)` giving each chunk's frames.
    pub fn map(&self, n: usize, frames: &mut FrameSource) -> Result<CotMap> {
        build_map(
            &self.camera,
            &self.poses[..n.min(self.poses.len())],
            RESOLUTION_M,
            CEILING_M,
            frames,
            &|_| {},
        )
    }

    /// Mapping the first `n` keyframes with `frame(ground)` called once per keyframe in order
    /// on this thread (a network's inference parallelises itself), timed `runs` times after a
    /// warm-up run.
    pub fn time_sequential(
        &self,
        n: usize,
        runs: usize,
        frame: &mut dyn FnMut(&Frame) -> Result<Frame>,
    ) -> Result<Timing> {
        let mut frames = |chunk: &[usize]| chunk.iter().map(|_| frame(&self.ground)).collect();
        Ok(repeat(1, runs, || self.map(n, &mut frames))?.0)
    }

    /// Mapping the first `n` keyframes with `frame(ground)` called for the keyframes of a
    /// chunk in parallel, timed `runs` times after a warm-up run, and the map.
    fn time_parallel(
        &self,
        n: usize,
        runs: usize,
        frame: &(dyn Fn(&Frame) -> Result<Frame> + Sync),
    ) -> Result<(Timing, CotMap)> {
        let mut frames = |chunk: &[usize]| {
            chunk
                .par_iter()
                .map(|_| frame(&self.ground))
                .collect::<Result<Vec<_>>>()
        };
        repeat(1, runs, || self.map(n, &mut frames))
    }

    /// Times every keyframe from memory, then with its PNGs decoded, `runs` times each after a
    /// warm-up run.
    pub fn time_mapping(&self, runs: usize) -> Result<MappingTimes> {
        let n = self.poses.len();
        let (in_memory, map) = self.time_parallel(n, runs, &|g| {
            Ok(Frame {
                cot: g.cot.clone(),
                depth: g.depth.clone(),
            })
        })?;
        let camera = &self.camera;
        let cot_png = png16(&self.ground.cot, camera, |c| encode_cot(c as f64));
        let depth_png = png16(&self.ground.depth, camera, |d| camera.depth_raw(d as f64));
        let (decoded, _) = self.time_parallel(n, runs, &|_| {
            Ok(Frame {
                cot: decode16(&cot_png)
                    .iter()
                    .map(|&v| v as f32 / 1000.0)
                    .collect(),
                depth: decode16(&depth_png)
                    .iter()
                    .map(|&v| camera.depth_m(v).unwrap_or(0.0) as f32)
                    .collect(),
            })
        })?;
        Ok(MappingTimes {
            keyframes: n,
            in_memory,
            decoded,
            observed_cells: map.observed(),
        })
    }
}

/// Keyframe `k`'s camera pose: the robot 0.3 m further along a gentle curve per keyframe.
fn pose(camera: &Camera, k: usize) -> Pose {
    let yaw = 0.01 * k as f64;
    let base = Isometry3::from_parts(
        Translation3::new(0.3 * k as f64 * yaw.cos(), 0.3 * k as f64 * yaw.sin(), 0.08),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    );
    Pose(base * camera.base_t_camera.pose().0)
}

/// Depth of flat ground seen by `camera` from `pose` and a COT pattern on it.
fn ground_frame(camera: &Camera, pose: &Pose) -> Frame {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut depth = vec![0.0f32; w * h];
    let mut cot = vec![0.0f32; w * h];
    for v in 0..h {
        for u in 0..w {
            let ray = pose.0.rotation * camera.ray(u as f64, v as f64);
            let z = pose.0.translation.vector.z;
            if ray.z < 0.0 {
                let d = -z / ray.z;
                if camera.depth_in_range(d) {
                    depth[v * w + u] = d as f32;
                    cot[v * w + u] = 0.55 + 0.1 * ((u / 40 + v / 40) % 10) as f32;
                }
            }
        }
    }
    Frame { cot, depth }
}

/// A 16-bit PNG in memory of `values` (one per pixel of `camera`) encoded per pixel.
fn png16(values: &[f32], camera: &Camera, encode: impl Fn(f32) -> u16) -> Vec<u8> {
    let raw: Vec<u16> = values.iter().map(|&v| encode(v)).collect();
    let image = Gray16Image::from_raw(camera.width, camera.height, raw)
        .expect("one value per pixel of the camera");
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .expect("a PNG encodes into memory");
    bytes.into_inner()
}

/// The values of a 16-bit PNG made by [`png16`].
fn decode16(bytes: &[u8]) -> Vec<u16> {
    image::load_from_memory(bytes)
        .expect("png16 wrote a valid PNG")
        .into_luma16()
        .into_raw()
}

/// A `size` x `size` map of 0.1 m cells: COT 0.55-1.6 in smooth waves, about 5 % obstacles.
pub fn wavy_map(size: usize) -> CotMap {
    wavy_mode_map(size, 0)
}

/// [`wavy_map`] as another locomotion mode sees it (`mode` 0 is `wavy_map`): the same kind of
/// relief shifted by a few metres per mode, so the modes' cheap ground differs.
pub fn wavy_mode_map(size: usize, mode: usize) -> CotMap {
    let shift = 7.3 * mode as f32;
    let mut cot = vec![0.0f32; size * size];
    for row in 0..size {
        for col in 0..size {
            let (x, y) = (col as f32 * 0.1 + shift, row as f32 * 0.1 - shift);
            let wave = ((x * 0.21).sin() + (y * 0.17).cos() + (0.13 * (x + y)).sin()) / 3.0;
            let blob = (x * 0.9).sin() * (y * 0.8).sin();
            cot[row * size + col] = if blob > 0.93 {
                2.0
            } else {
                1.075 + 0.525 * wave
            };
        }
    }
    CotMap::from_layers(
        RESOLUTION_M,
        (0, 0),
        size,
        size,
        cot,
        vec![1.0; size * size],
    )
}

/// Times planning corner to corner across [`wavy_map`] of `size` cells a side, `runs` times
/// after a warm-up run: `plan` (both paths), then each search alone.
pub fn time_planning(size: usize, runs: usize) -> std::result::Result<PlanTimes, PlanError> {
    let map = wavy_map(size);
    let options = PlanOptions {
        max_cot: 2.0,
        unknown_cost: None,
    };
    let far = (size as f64 - 0.5) * RESOLUTION_M;
    let (both, (energy, shortest)) =
        repeat(1, runs, || plan(&map, (0.05, 0.05), (far, far), &options))?;
    let grid = CostGrid::of(&map, &options);
    let alone = |objective| {
        let once = || {
            search(&grid, (0, 0), (size - 1, size - 1), objective, true);
            Ok::<_, PlanError>(())
        };
        repeat(1, runs, once).map(|t| t.0)
    };
    Ok(PlanTimes {
        size,
        energy_alone: alone(Objective::Energy)?,
        shortest_alone: alone(Objective::Distance)?,
        both,
        energy,
        shortest,
    })
}

/// Times of planning over locomotion modes across one map.
#[derive(Debug, Clone)]
pub struct ModePlanTimes {
    /// Modes.
    pub modes: usize,
    /// The single-mode energy search on the first mode's map (one thread).
    pub single: Timing,
    /// Its path's energy over m g, metres.
    pub single_energy_m: f64,
    /// The search over (cell, mode) (one thread).
    pub multimodal: Timing,
    /// Its path.
    pub path: crate::multimodal::ModalPath,
}

/// Times planning corner to corner over `modes` modes ([`wavy_mode_map`], a switch energy of
/// 0.5 m) against the single-mode search on the first, `runs` times after a warm-up run.
pub fn time_planning_modes(
    size: usize,
    modes: usize,
    runs: usize,
) -> std::result::Result<ModePlanTimes, PlanError> {
    use crate::multimodal::{search_modes, SwitchCosts};
    let options = PlanOptions {
        max_cot: 2.0,
        unknown_cost: None,
    };
    let grids: Vec<CostGrid> = (0..modes)
        .map(|m| CostGrid::of(&wavy_mode_map(size, m), &options))
        .collect();
    let switch = SwitchCosts::uniform(modes, 0.5).expect("a valid energy");
    let (s, t) = ((0, 0), (size - 1, size - 1));
    let (single, one) = repeat(1, runs, || {
        search(&grids[0], s, t, Objective::Energy, true).ok_or(PlanError::Unreachable {
            max_cot: 2.0,
            unknown: String::new(),
        })
    })?;
    let (multimodal, path) = repeat(1, runs, || {
        search_modes(&grids, &switch, s, None, t, true).ok_or(PlanError::Unreachable {
            max_cot: 2.0,
            unknown: String::new(),
        })
    })?;
    Ok(ModePlanTimes {
        modes,
        single,
        single_energy_m: one.energy_m,
        multimodal,
        path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two modes' relief differ, and their plan costs no more than the first mode's alone.
    #[test]
    fn planning_over_two_modes_is_timed_beside_one() {
        let times = time_planning_modes(60, 2, 2).unwrap();
        assert_eq!((times.modes, times.multimodal.runs), (2, 2));
        let grid = CostGrid::of(
            &wavy_map(60),
            &PlanOptions {
                max_cot: 2.0,
                unknown_cost: None,
            },
        );
        let single = search(&grid, (0, 0), (59, 59), Objective::Energy, true).unwrap();
        assert!(times.path.energy_m <= single.energy_m + 1e-9);
        assert_ne!(wavy_mode_map(60, 1).cot, wavy_map(60).cot);
    }

    /// The scene's ground is seen below the horizon only, within the depth range, and the map of a
    /// few keyframes observes cells; decoding the PNGs gives back the same frame.
    #[test]
    fn scene_maps_and_round_trips() {
        let scene = MapScene::new(3);
        let w = scene.camera.width as usize;
        assert_eq!(scene.ground.depth[0], 0.0, "the top-left pixel sees sky");
        let bottom = scene.ground.depth[(scene.camera.height as usize - 1) * w + w / 2];
        assert!((0.3..10.0).contains(&bottom), "{bottom}");
        let times = scene.time_mapping(2).unwrap();
        assert_eq!((times.keyframes, times.decoded.runs), (3, 2));
        assert!(times.observed_cells > 1000, "{}", times.observed_cells);
        let png = png16(&scene.ground.cot, &scene.camera, |c| encode_cot(c as f64));
        let back = decode16(&png);
        let i = (scene.camera.height as usize - 1) * w + w / 2;
        assert_eq!(back[i], encode_cot(scene.ground.cot[i] as f64));
    }

    /// Planning across a small wavy map finds two paths, the energy-optimal one no longer in
    /// energy than the shortest one.
    #[test]
    fn planning_times_two_paths() {
        let times = time_planning(60, 3).unwrap();
        assert_eq!(times.both.runs, 3);
        assert!(times.energy.energy_m <= times.shortest.energy_m + 1e-9);
        assert!(times.shortest.length_m <= times.energy.length_m + 1e-9);
        assert!(times.shortest.length_m >= 59.0 * 0.1 * 2f64.sqrt() - 1e-6);
    }
}
