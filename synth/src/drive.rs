//! The drive: the robot following the route at a constant commanded speed (with acceleration at
//! both ends), its base pose on the terrain, and RTAB-Map-style keyframe selection.

use super::route::Route;
use super::terrain::Terrain;
use cotnav_data::pose::Pose;
use cotnav_data::spec::Robot;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// A trapezoidal speed profile along a route.
#[derive(Debug, Clone, PartialEq)]
pub struct Drive {
    /// The route driven.
    pub route: Route,
    /// Commanded cruise speed.
    pub speed_mps: f64,
    /// Acceleration and deceleration.
    pub accel_mps2: f64,
    /// Time of departure (s).
    pub start_time: f64,
}

impl Drive {
    fn ramp(&self) -> (f64, f64) {
        let t_a = self.speed_mps / self.accel_mps2;
        let s_a = 0.5 * self.accel_mps2 * t_a * t_a;
        if 2.0 * s_a > self.route.length_m() {
            let s_a = self.route.length_m() / 2.0;
            ((2.0 * s_a / self.accel_mps2).sqrt(), s_a)
        } else {
            (t_a, s_a)
        }
    }

    fn peak_speed(&self) -> f64 {
        self.ramp().0 * self.accel_mps2
    }

    /// Duration from departure to stop.
    pub fn duration_s(&self) -> f64 {
        let (t_a, s_a) = self.ramp();
        2.0 * t_a + (self.route.length_m() - 2.0 * s_a) / self.peak_speed()
    }

    /// Arc length travelled at time `t` (absolute).
    pub fn arc_at(&self, t: f64) -> f64 {
        let (t_a, s_a) = self.ramp();
        let (v, a) = (self.peak_speed(), self.accel_mps2);
        let total = self.duration_s();
        let dt = (t - self.start_time).clamp(0.0, total);
        if dt < t_a {
            0.5 * a * dt * dt
        } else if dt < total - t_a {
            s_a + v * (dt - t_a)
        } else {
            self.route.length_m() - 0.5 * a * (total - dt).powi(2)
        }
    }

    /// Speed over ground at time `t` (absolute).
    pub fn speed_at(&self, t: f64) -> f64 {
        let (t_a, _) = self.ramp();
        let total = self.duration_s();
        let dt = t - self.start_time;
        if !(0.0..=total).contains(&dt) {
            0.0
        } else if dt < t_a {
            self.accel_mps2 * dt
        } else if dt < total - t_a {
            self.peak_speed()
        } else {
            self.accel_mps2 * (total - dt)
        }
    }

    /// `world_T_base` at arc length `s`: on the ground, base frame `base_height_m` above it,
    /// x along the route, z along the terrain normal.
    pub fn base_pose(&self, terrain: &Terrain, robot: &Robot, s: f64) -> Pose {
        let [x, y] = self.route.position(s);
        let yaw = self.route.heading(s);
        let (gx, gy) = terrain.relief.gradient(x, y);
        let up = Vector3::new(-gx, -gy, 1.0).normalize();
        let forward = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let x_axis = (forward - up * forward.dot(&up)).normalize();
        let y_axis = up.cross(&x_axis);
        let rotation =
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_axis, y_axis, up]));
        let position = Vector3::new(x, y, terrain.height(x, y)) + up * robot.base_height_m;
        Pose::new(position, UnitQuaternion::from_rotation_matrix(&rotation))
    }

    /// Sample times at `hz` from departure to stop.
    pub fn sample_times(&self, hz: f64) -> Vec<f64> {
        let n = (self.duration_s() * hz).floor() as usize;
        (0..=n).map(|i| self.start_time + i as f64 / hz).collect()
    }
}

/// Indices of the camera frames RTAB-Map would keep as keyframes: the first, then each that
/// moved `distance_m` or turned `angle_rad` since the last kept one.
pub fn select_keyframes(poses: &[Pose], distance_m: f64, angle_rad: f64) -> Vec<usize> {
    let mut kept: Vec<usize> = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let keep = match kept.last() {
            None => true,
            Some(&j) => {
                let last = &poses[j];
                let moved = (pose.translation() - last.translation()).norm();
                let turned = last.0.rotation.angle_to(&pose.0.rotation);
                moved >= distance_m || turned >= angle_rad
            }
        };
        if keep {
            kept.push(i);
        }
    }
    kept
}
