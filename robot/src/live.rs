//! The live pipeline of paper Fig. 1, one frame at a time in time order: the network's COT, the
//! frame's local BEV, its merge into the global map (only the cells it touches), the cells the
//! robot has driven over (traversable at their measured path COT), and every
//! `replan_every` frames a plan from the robot's position to the goal.
//!
//! The planner is the map crate's A* run from scratch on the current map. Each frame changes
//! the map around the robot and the plan's start moves with the robot, so a previous search is
//! reused only when it still holds: no cell changed since it was made and the robot's cell is on
//! its path (the rest of an optimal path is optimal from any of its cells). An incremental search
//! (D* Lite) that repairs a search after changes is not built.

use crate::engine::CotEngine;
use crate::error::RobotError;
use crate::view::ViewInput;
use cotnav_data::timing::Timing;
use cotnav_data::Dataset;
use cotnav_labels::path_cot::driven_cot;
use cotnav_map::cells::cell_of;
use cotnav_map::cot_map::CotMap;
use cotnav_map::local_bev::{ceiling_m, LocalBev};
use cotnav_map::planner::{energy_plan, Path as GridPath, PlanOptions};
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
    /// Whether the previous search was reused (nothing changed, the robot on its path).
    pub reused: bool,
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
    // The last search and the map's state it was made on.
    let mut last: Option<(GridPath, u64)> = None;
    let mut changes: u64 = 0;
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
        let local = LocalBev::project(
            camera,
            &keyframe.world_t_camera,
            &cot,
            &sample.depth,
            options.resolution,
            ceiling,
        );
        stage.projection = ms(t);
        let t = Instant::now();
        let grid = (map.origin, map.cols, map.rows);
        let mut changed = map.merge(&local);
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
            changed += map.mark_driven(&driven[driven_done..upto], half_width);
            driven_done = upto;
        }
        // A changed cell or a grown grid (whose cells then have other indices) voids the last
        // search.
        if changed > 0 || grid != (map.origin, map.cols, map.rows) {
            changes += 1;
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
            let here = cell_of(start.0, start.1, map.resolution);
            // The robot's place on the last search's path, if that search still holds.
            let reusable = last.as_ref().and_then(|(path, made_at)| {
                let at = path
                    .cells
                    .iter()
                    .position(|&(c, r)| map.cell_at(c, r) == here);
                at.filter(|_| *made_at == changes).map(|at| (path, at))
            });
            match reusable {
                Some((path, at)) => {
                    let rest = suffix(&map, &options.plan, path, at);
                    record.plan = Some(describe(start, &rest, true));
                    last = Some((rest, changes));
                }
                None => match energy_plan(&map, start, options.goal, &options.plan) {
                    Ok(energy) => {
                        record.plan = Some(describe(start, &energy, false));
                        last = Some((energy, changes));
                    }
                    Err(e) => {
                        record.plan_error = Some(e.to_string());
                        last = None;
                    }
                },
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
                plan: last.as_ref().map(|(path, _)| path.cells.as_slice()),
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

/// `path` from its cell `at` on, measured again on `map`.
fn suffix(map: &CotMap, options: &PlanOptions, path: &GridPath, at: usize) -> GridPath {
    let cells = path.cells[at..].to_vec();
    let grid = cotnav_map::planner::CostGrid::of(map, options);
    let (length_m, energy_m, aggregate_cot) = grid.measure(&cells);
    GridPath {
        cells,
        length_m,
        energy_m,
        aggregate_cot,
    }
}

fn describe(start: (f64, f64), path: &GridPath, reused: bool) -> FramePlan {
    FramePlan {
        start_m: [start.0, start.1],
        energy_over_mg_m: path.energy_m,
        length_m: path.length_m,
        cells: path.cells.len(),
        reused,
    }
}
