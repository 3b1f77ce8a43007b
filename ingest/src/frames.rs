//! The robot's frame tree as a recording's tf2_msgs/TFMessage topics give it (`/tf_static`, and
//! `/tf` for mounts a robot publishes there): where the camera, or a LiDAR, sits on the base,
//! so that `cotnav ingest bag` needs no `--base-frame-offset` for a robot whose URDF is
//! published. A mount is taken as constant: a static transform wins over a dynamic one, and of
//! a dynamic edge the first message is kept. Frame names are compared as tf2 compares them,
//! without a leading `/` (ROS1's tf wrote `/base_link`, tf2 and ROS2 `base_link`).
//!
//! # Example
//!
//! A camera on a mast, its optical frame turned from the mast's:
//! ```
//! use cotnav_data::pose::Pose;
//! use cotnav_ingest::frames::FrameTree;
//! use nalgebra::{UnitQuaternion, Vector3};
//! let mut tree = FrameTree::default();
//! let up = Pose::new(Vector3::new(0.1, 0.0, 0.5), UnitQuaternion::identity());
//! let turned = Pose::new(Vector3::zeros(), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3));
//! tree.add("base_link", "mast", up, true);
//! tree.add("mast", "camera_optical", turned, true);
//! let base_t_camera = tree.between("base_link", "camera_optical").unwrap();
//! assert!((base_t_camera.translation() - Vector3::new(0.1, 0.0, 0.5)).norm() < 1e-12);
//! let back = tree.between("camera_optical", "base_link").unwrap();
//! assert!((back.compose(&base_t_camera).translation()).norm() < 1e-12);
//! assert!(tree.between("base_link", "lidar").is_none());
//! ```

use cotnav_data::pose::Pose;
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// A frame's name as tf2 reads it: without a leading `/`.
pub fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// The transforms between frames, `parent_T_child` per edge.
#[derive(Debug, Clone, Default)]
pub struct FrameTree {
    /// (parent, child) -> (parent_T_child, whether it came from a static topic).
    edges: BTreeMap<(String, String), (Pose, bool)>,
}

impl FrameTree {
    /// Adds the transform `parent_T_child`; `fixed` for one of a static topic (`/tf_static`),
    /// which replaces a dynamic one; a dynamic one never replaces what is there.
    pub fn add(&mut self, parent: &str, child: &str, parent_t_child: Pose, fixed: bool) {
        let key = (frame(parent).to_owned(), frame(child).to_owned());
        match self.edges.get(&key) {
            Some((_, true)) => {}
            Some((_, false)) if !fixed => {}
            _ => {
                self.edges.insert(key, (parent_t_child, fixed));
            }
        }
    }

    /// Whether no transform was added.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// Every frame named by a transform.
    pub fn frames(&self) -> BTreeSet<&str> {
        self.edges
            .keys()
            .flat_map(|(p, c)| [p.as_str(), c.as_str()])
            .collect()
    }

    /// `from_T_to`: the chain of transforms from frame `from` to frame `to`, walked either way
    /// along each edge (the shortest chain); `None` where no chain joins them.
    pub fn between(&self, from: &str, to: &str) -> Option<Pose> {
        let (from, to) = (frame(from), frame(to));
        // Neighbours with the transform that moves from the neighbour's frame into this one's:
        // here_T_there.
        let mut near: BTreeMap<&str, Vec<(&str, Pose)>> = BTreeMap::new();
        for ((parent, child), (pose, _)) in &self.edges {
            near.entry(parent).or_default().push((child, *pose));
            near.entry(child)
                .or_default()
                .push((parent, pose.inverse()));
        }
        // from_T_frame for every frame reached, breadth first.
        let mut reached: BTreeMap<&str, Pose> = BTreeMap::from([(from, Pose::identity())]);
        let mut queue = VecDeque::from([from]);
        while let Some(here) = queue.pop_front() {
            if here == to {
                return reached.get(to).copied();
            }
            let from_t_here = reached[here];
            for &(there, here_t_there) in near.get(here).into_iter().flatten() {
                if !reached.contains_key(there) {
                    reached.insert(there, from_t_here.compose(&here_t_there));
                    queue.push_back(there);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn pose(x: f64, yaw: f64) -> Pose {
        Pose::new(
            Vector3::new(x, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    /// base -> a (1 m ahead, turned 90 degrees left) -> b (1 m ahead of a): b is at (1, 1) in the
    /// base, turned 90 degrees; a sibling branch c under the base is reached through the base.
    #[test]
    fn chains_compose_up_and_down_the_tree() {
        let mut tree = FrameTree::default();
        let quarter = std::f64::consts::FRAC_PI_2;
        tree.add("base", "a", pose(1.0, quarter), true);
        tree.add("a", "b", pose(1.0, 0.0), true);
        tree.add("base", "c", pose(-2.0, 0.0), true);
        let base_t_b = tree.between("base", "b").unwrap();
        assert!((base_t_b.translation() - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        let c_t_b = tree.between("c", "b").unwrap();
        assert!((c_t_b.translation() - Vector3::new(3.0, 1.0, 0.0)).norm() < 1e-12);
        let b_t_c = tree.between("b", "c").unwrap();
        assert!((b_t_c.compose(&c_t_b).translation()).norm() < 1e-12);
        assert_eq!(tree.between("b", "b"), Some(Pose::identity()));
        // ROS1 tf's leading slash names the same frame.
        tree.add("/c", "/lidar", pose(0.5, 0.0), true);
        let base_t_lidar = tree.between("/base", "lidar").unwrap();
        assert!((base_t_lidar.translation() - Vector3::new(-1.5, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(
            tree.frames(),
            BTreeSet::from(["a", "b", "base", "c", "lidar"])
        );
        assert!(tree.between("base", "elsewhere").is_none());
    }

    #[test]
    fn a_static_transform_wins_and_a_dynamic_edge_keeps_its_first_message() {
        let mut tree = FrameTree::default();
        tree.add("base", "mast", pose(1.0, 0.0), false);
        tree.add("base", "mast", pose(2.0, 0.0), false);
        assert_eq!(tree.between("base", "mast"), Some(pose(1.0, 0.0)));
        tree.add("base", "mast", pose(3.0, 0.0), true);
        tree.add("base", "mast", pose(4.0, 0.0), false);
        assert_eq!(tree.between("base", "mast"), Some(pose(3.0, 0.0)));
    }
}
