//! `cotnav run`: the live pipeline of paper Fig. 1 over a recording, frame by frame (predict,
//! project, merge, replan), with `run.json` and the final map.

use crate::ingest::BagRecording;
use crate::map::{point, NETWORK_NON_TRAVERSABLE};
use anyhow::{bail, Result};
use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::Dataset;
use cotnav_map::map_files::write;
use cotnav_map::planner::PlanOptions;
use cotnav_robot::engine::{BurnEngine, CotEngine, OrtEngine, OrtProvider};
use cotnav_robot::live::{run_live, FrameRecord, LiveOptions, StageMs};
use cotnav_robot::view::{compose, view_size, GifWriter};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `cotnav run`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder, or a bag that `cotnav ingest bag` reads (with its topic and robot flags),
    /// replayed keyframe by keyframe in time order.
    recording: PathBuf,
    /// The goal, world x,y in metres.
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// The trained run whose network predicts the COT (burn, on the run's backend).
    #[arg(long, required_unless_present = "onnx", conflicts_with = "onnx")]
    run: Option<PathBuf>,
    /// An ONNX file of `cotnav export` run by ONNX Runtime (CPU) instead of --run.
    #[arg(long)]
    onnx: Option<PathBuf>,
    /// ONNX Runtime's execution provider for --onnx: cpu, cuda or tensorrt (refused where the
    /// library lacks it).
    #[arg(long, default_value = "cpu")]
    provider: OrtProvider,
    /// ONNX Runtime's shared library for --onnx (default: $ORT_DYLIB_PATH, else the one of the
    /// `onnxruntime` pip package of the test Python environment).
    #[arg(long)]
    ort_lib: Option<PathBuf>,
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
    /// A bag's topics and robot, as `cotnav ingest bag` takes them.
    #[command(flatten)]
    bag: BagRecording,
}

/// How long each frame of run.gif shows, ms (the paper's pipeline runs at 4 fps).
const VIEW_FRAME_MS: u32 = 250;

/// ONNX Runtime's shared library: `given`, else $ORT_DYLIB_PATH, else the `onnxruntime` pip
/// package's of the test Python environment.
pub fn ort_library(given: Option<&std::path::Path>) -> Result<PathBuf> {
    if let Some(path) = given {
        return Ok(path.to_path_buf());
    }
    if let Some(path) = std::env::var_os("ORT_DYLIB_PATH") {
        return Ok(PathBuf::from(path));
    }
    let python = cotnav_export::verify::python();
    let found = std::process::Command::new(&python)
        .args([
            "-c",
            "import glob, os, onnxruntime\nprint(sorted(glob.glob(os.path.join(os.path.dirname(onnxruntime.__file__), 'capi', 'libonnxruntime.so*')))[0])",
        ])
        .output();
    match found {
        Ok(out) if out.status.success() => Ok(PathBuf::from(
            String::from_utf8_lossy(&out.stdout).trim().to_string(),
        )),
        _ => bail!(
            "no ONNX Runtime library: give --ort-lib PATH (libonnxruntime.so), set ORT_DYLIB_PATH, or install onnxruntime for {}",
            python.display()
        ),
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
    let staged = StagedDir::create(&args.out, Existing::from_force(args.force), "cotnav run")?;
    // A bag is ingested first into a dataset inside the staging folder, left out of the output.
    let ingested = staged.path().join(".recording");
    let dataset = match (args.recording.is_dir(), args.bag.given()) {
        (true, false) => Dataset::open(&args.recording)?,
        (true, true) => bail!(
            "{} is a dataset folder; the topic flags (--rgb, --camera-info, ...) are for a bag",
            args.recording.display()
        ),
        (false, true) => {
            args.bag.ingest(&args.recording, &ingested, false)?;
            Dataset::open(&ingested)?
        }
        (false, false) if args.recording.is_file() => bail!(
            "{} is a file, not a dataset folder: a bag needs the flags `cotnav ingest bag` takes (--rgb, --camera-info, --robot, --base-frame-offset, the depth, pose and power topics)",
            args.recording.display()
        ),
        (false, false) => bail!("{}: no such dataset folder or bag", args.recording.display()),
    };
    let mut engine: Box<dyn CotEngine> = match (&args.run, &args.onnx) {
        (Some(run), _) => Box::new(BurnEngine::open(run, dataset.spec.camera.max_depth_m)?),
        (None, Some(onnx)) => Box::new(OrtEngine::open(
            onnx,
            &ort_library(args.ort_lib.as_deref())?,
            args.provider,
        )?),
        (None, None) => bail!("give --run RUN or --onnx FILE.onnx"),
    };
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
    let live = run_live(&dataset, engine.as_mut(), &options, &mut |_, view| {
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
    let all: Vec<&FrameRecord> = live.frames.iter().collect();
    let median = StageMs::medians(&all, &replans);
    let fps = live.frames.len() as f64 / live.seconds.max(1e-9);
    let last = live.frames.last().and_then(|f| f.plan.clone());
    let report = json!({
        "recording": args.recording.display().to_string(),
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
        &format!("cotnav run: {}", engine.describe()),
        dataset.keyframes.len(),
        NETWORK_NON_TRAVERSABLE,
        None,
    )?;
    cotnav_data::atomic::write_file_atomic(
        &staged.path().join("run.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    if ingested.exists() {
        std::fs::remove_dir_all(&ingested)?;
    }
    staged.commit()?;
    println!(
        "wrote {}: {} frames at {fps:.1} fps with {}; median ms: inference {:.1}, projection {:.2}, merge {:.2}, plan {:.2}",
        args.out.display(),
        live.frames.len(),
        engine.describe(),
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
