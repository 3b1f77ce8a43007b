//! The figure of `cotnav bench ingest`: MB/s of ingesting a ROS1 bag that
//! `scripts/reference/dataset_to_bag.py` wrote from a dataset (its topics below).

use crate::bag_ingest::{
    ingest_bag, BagOptions, DepthInput, IngestSummary, PoseSource, PowerSource,
};
use crate::keyframes::KeyframeRules;
use cotnav_data::error::Result;
use cotnav_data::timing::{repeat, Timing};
use cotnav_data::Dataset;
use std::path::Path;

/// Time and output of one bag ingest.
#[derive(Debug, Clone)]
pub struct IngestTimes {
    /// What was read and written.
    pub summary: IngestSummary,
    /// The ingest, PNG encoding included.
    pub timing: Timing,
}

/// The options that read back a bag written by `dataset_to_bag.py` from `world`: its topic
/// names, the world's mounting, robot and depth range, and every RGB frame a keyframe.
pub fn reference_bag_options(world: &Dataset) -> BagOptions {
    BagOptions {
        rgb: "/camera/color/image_raw".into(),
        depth: DepthInput::Image("/camera/depth/image_rect_raw".into()),
        camera_info: "/camera/color/camera_info".into(),
        poses: PoseSource::Topic("/odom".into()),
        power: PowerSource::Battery("/battery".into()),
        current_sign: 1.0,
        speed: None,
        rules: KeyframeRules {
            distance_m: 0.0,
            angle_deg: 0.0,
            max_gap_s: 0.02,
        },
        base_t_camera: Some(world.spec.camera.base_t_camera),
        base_frame: None,
        robot: world.spec.robot.clone(),
        min_depth_m: world.spec.camera.min_depth_m,
        max_depth_m: world.spec.camera.max_depth_m,
        cloud: None,
        mode: None,
        images: None,
    }
}

/// Ingests `bag` (written from `world`) into a new folder under `out` per run, timed `runs`
/// times after a warm-up run.
pub fn time_ingest(bag: &Path, world: &Dataset, out: &Path, runs: usize) -> Result<IngestTimes> {
    let options = reference_bag_options(world);
    let mut run = 0;
    let (timing, summary) = repeat(1, runs, || {
        run += 1;
        ingest_bag(
            bag,
            &out.join(format!("run{run}")),
            &options,
            false,
            &|_| {},
        )
    })?;
    Ok(IngestTimes { summary, timing })
}
