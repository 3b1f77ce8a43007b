//! `cotnav bench map` and `cotnav bench plan`: keyframes/s of mapping at 640x480 (without the
//! model: projection and merging, and with the COT and depth PNGs decoded; with the tiny U-Net's
//! inference) and the time of planning on a 2000 x 2000 map.

use anyhow::Result;
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::images::{encode_cot, Gray16Image};
use cotnav_data::pose::Pose;
use cotnav_map::build::{build_map, Frame};
use cotnav_map::cot_map::CotMap;
use cotnav_map::planner::{plan, search, CostGrid, Objective, PlanOptions};
use cotnav_model::CotNetwork;
use cotnav_train::config::ModelConfig;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::time::Instant;

/// A RealSense-D455-like camera at 640x480, 0.71 m above the ground, pitched 20° down.
fn camera() -> Camera {
    Camera {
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

/// Depth of flat ground seen by `camera` (0 above the horizon or beyond range) and a COT pattern.
fn ground_frame(camera: &Camera) -> Frame {
    let pose = pose(camera, 0);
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

fn png16(values: &[f32], camera: &Camera, encode: impl Fn(f32) -> u16) -> Vec<u8> {
    let raw: Vec<u16> = values.iter().map(|&v| encode(v)).collect();
    let image = Gray16Image::from_raw(camera.width, camera.height, raw).expect("image size");
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::Png)
        .expect("PNG in memory");
    bytes.into_inner()
}

fn decode16(bytes: &[u8]) -> Vec<u16> {
    image::load_from_memory(bytes)
        .expect("PNG in memory")
        .into_luma16()
        .into_raw()
}

/// Runs `cotnav bench map`.
pub fn map(frames: usize, model_frames: usize) -> Result<()> {
    let camera = camera();
    let poses: Vec<Pose> = (0..frames).map(|k| pose(&camera, k)).collect();
    let ground = ground_frame(&camera);
    let ceiling = 0.41 - 0.71;
    let threads = rayon::current_num_threads();
    let time = |source: &mut cotnav_map::build::FrameSource| -> Result<(f64, CotMap)> {
        let started = Instant::now();
        let map = build_map(&camera, &poses, 0.1, ceiling, source, &|_| {})?;
        Ok((started.elapsed().as_secs_f64(), map))
    };
    let mut in_memory = |chunk: &[usize]| {
        Ok(chunk
            .iter()
            .map(|_| Frame {
                cot: ground.cot.clone(),
                depth: ground.depth.clone(),
            })
            .collect())
    };
    let (seconds, map) = time(&mut in_memory)?;
    println!(
        "map 640x480, projection + merge: {frames} keyframes in {seconds:.2} s = {:.1} keyframes/s ({threads} threads; {} cells observed)",
        frames as f64 / seconds,
        map.observed()
    );
    let cot_png = png16(&ground.cot, &camera, |c| encode_cot(c as f64));
    let depth_png = png16(&ground.depth, &camera, |d| camera.depth_raw(d as f64));
    let mut decoded = |chunk: &[usize]| {
        use rayon::prelude::*;
        Ok(chunk
            .par_iter()
            .map(|_| Frame {
                cot: decode16(&cot_png)
                    .iter()
                    .map(|&v| v as f32 / 1000.0)
                    .collect(),
                depth: decode16(&depth_png)
                    .iter()
                    .map(|&v| camera.depth_m(v).unwrap_or(0.0) as f32)
                    .collect(),
            })
            .collect())
    };
    let (seconds, _) = time(&mut decoded)?;
    println!(
        "map 640x480, COT and depth PNG decoding + projection + merge (cotnav map --labels): {:.1} keyframes/s",
        frames as f64 / seconds
    );
    if model_frames > 0 {
        let device = Device::default();
        let network = cotnav_train::network::network(&ModelConfig::default(), &device);
        let poses = &poses[..model_frames.min(frames)];
        let started = Instant::now();
        let mut predicted = |chunk: &[usize]| {
            Ok(chunk
                .iter()
                .map(|_| {
                    let rgb = Tensor::<4>::zeros([1, 3, 480, 640], &device);
                    let depth = Tensor::<4>::from_data(
                        TensorData::new(
                            ground.depth.iter().map(|d| d / 10.0).collect::<Vec<f32>>(),
                            [1, 1, 480, 640],
                        ),
                        &device,
                    );
                    let cot: Vec<f32> = network
                        .cot(rgb, depth)
                        .into_data()
                        .try_to_vec()
                        .expect("floats");
                    Frame {
                        cot,
                        depth: ground.depth.clone(),
                    }
                })
                .collect())
        };
        build_map(&camera, poses, 0.1, ceiling, &mut predicted, &|_| {})?;
        let seconds = started.elapsed().as_secs_f64();
        println!(
            "map 640x480 with the tiny U-Net's inference ({:?}): {} keyframes in {seconds:.1} s = {:.2} keyframes/s",
            device,
            poses.len(),
            poses.len() as f64 / seconds
        );
    }
    Ok(())
}

/// A `size` x `size` map of 0.1 m cells: COT 0.55-1.6 in smooth waves, about 5 % obstacles.
fn wavy_map(size: usize) -> CotMap {
    let mut cot = vec![0.0f32; size * size];
    for row in 0..size {
        for col in 0..size {
            let (x, y) = (col as f32 * 0.1, row as f32 * 0.1);
            let wave = ((x * 0.21).sin() + (y * 0.17).cos() + (0.13 * (x + y)).sin()) / 3.0;
            let blob = (x * 0.9).sin() * (y * 0.8).sin();
            cot[row * size + col] = if blob > 0.93 {
                2.0
            } else {
                1.075 + 0.525 * wave
            };
        }
    }
    CotMap::from_layers(0.1, (0, 0), size, size, cot, vec![1.0; size * size])
}

/// Runs `cotnav bench plan`.
pub fn plan_time(size: usize) -> Result<()> {
    let map = wavy_map(size);
    let options = PlanOptions {
        max_cot: 2.0,
        unknown_cost: None,
    };
    let far = (size as f64 - 0.5) * 0.1;
    let started = Instant::now();
    let (energy, shortest) = plan(&map, (0.05, 0.05), (far, far), &options)?;
    let seconds = started.elapsed().as_secs_f64();
    let grid = CostGrid::of(&map, &options);
    let ends = ((0, 0), (size - 1, size - 1));
    let mut alone = Vec::new();
    for objective in [Objective::Energy, Objective::Distance] {
        let started = Instant::now();
        search(&grid, ends.0, ends.1, objective, true);
        alone.push(started.elapsed().as_secs_f64() * 1000.0);
    }
    println!(
        "plan on {size} x {size} cells: energy-optimal path alone {:.0} ms, shortest alone {:.0} ms (1 thread each)",
        alone[0], alone[1]
    );
    println!(
        "plan on {size} x {size} cells, corner to corner: energy-optimal and shortest path in {:.0} ms ({:.1} m, energy / m g {:.1} m; shortest {:.1} m, {:.1} m)",
        seconds * 1000.0,
        energy.length_m,
        energy.energy_m,
        shortest.length_m,
        shortest.energy_m
    );
    Ok(())
}
