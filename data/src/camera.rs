//! The pinhole RGB-D camera: intrinsics, depth encoding, mounting, and the projection used by
//! every stage (label rasterisation §III-C, BEV back-projection §III-G).

use crate::pose::{Pose, TumPose};
use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Mounting of the camera's optical frame (x right, y down, z forward) on the robot's base frame
/// (x forward, y left, z up), as `[camera.base_T_camera]` in `dataset.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mounting {
    /// Position of the optical centre in the base frame (m).
    pub translation: [f64; 3],
    /// Orientation of the optical frame in the base frame, quaternion x y z w.
    pub quaternion_xyzw: [f64; 4],
}

impl Mounting {
    /// The seven TUM numbers of `base_T_camera`.
    pub fn to_tum(&self) -> TumPose {
        let [tx, ty, tz] = self.translation;
        let [qx, qy, qz, qw] = self.quaternion_xyzw;
        TumPose {
            tx,
            ty,
            tz,
            qx,
            qy,
            qz,
            qw,
        }
    }

    /// `base_T_camera` as a pose.
    pub fn pose(&self) -> Pose {
        self.to_tum().to_pose()
    }

    /// The mounting whose `base_T_camera` is `pose`.
    pub fn from_pose(pose: &Pose) -> Self {
        let t = pose.to_tum();
        Mounting {
            translation: [t.tx, t.ty, t.tz],
            quaternion_xyzw: [t.qx, t.qy, t.qz, t.qw],
        }
    }

    /// The mounting for a camera at `translation` on the base, looking along the base's x axis
    /// and pitched down by `pitch_down_rad`.
    pub fn looking_forward(translation: [f64; 3], pitch_down_rad: f64) -> Self {
        let align = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix(
            &nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0),
        ));
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch_down_rad);
        let q: Quaternion<f64> = (pitch * align).into_inner();
        Mounting {
            translation,
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        }
    }
}

/// The camera of `dataset.toml`: pinhole intrinsics in pixels with the OpenCV convention
/// (the centre of pixel column `u` is at x = u), 16-bit depth in units of `depth_scale` metres,
/// its valid range, and its mounting on the base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Image width in pixels (RGB and depth are registered and of equal size).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Metres per unit of the 16-bit depth PNG (0.001 for millimetres).
    pub depth_scale: f64,
    /// Nearest valid depth.
    pub min_depth_m: f64,
    /// Farthest valid depth (also the depth normalisation of the models).
    pub max_depth_m: f64,
    /// Mounting on the base frame.
    #[serde(rename = "base_T_camera")]
    pub base_t_camera: Mounting,
}

impl Camera {
    /// The pixel (u, v) a point in the optical frame projects to, or `None` behind the camera.
    pub fn project(&self, p_camera: &Point3<f64>) -> Option<(f64, f64)> {
        if p_camera.z <= 1e-9 {
            return None;
        }
        Some((
            self.fx * p_camera.x / p_camera.z + self.cx,
            self.fy * p_camera.y / p_camera.z + self.cy,
        ))
    }

    /// The pixel a world point projects to, seen from `world_t_camera`, with its depth (optical z).
    pub fn project_world(
        &self,
        world_t_camera: &Pose,
        p_world: &Point3<f64>,
    ) -> Option<(f64, f64, f64)> {
        let p = world_t_camera.0.inverse_transform_point(p_world);
        self.project(&p).map(|(u, v)| (u, v, p.z))
    }

    /// The optical-frame point at pixel (u, v) with depth `depth_m` (optical z, not ray length).
    pub fn back_project(&self, u: f64, v: f64, depth_m: f64) -> Point3<f64> {
        Point3::new(
            (u - self.cx) / self.fx * depth_m,
            (v - self.cy) / self.fy * depth_m,
            depth_m,
        )
    }

    /// The optical-frame ray through pixel (u, v), scaled so that its z is 1.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// Whether a metric depth lies in the camera's valid range.
    pub fn depth_in_range(&self, depth_m: f64) -> bool {
        depth_m >= self.min_depth_m && depth_m <= self.max_depth_m
    }

    /// The depth in metres encoded by a 16-bit PNG value (0 = no return).
    pub fn depth_m(&self, raw: u16) -> Option<f64> {
        (raw != 0).then_some(raw as f64 * self.depth_scale)
    }

    /// The first intrinsic that no projection could use, as `dataset.toml` names it, with what
    /// was found and expected: positive, finite focal lengths, a finite principal point and a
    /// positive image size.
    pub fn first_invalid_intrinsic(&self) -> Option<(&'static str, String)> {
        for (field, value) in [("camera.fx", self.fx), ("camera.fy", self.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Some((field, format!("found {value}, expected a positive number")));
            }
        }
        for (field, value) in [("camera.cx", self.cx), ("camera.cy", self.cy)] {
            if !value.is_finite() {
                return Some((field, format!("found {value}, expected a finite number")));
            }
        }
        if self.width == 0 || self.height == 0 {
            return Some(("camera.width", "expected a positive image size".into()));
        }
        None
    }

    /// The first field of the depth encoding and range that cannot be right, as `dataset.toml`
    /// names it, with what was found and expected: a positive depth scale and
    /// 0 <= `min_depth_m` < `max_depth_m`.
    pub fn first_invalid_depth_range(&self) -> Option<(&'static str, String)> {
        for (field, value) in [
            ("camera.depth_scale", self.depth_scale),
            ("camera.max_depth_m", self.max_depth_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Some((field, format!("found {value}, expected a positive number")));
            }
        }
        if !(self.min_depth_m >= 0.0 && self.min_depth_m < self.max_depth_m) {
            return Some((
                "camera.min_depth_m",
                format!(
                    "found {}, expected 0 <= min_depth_m < max_depth_m ({})",
                    self.min_depth_m, self.max_depth_m
                ),
            ));
        }
        None
    }

    /// The 16-bit PNG value encoding `depth_m`, 0 outside the valid range.
    pub fn depth_raw(&self, depth_m: f64) -> u16 {
        if !self.depth_in_range(depth_m) {
            return 0;
        }
        (depth_m / self.depth_scale)
            .round()
            .clamp(1.0, u16::MAX as f64) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(mounting: Mounting) -> Camera {
        Camera {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 400.0,
            cx: 320.0,
            cy: 240.0,
            depth_scale: 0.001,
            min_depth_m: 0.3,
            max_depth_m: 10.0,
            base_t_camera: mounting,
        }
    }

    #[test]
    fn level_camera_projects_a_world_point_to_the_hand_computed_pixel() {
        let cam = camera(Mounting::looking_forward([0.0, 0.0, 0.0], 0.0));
        // Base at (1, 0, 0.5) facing +x: the optical frame is x = -y_world, y = -z_world, z = x_world.
        let base = Pose::new(Vector3::new(1.0, 0.0, 0.5), UnitQuaternion::identity());
        let world_t_camera = base.compose(&cam.base_t_camera.pose());
        let (u, v, z) = cam
            .project_world(&world_t_camera, &Point3::new(5.0, -1.0, 0.0))
            .unwrap();
        // relative (4, -1, -0.5): optical (1, 0.5, 4): u = 500 * 1/4 + 320, v = 400 * 0.5/4 + 240.
        assert!((u - 445.0).abs() < 1e-9, "u = {u}");
        assert!((v - 290.0).abs() < 1e-9, "v = {v}");
        assert!((z - 4.0).abs() < 1e-9);
    }

    #[test]
    fn pitched_camera_sees_the_ground_point_on_its_axis_at_the_principal_point() {
        let pitch = 30f64.to_radians();
        let cam = camera(Mounting::looking_forward([0.0, 0.0, 1.0], pitch));
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 90f64.to_radians());
        let base = Pose::new(Vector3::new(2.0, 3.0, 0.0), yaw);
        let world_t_camera = base.compose(&cam.base_t_camera.pose());
        // Facing +y, 1 m high, 30 degrees down: the axis meets the ground 1/tan(30) m ahead.
        let ahead = 1.0 / pitch.tan();
        let (u, v, z) = cam
            .project_world(&world_t_camera, &Point3::new(2.0, 3.0 + ahead, 0.0))
            .unwrap();
        assert!(
            (u - 320.0).abs() < 1e-9 && (v - 240.0).abs() < 1e-9,
            "({u}, {v})"
        );
        assert!(
            (z - 2.0).abs() < 1e-9,
            "distance along the axis is 1/sin(30) = 2, got {z}"
        );
        let back = world_t_camera.transform_point(&cam.back_project(u, v, z));
        assert!((back - Point3::new(2.0, 3.0 + ahead, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn points_behind_the_camera_do_not_project() {
        let cam = camera(Mounting::looking_forward([0.0, 0.0, 0.0], 0.0));
        assert_eq!(cam.project(&Point3::new(0.0, 0.0, -1.0)), None);
    }

    #[test]
    fn intrinsics_and_depth_ranges_that_cannot_be_right_are_named_by_field() {
        let good = camera(Mounting::looking_forward([0.0, 0.0, 0.0], 0.0));
        assert_eq!(good.first_invalid_intrinsic(), None);
        assert_eq!(good.first_invalid_depth_range(), None);
        let intrinsic = |change: fn(&mut Camera)| {
            let mut c = good.clone();
            change(&mut c);
            c.first_invalid_intrinsic().map(|(field, _)| field)
        };
        assert_eq!(intrinsic(|c| c.fx = 0.0), Some("camera.fx"));
        assert_eq!(intrinsic(|c| c.fy = f64::NAN), Some("camera.fy"));
        assert_eq!(intrinsic(|c| c.cy = f64::INFINITY), Some("camera.cy"));
        assert_eq!(intrinsic(|c| c.height = 0), Some("camera.width"));
        let range = |min_depth_m, max_depth_m| {
            Camera {
                min_depth_m,
                max_depth_m,
                ..good.clone()
            }
            .first_invalid_depth_range()
        };
        assert_eq!(
            range(0.3, 0.0),
            Some((
                "camera.max_depth_m",
                "found 0, expected a positive number".into()
            ))
        );
        assert_eq!(range(12.0, 10.0).unwrap().0, "camera.min_depth_m");
        assert_eq!(range(-0.1, 10.0).unwrap().0, "camera.min_depth_m");
        assert_eq!(range(0.0, 10.0), None);
    }

    #[test]
    fn depth_encoding_round_trips_and_zeroes_out_of_range() {
        let cam = camera(Mounting::looking_forward([0.0, 0.0, 0.0], 0.0));
        assert_eq!(cam.depth_raw(1.2345), 1235);
        assert_eq!(cam.depth_m(1235), Some(1.235));
        assert_eq!(cam.depth_raw(10.5), 0);
        assert_eq!(cam.depth_raw(0.1), 0);
        assert_eq!(cam.depth_m(0), None);
    }
}
