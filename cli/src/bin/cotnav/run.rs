//! `cotnav run`: the live pipeline of paper Fig. 1 over a recording, frame by frame (predict,
//! project, merge, replan), with `run.json` and the final map.

use crate::map::point;
use anyhow::{bail, Result};
use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::timing::Timing;
use cotnav_data::Dataset;
use cotnav_map::map_files::write;
use cotnav_map::planner::PlanOptions;
use cotnav_robot::engine::{BurnEngine, CotEngine};
use cotnav_robot::live::{run_live, FrameRecord, LiveOptions, StageMs};
use cotnav_robot::view::{compose, view_size, GifWriter};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;

/// The COT the network's output saturates at (non-traversable), as `cotnav map --run` takes it.
const NETWORK_NON_TRAVERSABLE: f64 = 2.0;

/// Arguments of `cotnav run`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder, replayed keyframe by keyframe in time order.
    dataset: PathBuf,
    /// The goal, world x,y in metres.
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// The trained run whose network predicts the COT (burn, on the run's backend).
    #[arg(long)]
    run: PathBuf,
    /// Replan every N frames (and at the last).
    #[arg(long, default_value_t = 1)]
    replan_every: usize,
    /// Replay at R times the recording's speed (default: as fast as it runs).
    #[arg(long, allow_hyphen_values = true)]
    rate: Option<f64>,
    /// Map cell size in metres.
    #[arg(long, default_value_t = 0.1)]
    resolution: f64,
    /// COT assumed for unobserved cells (default: they are blocked).
    #[arg(long)]
    unknown_cost: Option<f32>,
    /// Output folder: run.json, run.gif and map/ (as `cotnav map` writes it), written whole.
    #[arg(long)]
    out: PathBuf,
    /// Leave out run.gif (the animated view), e.g. for timing.
    #[arg(long)]
    no_view: bool,
    /// Replace an existing output folder that cotnav wrote.
    #[arg(long)]
    force: bool,
}

/// How long each frame of run.gif shows, ms (the paper's pipeline runs at 4 fps).
const VIEW_FRAME_MS: u32 = 250;

/// Median milliseconds per stage over `frames` (replanning frames only for the plan).
fn medians(frames: &[FrameRecord], replans: &[&FrameRecord]) -> StageMs {
    let median = |of: &dyn Fn(&FrameRecord) -> f64, over: &[&FrameRecord]| {
        let values: Vec<f64> = over.iter().map(|f| of(f) / 1e3).collect();
        if values.is_empty() {
            0.0
        } else {
            Timing::of(&values).median_s * 1e3
        }
    };
    let all: Vec<&FrameRecord> = frames.iter().collect();
    StageMs {
        read: median(&|f| f.ms.read, &all),
        inference: median(&|f| f.ms.inference, &all),
        projection: median(&|f| f.ms.projection, &all),
        merge: median(&|f| f.ms.merge, &all),
        plan: median(&|f| f.ms.plan, replans),
    }
}

/// Runs `cotnav run`.
pub fn run(args: Args) -> Result<()> {
    if !(args.resolution.is_finite() && args.resolution > 0.0) {
        bail!(
            "--resolution {}; expected a positive number of metres",
            args.resolution
        );
    }
    if args.replan_every == 0 {
        bail!("--replan-every 0; expected at least 1 (frames between plans)");
    }
    if let Some(rate) = args.rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
        bail!("--rate {rate}; expected a positive speed-up of the recording (1 = real time)");
    }
    if let Some(cost) = args.unknown_cost.filter(|c| !(c.is_finite() && *c > 0.0)) {
        bail!("--unknown-cost {cost}; expected a COT above 0");
    }
    let goal = point(&args.goal)?;
    let dataset = Dataset::open(&args.dataset)?;
    let staged = StagedDir::create(&args.out, Existing::from_force(args.force), "cotnav run")?;
    let mut engine = BurnEngine::open(&args.run, dataset.spec.camera.max_depth_m)?;
    let options = LiveOptions {
        goal,
        replan_every: args.replan_every,
        resolution: args.resolution,
        plan: PlanOptions {
            max_cot: NETWORK_NON_TRAVERSABLE as f32,
            unknown_cost: args.unknown_cost,
        },
        rate: args.rate,
    };
    let bar = ProgressBar::new(dataset.keyframes.len() as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} frames, {per_sec}, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message("live");
    let mut gif = if args.no_view {
        None
    } else {
        let (w, h) = dataset.image_size();
        Some(GifWriter::create(
            &staged.path().join("run.gif"),
            view_size(w, h),
            VIEW_FRAME_MS,
        )?)
    };
    let live = run_live(&dataset, &mut engine, &options, &mut |_, view| {
        if let Some(gif) = gif.as_mut() {
            gif.add(&compose(view))?;
        }
        bar.inc(1);
        Ok(())
    })?;
    drop(gif);
    bar.finish_and_clear();
    let replans: Vec<&FrameRecord> = live
        .frames
        .iter()
        .filter(|f| f.plan.is_some() || f.plan_error.is_some())
        .collect();
    let median = medians(&live.frames, &replans);
    let fps = live.frames.len() as f64 / live.seconds.max(1e-9);
    let last = live.frames.last().and_then(|f| f.plan.clone());
    let report = json!({
        "dataset": args.dataset.display().to_string(),
        "engine": engine.describe(),
        "goal_m": [goal.0, goal.1],
        "replan_every": args.replan_every,
        "resolution_m": args.resolution,
        "max_cot": options.plan.max_cot,
        "unknown_cost": options.plan.unknown_cost,
        "frames": live.frames.len(),
        "seconds": live.seconds,
        "fps": fps,
        "median_ms": median,
        "last_plan": last,
        "per_frame": live.frames,
    });
    write(
        &staged.path().join("map"),
        Existing::Refuse,
        &live.map,
        &format!("cotnav run of {}", args.run.display()),
        dataset.keyframes.len(),
        NETWORK_NON_TRAVERSABLE,
        None,
    )?;
    cotnav_data::atomic::write_file_atomic(
        &staged.path().join("run.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    staged.commit()?;
    println!(
        "wrote {}: {} frames at {fps:.1} fps; median ms: inference {:.1}, projection {:.2}, merge {:.2}, plan {:.2}",
        args.out.display(),
        live.frames.len(),
        median.inference,
        median.projection,
        median.merge,
        median.plan
    );
    match &last {
        Some(p) => println!(
            "last plan from ({:.2}, {:.2}): {:.2} m, energy / m g {:.2} m",
            p.start_m[0], p.start_m[1], p.length_m, p.energy_over_mg_m
        ),
        None => println!(
            "no plan at the last frame: {}",
            live.frames
                .last()
                .and_then(|f| f.plan_error.clone())
                .unwrap_or_default()
        ),
    }
    Ok(())
}
