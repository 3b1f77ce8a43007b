//! cotnav's data layer: dataset format v1 (docs/architecture.md §Dataset directory), its file names,
//! readers, writers and validation, the geometry types (camera, pose, keyframe) and point-cloud
//! fusion. Every other crate builds on it; it depends on none of them. No burn here: geometry and
//! I/O only.
//!
//! # Example
//!
//! A folder that is not a dataset is reported by `check`, and `Dataset::open` says which file it
//! lacks:
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let problems = cotnav_data::check::check_dataset(dir.path());
//! assert!(problems.iter().any(|p| p.file.ends_with("dataset.toml")));
//! let err = cotnav_data::Dataset::open(dir.path()).unwrap_err();
//! assert!(err.to_string().contains("dataset.toml"), "{err}");
//! ```

pub mod atomic;
pub mod camera;
pub mod check;
pub mod cloud;
pub mod colormap;
pub mod csv_table;
pub mod dataset;
pub mod error;
pub mod figure;
pub mod frame;
pub mod fusion;
pub mod gt;
pub mod images;
pub mod keyframe;
pub mod mode;
pub mod names;
pub mod pose;
pub mod power;
pub mod seed;
pub mod spec;
pub mod tables;
pub mod timing;
pub mod trajectory;
pub mod worlds;

pub use camera::{Camera, Mounting};
pub use cloud::PointCloud;
pub use dataset::Dataset;
pub use error::{DataError, Result};
pub use keyframe::Keyframe;
pub use pose::Pose;
pub use power::PowerSample;
pub use spec::{DatasetSpec, Robot};
pub use trajectory::TrajectorySample;

/// Standard gravity g in COT = P / (m g v) (m/s²).
pub const GRAVITY_MPS2: f64 = 9.80665;
