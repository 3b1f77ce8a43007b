//! A recording `cotnav ingest bag` reads: a ROS1 bag or a ROS2 bag (rosbag2, SQLite or MCAP),
//! told apart by what is at the path, with one interface over both.

use crate::bag::{Bag, Topic, Visitor};
use crate::ros2_bag::{is_ros2, Ros2Bag};
use crate::ros_msgs::Wire;
use cotnav_data::error::Result;
use std::collections::BTreeMap;
use std::path::Path;

/// An opened recording.
pub enum Recording {
    /// A ROS1 bag file.
    Ros1(Bag),
    /// A rosbag2 folder or storage file.
    Ros2(Ros2Bag),
}

impl Recording {
    /// Opens `path`: a rosbag2 where it is a folder or a `.db3` / `.mcap` file, else a ROS1 bag.
    pub fn open(path: &Path) -> Result<Self> {
        Ok(if is_ros2(path) {
            Recording::Ros2(Ros2Bag::open(path)?)
        } else {
            Recording::Ros1(Bag::open(path)?)
        })
    }

    /// How its messages are serialised.
    pub fn wire(&self) -> Wire {
        match self {
            Recording::Ros1(_) => Wire::Ros1,
            Recording::Ros2(_) => Wire::Cdr,
        }
    }

    /// Bytes of its files.
    pub fn bytes(&self) -> u64 {
        match self {
            Recording::Ros1(b) => b.bytes,
            Recording::Ros2(b) => b.bytes,
        }
    }

    /// Every message: `visit(topic, msgtype, time, data)`, `msgtype` as ROS1 names it.
    pub fn for_each(&self, visit: &mut Visitor) -> Result<()> {
        match self {
            Recording::Ros1(b) => b.for_each(visit),
            Recording::Ros2(b) => b.for_each(visit),
        }
    }

    /// The message definition of every type it holds, by type as ROS1 names it (none for a
    /// SQLite rosbag2 older than Iron).
    pub fn definitions(&self) -> Result<BTreeMap<String, String>> {
        match self {
            Recording::Ros1(b) => b.definitions(),
            Recording::Ros2(b) => b.definitions(),
        }
    }

    /// The topics with their types and message counts.
    pub fn topics(&self) -> Result<BTreeMap<String, Topic>> {
        let mut topics: BTreeMap<String, Topic> = BTreeMap::new();
        self.for_each(&mut |topic, msgtype, _, _| {
            topics
                .entry(topic.to_string())
                .or_insert_with(|| Topic {
                    msgtype: msgtype.to_string(),
                    messages: 0,
                })
                .messages += 1;
            Ok(())
        })?;
        Ok(topics)
    }
}
