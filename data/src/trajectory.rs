//! The robot's trajectory: `world_T_base` at 10 Hz or more (`trajectory.csv`), the path along
//! which the path COT of paper §III-C is computed.

use crate::pose::{Pose, TumPose};
use serde::{Deserialize, Serialize};

/// Columns of `trajectory.csv`, in order.
pub const TRAJECTORY_COLUMNS: [&str; 8] = ["timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"];

/// One trajectory sample: where the base frame was at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySample {
    /// Time (s).
    pub timestamp: f64,
    /// Pose of the base frame in the world.
    pub world_t_base: Pose,
}

/// A row of `trajectory.csv` as written, before validation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Time (s).
    pub timestamp: f64,
    /// Translation x.
    pub tx: f64,
    /// Translation y.
    pub ty: f64,
    /// Translation z.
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

impl TrajectoryRow {
    /// The pose numbers of the row.
    pub fn tum(&self) -> TumPose {
        TumPose {
            tx: self.tx,
            ty: self.ty,
            tz: self.tz,
            qx: self.qx,
            qy: self.qy,
            qz: self.qz,
            qw: self.qw,
        }
    }

    /// The sample of the row.
    pub fn to_sample(&self) -> TrajectorySample {
        TrajectorySample {
            timestamp: self.timestamp,
            world_t_base: self.tum().to_pose(),
        }
    }

    /// The row of a sample.
    pub fn from_sample(s: &TrajectorySample) -> Self {
        let t = s.world_t_base.to_tum();
        TrajectoryRow {
            timestamp: s.timestamp,
            tx: t.tx,
            ty: t.ty,
            tz: t.tz,
            qx: t.qx,
            qy: t.qy,
            qz: t.qz,
            qw: t.qw,
        }
    }
}
