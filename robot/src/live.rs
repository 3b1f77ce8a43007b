//! The live pipeline of paper Fig. 1, one frame at a time in time order: the network's COT, the
//! frame's local BEV, its merge into the global map (only the cells it touches), the cells the
//! robot has driven over (traversable at their measured path COT), and every
//! `replan_every` frames a plan from the robot's position to the goal.
//!
//! The planner is D* Lite ([`Replanner`]): it searches from the goal back to the robot, so a
//! frame's changes, which lie around the robot, and the robot's move repair the last search
//! instead of repeating it (a search made afresh costs as much as `cotnav plan`'s A*; a repair
//! touches the cells around the changes). Its plans cost the energy A* finds on the same map.

use crate::engine::CotEngine;
use crate::error::RobotError;
use crate::view::ViewInput;
use cotnav_data::timing::Timing;
use cotnav_data::Dataset;
use cotnav_labels::path_cot::driven_cot;
use cotnav_map::cot_map::CotMap;
use cotnav_map::local_bev::{ceiling_m, BevScratch, LocalBev};
use cotnav_map::planner::{Path as GridPath, PlanOptions};
use cotnav_map::replan::{ReplanWork, Replanner};
use cotnav_train::samples::load_rgbd;
use serde::Serialize;
use std::time::{Duration, Instant};

/// What the live pipeline is asked to do.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// The goal, world x, y (m).
    pub goal: (f64, f64),
    /// Replan every this many frames (and at the last).
    pub replan_every: usize,
    /// Map cell size (m).
    pub resolution: f64,
    /// Which cells the planner may cross.
    pub plan: PlanOptions,
    /// Replay at this multiple of the recording's speed; `None`: as fast as it runs.
    pub rate: Option<f64>,
}

/// Milliseconds a frame spent in each stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageMs {
    /// Reading and decoding the frame.
    pub read: f64,
    /// The network.
    pub inference: f64,
    /// The local BEV.
    pub projection: f64,
    /// Merging it and the driven cells into the global map.
    pub merge: f64,
    /// Planning (0 on frames without a replan).
    pub plan: f64,
}

impl StageMs {
    /// The median of each stage over `frames`, the plan's over `planned` (0 where empty).
    pub fn medians(frames: &[&FrameRecord], planned: &[&FrameRecord]) -> StageMs {
        let median = |over: &[&FrameRecord], stage: fn(&StageMs) -> f64| {
            let seconds: Vec<f64> = over.iter().map(|f| stage(&f.ms) / 1e3).collect();
            if seconds.is_empty() {
                0.0
            } else {
                Timing::of(&seconds).median_s * 1e3
            }
        };
        StageMs {
            read: median(frames, |s| s.read),
            inference: median(frames, |s| s.inference),
            projection: median(frames, |s| s.projection),
            merge: median(frames, |s| s.merge),
            plan: median(planned, |s| s.plan),
        }
    }
}

/// A plan made on a frame: the energy-optimal path from the robot to the goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FramePlan {
    /// The start, the robot's base position (world x, y).
    pub start_m: [f64; 2],
    /// Energy over m g along it (m).
    pub energy_over_mg_m: f64,
    /// Its length (m).
    pub length_m: f64,
    /// Its cells.
    pub cells: usize,
    /// Whether the search was made afresh (the first plan, the goal first reachable, a COT below
    /// the heuristic's floor) rather than repaired.
    pub fresh: bool,
    /// Cells the search took from its queue.
    pub expanded: usize,
    /// Map cells whose planning cost changed since the previous plan.
    pub changed_cells: usize,
}

/// One frame's record in `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameRecord {
    /// Keyframe id.
    pub id: u32,
    /// Its stamp (s).
    pub timestamp: f64,
    /// Time per stage.
    pub ms: StageMs,
    /// Map cells observed after it.
    pub observed_cells: usize,
    /// The plan, on a replanning frame where the goal was reachable.
    pub plan: Option<FramePlan>,
    /// Why no plan, on a replanning frame where there was none (the goal not seen yet).
    pub plan_error: Option<String>,
}

/// What a live run made.
#[derive(Debug, Clone)]
pub struct LiveRun {
    /// The final global map.
    pub map: CotMap,
    /// One record per frame.
    pub frames: Vec<FrameRecord>,
    /// Wall time of the whole run.
    pub seconds: f64,
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// Runs the live pipeline over `dataset`'s keyframes with `engine`; `on_frame` sees each record
/// with what the frame's view shows (and may fail the run, e.g. when writing it).
pub fn run_live(
    dataset: &Dataset,
    engine: &mut dyn CotEngine,
    options: &LiveOptions,
    on_frame: &mut dyn FnMut(&FrameRecord, &ViewInput<'_>) -> Result<(), RobotError>,
) -> Result<LiveRun, RobotError> {
    if options.replan_every == 0 {
        return Err(RobotError::Option(
            "--replan-every 0; expected at least 1 (frames between plans)".into(),
        ));
    }
    let started = Instant::now();
    let camera = &dataset.spec.camera;
    let ceiling = ceiling_m(&dataset.spec);
    let driven = driven_cot(dataset, &cotnav_labels::LabelParams::default().path)?;
    let half_width = dataset.spec.robot.width_m / 2.0;
    let base_t_camera = camera.base_t_camera.pose().inverse();
    let mut map = CotMap::new(options.resolution);
    let mut frames = Vec::with_capacity(dataset.keyframes.len());
    let mut driven_done = 0;
    let mut planner = Replanner::new(options.goal, options.plan);
    let mut last: Option<GridPath> = None;
    let mut changed = Vec::new();
    let mut scratch = BevScratch::default();
    let first_stamp = dataset.keyframes.first().map_or(0.0, |k| k.timestamp);
    let count = dataset.keyframes.len();
    for (n, keyframe) in dataset.keyframes.iter().enumerate() {
        if let Some(rate) = options.rate {
            let due = Duration::from_secs_f64(((keyframe.timestamp - first_stamp) / rate).max(0.0));
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let mut stage = StageMs::default();
        let t = Instant::now();
        let sample = load_rgbd(dataset, keyframe)?;
        stage.read = ms(t);
        let t = Instant::now();
        let cot = engine.predict(keyframe, &sample)?;
        stage.inference = ms(t);
        let t = Instant::now();
        let local = LocalBev::project_in(
            &mut scratch,
            camera,
            &keyframe.world_t_camera,
            &cot,
            &sample.depth,
            options.resolution,
            ceiling,
        );
        stage.projection = ms(t);
        let t = Instant::now();
        changed.clear();
        if map.merge_listing(local, &mut changed) > 0 {
            planner.observe_cells(&map, &changed);
        }
        // The driven samples up to this frame's instant, in trajectory order (as the batch map
        // marks them, so the final map is the same); at the last frame the recording has
        // ended and the whole drive is known.
        let upto = if n + 1 == count {
            driven.len()
        } else {
            dataset
                .trajectory
                .partition_point(|s| s.timestamp <= keyframe.timestamp)
                .min(driven.len())
        };
        if upto > driven_done {
            let newly = &driven[driven_done..upto];
            changed.clear();
            if map.mark_driven_listing(newly, half_width, &mut changed) > 0 {
                planner.observe_cells(&map, &changed);
            }
            driven_done = upto;
        }
        stage.merge = ms(t);
        let mut record = FrameRecord {
            id: keyframe.id,
            timestamp: keyframe.timestamp,
            ms: stage,
            observed_cells: map.observed(),
            plan: None,
            plan_error: None,
        };
        let base = keyframe
            .world_t_camera
            .compose(&base_t_camera)
            .translation();
        let start = (base.x, base.y);
        if n % options.replan_every == 0 || n + 1 == count {
            let t = Instant::now();
            match planner.plan(&map, start) {
                Ok((path, work)) => {
                    record.plan = Some(describe(start, &path, work));
                    last = Some(path);
                }
                Err(e) => {
                    record.plan_error = Some(e.to_string());
                    last = None;
                }
            }
            record.ms.plan = ms(t);
        }
        on_frame(
            &record,
            &ViewInput {
                sample: &sample,
                cot: &cot,
                map: &map,
                robot: start,
                goal: options.goal,
                plan: last.as_ref().map(|path| path.cells.as_slice()),
            },
        )?;
        frames.push(record);
    }
    Ok(LiveRun {
        map,
        frames,
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn describe(start: (f64, f64), path: &GridPath, work: ReplanWork) -> FramePlan {
    FramePlan {
        start_m: [start.0, start.1],
        energy_over_mg_m: path.energy_m,
        length_m: path.length_m,
        cells: path.cells.len(),
        fresh: work.fresh,
        expanded: work.expanded,
        changed_cells: work.changed_cells,
    }
}
