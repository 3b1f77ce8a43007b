//! Keyframes: the RGB-D frames SLAM kept (paper §III-B), one row of `keyframes.csv` each.

use crate::pose::{Pose, TumPose};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Columns of `keyframes.csv`, in order.
pub const KEYFRAME_COLUMNS: [&str; 11] = [
    "id",
    "timestamp",
    "rgb",
    "depth",
    "tx",
    "ty",
    "tz",
    "qx",
    "qy",
    "qz",
    "qw",
];

/// One keyframe: its images (paths relative to the dataset folder) and `world_T_camera`
/// (optical frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframe {
    /// Identifier, also the stem of its image files.
    pub id: u32,
    /// Capture time (s).
    pub timestamp: f64,
    /// 8-bit RGB PNG, relative to the dataset folder.
    pub rgb: PathBuf,
    /// 16-bit depth PNG, relative to the dataset folder.
    pub depth: PathBuf,
    /// Pose of the camera's optical frame in the world.
    pub world_t_camera: Pose,
}

impl Keyframe {
    /// The conventional file name stem of keyframe `id` (`000042`).
    pub fn stem(id: u32) -> String {
        format!("{id:06}")
    }

    /// A keyframe whose images sit at the conventional `rgb/<id>.png` and `depth/<id>.png`.
    pub fn with_default_paths(id: u32, timestamp: f64, world_t_camera: Pose) -> Self {
        let stem = Self::stem(id);
        Keyframe {
            id,
            timestamp,
            rgb: PathBuf::from(format!("rgb/{stem}.png")),
            depth: PathBuf::from(format!("depth/{stem}.png")),
            world_t_camera,
        }
    }

    /// The stem used for this keyframe's derived files (`gt/`, `labels/`, `masks/`).
    pub fn file_stem(&self) -> String {
        Self::stem(self.id)
    }
}

/// A row of `keyframes.csv` as written, before validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyframeRow {
    /// Keyframe identifier.
    pub id: u32,
    /// Capture time (s).
    pub timestamp: f64,
    /// RGB image path.
    pub rgb: String,
    /// Depth image path.
    pub depth: String,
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

impl KeyframeRow {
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

    /// The keyframe of the row.
    pub fn to_keyframe(&self) -> Keyframe {
        Keyframe {
            id: self.id,
            timestamp: self.timestamp,
            rgb: PathBuf::from(&self.rgb),
            depth: PathBuf::from(&self.depth),
            world_t_camera: self.tum().to_pose(),
        }
    }

    /// The row of a keyframe.
    pub fn from_keyframe(k: &Keyframe) -> Self {
        let t = k.world_t_camera.to_tum();
        KeyframeRow {
            id: k.id,
            timestamp: k.timestamp,
            rgb: k.rgb.to_string_lossy().into_owned(),
            depth: k.depth.to_string_lossy().into_owned(),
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
