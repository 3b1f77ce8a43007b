//! Ingesting real recordings into dataset v1: ROS1 bags (`cotnav ingest bag`).

pub mod bag;
pub mod bag_ingest;
pub mod ros_msgs;
