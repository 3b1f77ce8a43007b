//! The path mesh (paper §III-C): a ribbon of robot width on the ground under the base, cut into
//! short quads each carrying the path COT, rasterised into a keyframe and kept where the depth
//! image confirms it is visible.

use super::path_cot::PathCot;
use super::raster::ZBuffer;
use cotnav_data::camera::Camera;
use cotnav_data::images::Gray16Image;
use cotnav_data::pose::Pose;
use cotnav_data::spec::Robot;
use cotnav_data::trajectory::TrajectorySample;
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
    /// Mode the quad was driven in (index into the dataset's modes).
    pub mode: usize,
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
                mode: path.mode_at_arc(arc_m),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path_cot::{path_cot, PathCotParams};
    use crate::testing::{battery_log, straight_drive};
    use cotnav_data::camera::Mounting;
    use std::path::Path;

    fn robot() -> Robot {
        Robot {
            width_m: 0.5,
            base_height_m: 0.1,
            ..crate::testing::robot()
        }
    }

    fn camera() -> Camera {
        Camera {
            width: 200,
            height: 150,
            fx: 100.0,
            fy: 100.0,
            cx: 99.5,
            cy: 74.5,
            depth_scale: 0.001,
            min_depth_m: 0.2,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.9], 20f64.to_radians()),
        }
    }

    /// A straight 20 m drive along x on flat ground at z = 0, with constant power.
    fn straight() -> (Vec<TrajectorySample>, PathCot) {
        let trajectory = straight_drive(25.0, 0.1, |_| 0.8);
        let power = battery_log(25.0, |_| 24.0, None);
        let path = path_cot(
            &trajectory,
            &power,
            &robot(),
            &PathCotParams::default(),
            &[cotnav_data::mode::Mode::drive()],
            Path::new("power.csv"),
        )
        .unwrap();
        (trajectory, path)
    }

    /// The depth image of flat ground at z = 0 seen from `world_t_camera` (0 above the horizon).
    fn flat_depth(camera: &Camera, world_t_camera: &Pose) -> Gray16Image {
        let r = world_t_camera.0.rotation;
        let eye = world_t_camera.translation();
        Gray16Image::from_fn(camera.width, camera.height, |u, v| {
            let d = r * camera.ray(u as f64, v as f64);
            if d.z >= -1e-9 {
                return image::Luma([0]);
            }
            let scale = -eye.z / d.z;
            image::Luma([camera.depth_raw(scale)])
        })
    }

    const TOLERANCE: DepthTolerance = DepthTolerance {
        base_m: 0.05,
        quadratic_per_m: 0.005,
    };

    #[test]
    fn a_straight_drive_gives_a_ribbon_of_the_expected_width_at_a_known_range() {
        let (trajectory, path) = straight();
        let quads = path_ribbon(&trajectory, &path, &robot(), 0.1, 0.0);
        let cam = camera();
        let world_t_camera = trajectory[0]
            .world_t_base
            .compose(&cam.base_t_camera.pose());
        let depth = flat_depth(&cam, &world_t_camera);
        let mut buffer = ZBuffer::new(200, 150);
        let pixels = project_ribbon(
            &mut buffer,
            &cam,
            &world_t_camera,
            &depth,
            quads.iter(),
            TOLERANCE,
            10.0,
        );
        assert!(!pixels.is_empty());
        let expected_cot = 24.0 / (3.0 * cotnav_data::GRAVITY_MPS2 * 0.8);
        assert!(pixels
            .iter()
            .all(|&(_, c)| (c as f64 - expected_cot).abs() < 0.02));
        // Row 100 looks down by 20 deg + atan(25.5 / 100); the camera is 0.1 + 0.9 m up, so the
        // ground there is at optical depth z = 1.0 cos(a) / sin(20 deg + a) = 1.719 m; a 0.5 m
        // wide ribbon spans fx * 0.5 / z = 29.1 pixels.
        let a = (25.5f64 / 100.0).atan();
        let z = 1.0 * a.cos() / (20f64.to_radians() + a).sin();
        assert!((buffer.depth[100 * 200 + 100] as f64 - z).abs() < 1e-4);
        let expected = 100.0 * 0.5 / z;
        let in_row: Vec<usize> = pixels
            .iter()
            .filter(|(i, _)| i / 200 == 100)
            .map(|(i, _)| i % 200)
            .collect();
        assert!(
            (in_row.len() as f64 - expected).abs() <= 1.5,
            "{} pixels, expected {expected:.1}",
            in_row.len()
        );
        let centre = in_row.iter().sum::<usize>() as f64 / in_row.len() as f64;
        assert!(
            (centre - 99.5).abs() < 1.0,
            "ribbon centred at column {centre}"
        );
    }

    #[test]
    fn an_obstacle_between_camera_and_ribbon_hides_it() {
        let (trajectory, path) = straight();
        let quads = path_ribbon(&trajectory, &path, &robot(), 0.1, 0.0);
        let cam = camera();
        let world_t_camera = trajectory[0]
            .world_t_base
            .compose(&cam.base_t_camera.pose());
        let mut depth = flat_depth(&cam, &world_t_camera);
        // A box 1 m in front of the camera (the ribbon there is 1.45 m away or more) covering
        // rows 60..110 of columns 80..120.
        for v in 60..110 {
            for u in 80..120 {
                depth.put_pixel(u, v, image::Luma([1000]));
            }
        }
        let mut buffer = ZBuffer::new(200, 150);
        let pixels = project_ribbon(
            &mut buffer,
            &cam,
            &world_t_camera,
            &depth,
            quads.iter(),
            TOLERANCE,
            10.0,
        );
        let hidden = |i: usize| (60..110).contains(&(i / 200)) && (80..120).contains(&(i % 200));
        assert!(
            pixels.iter().all(|(i, _)| !hidden(*i)),
            "ribbon drawn through the obstacle"
        );
        assert!(
            pixels.iter().any(|(i, _)| i / 200 >= 110),
            "ribbon below the obstacle stays"
        );
    }
}
