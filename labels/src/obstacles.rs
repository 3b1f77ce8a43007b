//! Non-traversable labels (paper §III-C, assumption 2): points of the cloud inside a box ahead
//! of the keyframe's base, between a minimum and maximum height above the local ground, are
//! projected into the image where the depth image confirms them.

use super::ribbon::DepthTolerance;
use cotnav_data::camera::Camera;
use cotnav_data::images::Gray16Image;
use cotnav_data::pose::Pose;
use cotnav_data::PointCloud;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Parameters of the non-traversable box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleParams {
    /// Lowest height above the local ground that counts as an obstacle.
    pub obstacle_min_height_m: f64,
    /// Highest height above the local ground that counts (overhangs above are passable).
    pub obstacle_max_height_m: f64,
    /// Half-width of the box either side of the base's x axis.
    pub half_width_m: f64,
    /// Radius a cloud point covers when splatted into the image.
    pub point_radius_m: f64,
    /// Cell size of the local-ground estimate (lowest cloud point over 5 x 5 cells).
    pub ground_cell_m: f64,
}

impl Default for ObstacleParams {
    fn default() -> Self {
        ObstacleParams {
            obstacle_min_height_m: 0.2,
            obstacle_max_height_m: 1.5,
            half_width_m: 6.0,
            point_radius_m: 0.03,
            ground_cell_m: 0.5,
        }
    }
}

/// The cloud points that stand between the box's heights above the local ground, indexed in
/// 1 m cells, built once per dataset. The local ground of a point is the lowest cloud point within
/// two `ground_cell_m` cells of it.
#[derive(Debug, Clone)]
pub struct CloudIndex {
    cell_m: f64,
    cells: HashMap<(i32, i32), Vec<[f32; 3]>>,
}

fn key(x: f64, y: f64, cell: f64) -> (i32, i32) {
    ((x / cell).floor() as i32, (y / cell).floor() as i32)
}

impl CloudIndex {
    /// Indexes the obstacle candidates of `cloud` under `params`.
    pub fn new(cloud: &PointCloud, params: &ObstacleParams) -> Self {
        let g = params.ground_cell_m;
        let mut lowest: HashMap<(i32, i32), f32> = HashMap::new();
        for p in &cloud.points {
            let z = lowest
                .entry(key(p[0] as f64, p[1] as f64, g))
                .or_insert(f32::INFINITY);
            *z = z.min(p[2]);
        }
        let ground: HashMap<(i32, i32), f32> = lowest
            .keys()
            .map(|&(cx, cy)| {
                let mut best = f32::INFINITY;
                for dy in -2..=2 {
                    for dx in -2..=2 {
                        if let Some(&z) = lowest.get(&(cx + dx, cy + dy)) {
                            best = best.min(z);
                        }
                    }
                }
                ((cx, cy), best)
            })
            .collect();
        let cell_m = 1.0;
        let mut cells: HashMap<(i32, i32), Vec<[f32; 3]>> = HashMap::new();
        for p in &cloud.points {
            let (x, y) = (p[0] as f64, p[1] as f64);
            let height = (p[2] - ground[&key(x, y, g)]) as f64;
            if height >= params.obstacle_min_height_m && height <= params.obstacle_max_height_m {
                cells.entry(key(x, y, cell_m)).or_default().push(*p);
            }
        }
        CloudIndex { cell_m, cells }
    }

    /// Candidates inside the obstacle box of a base pose: ahead of the base up to `ahead_m` and
    /// within the half-width.
    pub fn obstacle_points(
        &self,
        world_t_base: &Pose,
        ahead_m: f64,
        params: &ObstacleParams,
    ) -> Vec<Point3<f64>> {
        let base_t_world = world_t_base.inverse();
        let origin = world_t_base.translation();
        let reach = ahead_m.hypot(params.half_width_m);
        let (x0, y0) = key(origin.x - reach, origin.y - reach, self.cell_m);
        let (x1, y1) = key(origin.x + reach, origin.y + reach, self.cell_m);
        let mut found = Vec::new();
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let Some(points) = self.cells.get(&(cx, cy)) else {
                    continue;
                };
                for p in points {
                    let world = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    let local = base_t_world.transform_point(&world);
                    if local.x >= 0.0 && local.x <= ahead_m && local.y.abs() <= params.half_width_m
                    {
                        found.push(world);
                    }
                }
            }
        }
        found
    }
}

/// Pixels where obstacle points are seen: each point up to `max_range_m` is splatted over its
/// projected radius and kept where the depth image agrees within `tolerance` (so hidden points
/// label nothing).
pub fn project_obstacles(
    camera: &Camera,
    world_t_camera: &Pose,
    depth: &Gray16Image,
    points: &[Point3<f64>],
    params: &ObstacleParams,
    tolerance: DepthTolerance,
    max_range_m: f64,
) -> Vec<usize> {
    let (w, h) = (camera.width as i64, camera.height as i64);
    let raw = depth.as_raw();
    let mut hit = Vec::new();
    for p in points {
        let Some((u, v, z)) = camera.project_world(world_t_camera, p) else {
            continue;
        };
        if z < camera.min_depth_m || z > max_range_m {
            continue;
        }
        let r = (camera.fx * params.point_radius_m / z).max(0.5);
        let (u0, u1) = ((u - r).ceil() as i64, (u + r).floor() as i64);
        let (v0, v1) = ((v - r).ceil() as i64, (v + r).floor() as i64);
        for pv in v0.max(0)..=v1.min(h - 1) {
            for pu in u0.max(0)..=u1.min(w - 1) {
                let i = (pv * w + pu) as usize;
                if let Some(measured) = camera.depth_m(raw[i]) {
                    if (measured - z).abs() <= tolerance.at(measured) + params.point_radius_m {
                        hit.push(i);
                    }
                }
            }
        }
    }
    hit
}
