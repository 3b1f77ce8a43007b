//! Point-cloud fusion from keyframe depth with a voxel filter, as RTAB-Map exports its cloud
//! (paper §III-B): for recordings without a cloud and for the synthetic world.

use crate::camera::Camera;
use crate::images::{Gray16Image, RgbImage};
use crate::pose::Pose;
use crate::PointCloud;
use nalgebra::Point3;
use std::collections::HashMap;

/// Sum of the points of one voxel (position in f64 for an exact mean, colour in u32).
#[derive(Debug, Clone, Copy, Default)]
pub struct VoxelSum {
    position: [f64; 3],
    color: [u32; 3],
    count: u32,
}

impl VoxelSum {
    fn add(&mut self, other: &VoxelSum) {
        for i in 0..3 {
            self.position[i] += other.position[i];
            self.color[i] += other.color[i];
        }
        self.count += other.count;
    }
}

/// The voxels one keyframe's depth fills, keyed by integer voxel coordinates.
pub type KeyframeVoxels = HashMap<[i32; 3], VoxelSum>;

/// Back-projects every `stride`-th pixel with valid depth of one keyframe into the world and
/// sums the points per voxel of side `voxel_m`.
pub fn keyframe_voxels(
    camera: &Camera,
    world_t_camera: &Pose,
    depth: &Gray16Image,
    rgb: &RgbImage,
    voxel_m: f64,
    stride: u32,
) -> KeyframeVoxels {
    let mut voxels = KeyframeVoxels::new();
    let stride = stride.max(1) as usize;
    for v in (0..depth.height()).step_by(stride) {
        for u in (0..depth.width()).step_by(stride) {
            let Some(z) = camera.depth_m(depth.get_pixel(u, v).0[0]) else {
                continue;
            };
            if !camera.depth_in_range(z) {
                continue;
            }
            let p = world_t_camera.transform_point(&camera.back_project(u as f64, v as f64, z));
            let key = voxel_key(&p, voxel_m);
            let c = rgb.get_pixel(u, v).0;
            let sum = voxels.entry(key).or_default();
            sum.add(&VoxelSum {
                position: [p.x, p.y, p.z],
                color: [c[0] as u32, c[1] as u32, c[2] as u32],
                count: 1,
            });
        }
    }
    voxels
}

fn voxel_key(p: &Point3<f64>, voxel_m: f64) -> [i32; 3] {
    [
        (p.x / voxel_m).floor() as i32,
        (p.y / voxel_m).floor() as i32,
        (p.z / voxel_m).floor() as i32,
    ]
}

/// The global voxel grid the keyframes are fused into, one point per voxel (the mean of its
/// points), in keyframe order so the result does not depend on scheduling.
#[derive(Debug, Default)]
pub struct CloudFusion {
    voxels: HashMap<[i32; 3], VoxelSum>,
    colored: bool,
}

impl CloudFusion {
    /// An empty fusion.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one keyframe's voxels; call in keyframe order.
    pub fn add(&mut self, keyframe: &KeyframeVoxels) {
        self.colored = true;
        for (key, sum) in keyframe {
            self.voxels.entry(*key).or_default().add(sum);
        }
    }

    /// Adds world points without colour (a LiDAR scan) into voxels of side `voxel_m`; a fusion
    /// of such points alone gives a cloud without colours.
    pub fn add_points(&mut self, points: impl IntoIterator<Item = Point3<f64>>, voxel_m: f64) {
        for p in points {
            self.voxels
                .entry(voxel_key(&p, voxel_m))
                .or_default()
                .add(&VoxelSum {
                    position: [p.x, p.y, p.z],
                    color: [0; 3],
                    count: 1,
                });
        }
    }

    /// The fused cloud with colours, points sorted by voxel.
    pub fn into_cloud(self) -> PointCloud {
        let mut voxels: Vec<_> = self.voxels.into_iter().collect();
        voxels.sort_unstable_by_key(|(key, _)| *key);
        let mut points = Vec::with_capacity(voxels.len());
        let mut colors = Vec::with_capacity(voxels.len());
        for (_, s) in voxels {
            let n = s.count as f64;
            points.push([
                (s.position[0] / n) as f32,
                (s.position[1] / n) as f32,
                (s.position[2] / n) as f32,
            ]);
            let c = |i: usize| ((s.color[i] as f64 / n).round()) as u8;
            colors.push([c(0), c(1), c(2)]);
        }
        PointCloud {
            points,
            colors: self.colored.then_some(colors),
        }
    }
}
