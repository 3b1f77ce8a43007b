//! Ingesting real recordings into dataset v1: ROS1 bags (`cotnav ingest bag`) and TUM RGB-D
//! folders (`cotnav ingest tum`).

pub mod bag;
pub mod bag_ingest;
pub mod bench;
pub mod keyframes;
pub mod output;
pub mod ros_msgs;
pub mod tum;
