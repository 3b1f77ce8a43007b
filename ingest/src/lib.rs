//! Ingesting real recordings into dataset v1: ROS1 and ROS2 bags (`cotnav ingest bag`) and TUM
//! RGB-D folders (`cotnav ingest tum`).
//!
//! # Example
//!
//! A pose file in the TUM format, read and interpolated between its stamps:
//! ```
//! use cotnav_ingest::keyframes::{pose_at, read_tum};
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("poses.txt");
//! std::fs::write(&path, "# t tx ty tz qx qy qz qw\n0.0 0 0 0 0 0 0 1\n1.0 2 0 0 0 0 0 1\n").unwrap();
//! let trajectory = read_tum(&path).unwrap();
//! let halfway = pose_at(&trajectory, 0.5).unwrap();
//! assert!((halfway.0.translation.vector.x - 1.0).abs() < 1e-12);
//! assert!(pose_at(&trajectory, 1.5).is_none());
//! ```

pub mod bag;
pub mod bag_ingest;
pub mod bench;
pub mod colour;
pub mod compressed_depth;
pub mod frames;
pub mod keyframes;
pub mod lidar_depth;
pub mod modes;
pub mod msg_def;
pub mod output;
pub mod recording;
pub mod rectify;
pub mod ros2_bag;
pub mod ros_msgs;
pub mod tum;
