//! The path mesh (paper §III-C): a ribbon of robot width on the ground under the base, cut into
//! short quads each carrying the path COT, rasterised into a keyframe and kept where the depth
//! image confirms it is visible.

use super::path_cot::PathCot;
use super::raster::ZBuffer;
use crate::camera::Camera;
use crate::images::Gray16Image;
use crate::pose::Pose;
use crate::spec::Robot;
use crate::trajectory::TrajectorySample;
use nalgebra::{Point3, Vector3};

/// One quad of the ribbon: corners left-start, right-start, right-end, left-end (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RibbonQuad {
    /// Corners in the world frame.
    pub corners: [Point3<f64>; 4],
    /// Arc length of the quad's centre along the path.
    pub arc_m: f64,
    /// Path COT of the quad.
    pub cot: f64,
}

/// The ribbon under the whole trajectory, in quads of `quad_length_m`, lifted `lift_m` above the
/// ground against z-fighting; quads without a path COT are left out.
pub fn path_ribbon(
    trajectory: &[TrajectorySample],
    path: &PathCot,
    robot: &Robot,
    quad_length_m: f64,
    lift_m: f64,
) -> Vec<RibbonQuad> {
    let total = *path.arc_m.last().unwrap_or(&0.0);
    let edges: Vec<(Point3<f64>, Point3<f64>)> = (0..=(total / quad_length_m).floor() as usize)
        .map(|j| {
            let pose = pose_at_arc(trajectory, &path.arc_m, j as f64 * quad_length_m);
            let r = pose.0.rotation;
            let up: Vector3<f64> = r * Vector3::z();
            let left: Vector3<f64> = r * Vector3::y();
            let ground = Point3::from(pose.translation()) - up * (robot.base_height_m - lift_m);
            let half = left * (robot.width_m / 2.0);
            (ground + half, ground - half)
        })
        .collect();
    edges
        .windows(2)
        .enumerate()
        .filter_map(|(j, e)| {
            let arc_m = (j as f64 + 0.5) * quad_length_m;
            path.cot_at_arc(arc_m).map(|cot| RibbonQuad {
                corners: [e[0].0, e[0].1, e[1].1, e[1].0],
                arc_m,
                cot,
            })
        })
        .collect()
}

fn pose_at_arc(trajectory: &[TrajectorySample], arc_m: &[f64], s: f64) -> Pose {
    let i = arc_m
        .partition_point(|&a| a <= s)
        .clamp(1, trajectory.len().max(2) - 1);
    if trajectory.len() < 2 {
        return trajectory[0].world_t_base;
    }
    let (a, b) = (&trajectory[i - 1].world_t_base, &trajectory[i].world_t_base);
    let span = arc_m[i] - arc_m[i - 1];
    let f = if span > 0.0 {
        ((s - arc_m[i - 1]) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Pose(a.0.lerp_slerp(&b.0, f))
}

/// Depth tolerance for accepting a rendered label pixel against the depth image:
/// `base_m + quadratic * z²` (stereo depth error grows with the square of range).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthTolerance {
    /// Tolerance at zero range.
    pub base_m: f64,
    /// Growth with the square of the depth (1/m).
    pub quadratic_per_m: f64,
}

impl DepthTolerance {
    /// The tolerance at depth `z_m`.
    pub fn at(&self, z_m: f64) -> f64 {
        self.base_m + self.quadratic_per_m * z_m * z_m
    }
}

/// Draws `quads` seen from `world_t_camera` into `buffer` (cleared first) and returns, per pixel,
/// the COT of the ribbon where it is visible: drawn, and within `tolerance` of the depth image.
pub fn project_ribbon<'a>(
    buffer: &mut ZBuffer,
    camera: &Camera,
    world_t_camera: &Pose,
    depth: &Gray16Image,
    quads: impl Iterator<Item = &'a RibbonQuad>,
    tolerance: DepthTolerance,
    max_range_m: f64,
) -> Vec<(usize, f32)> {
    buffer.clear();
    let camera_t_world = world_t_camera.inverse();
    let eye = Point3::from(world_t_camera.translation());
    for quad in quads {
        if (quad.corners[0] - eye).norm() > max_range_m + 2.0 {
            continue;
        }
        let c = quad.corners.map(|p| camera_t_world.transform_point(&p));
        buffer.draw_triangle(camera, [c[0], c[1], c[2]], quad.cot as f32);
        buffer.draw_triangle(camera, [c[0], c[2], c[3]], quad.cot as f32);
    }
    let raw = depth.as_raw();
    buffer
        .depth
        .iter()
        .enumerate()
        .filter_map(|(i, &z)| {
            if !z.is_finite() {
                return None;
            }
            let measured = camera.depth_m(raw[i])?;
            ((z as f64 - measured).abs() <= tolerance.at(measured)).then_some((i, buffer.value[i]))
        })
        .collect()
}
