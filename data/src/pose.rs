//! Rigid poses in the TUM convention (translation, then quaternion x y z w), as RTAB-Map and
//! TUM RGB-D export them (docs/architecture.md §Dataset directory).

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Tolerance on |q| - 1 for a quaternion to count as a rotation.
pub const UNIT_QUATERNION_TOLERANCE: f64 = 1e-3;

/// A pose `a_T_b` mapping points of frame b into frame a (e.g. `world_T_camera`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose(pub Isometry3<f64>);

/// A pose as the seven numbers of a TUM line, before any check that the quaternion is unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TumPose {
    /// Translation x (m).
    pub tx: f64,
    /// Translation y (m).
    pub ty: f64,
    /// Translation z (m).
    pub tz: f64,
    /// Quaternion x.
    pub qx: f64,
    /// Quaternion y.
    pub qy: f64,
    /// Quaternion z.
    pub qz: f64,
    /// Quaternion w.
    pub qw: f64,
}

impl TumPose {
    /// The Euclidean norm of the quaternion (1 for a rotation).
    pub fn quaternion_norm(&self) -> f64 {
        (self.qx * self.qx + self.qy * self.qy + self.qz * self.qz + self.qw * self.qw).sqrt()
    }

    /// Whether all seven numbers are finite and the quaternion is unit within
    /// [`UNIT_QUATERNION_TOLERANCE`].
    pub fn is_valid(&self) -> bool {
        let values = [
            self.tx, self.ty, self.tz, self.qx, self.qy, self.qz, self.qw,
        ];
        values.iter().all(|v| v.is_finite())
            && (self.quaternion_norm() - 1.0).abs() <= UNIT_QUATERNION_TOLERANCE
    }

    /// The pose; a quaternion off unit by more than rounding is renormalised.
    pub fn to_pose(&self) -> Pose {
        let raw = Quaternion::new(self.qw, self.qx, self.qy, self.qz);
        let q = if (raw.norm() - 1.0).abs() < 1e-12 {
            UnitQuaternion::new_unchecked(raw)
        } else {
            UnitQuaternion::from_quaternion(raw)
        };
        Pose(Isometry3::from_parts(
            Translation3::new(self.tx, self.ty, self.tz),
            q,
        ))
    }
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Pose(Isometry3::identity())
    }

    /// A pose from a translation and a rotation.
    pub fn new(translation: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Pose(Isometry3::from_parts(translation.into(), rotation))
    }

    /// The seven TUM numbers of this pose.
    pub fn to_tum(&self) -> TumPose {
        let t = self.0.translation.vector;
        let q = self.0.rotation.into_inner();
        TumPose {
            tx: t.x,
            ty: t.y,
            tz: t.z,
            qx: q.i,
            qy: q.j,
            qz: q.k,
            qw: q.w,
        }
    }

    /// The translation part (the origin of frame b in frame a).
    pub fn translation(&self) -> Vector3<f64> {
        self.0.translation.vector
    }

    /// Maps a point of frame b into frame a.
    pub fn transform_point(&self, p: &Point3<f64>) -> Point3<f64> {
        self.0.transform_point(p)
    }

    /// The inverse pose `b_T_a`.
    pub fn inverse(&self) -> Pose {
        Pose(self.0.inverse())
    }

    /// The composition `a_T_c = self (a_T_b) * other (b_T_c)`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose(self.0 * other.0)
    }
}
