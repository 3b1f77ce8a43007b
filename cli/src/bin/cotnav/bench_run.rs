//! `cotnav bench run`: the live pipeline's frames/s and ms per stage at 640x480, without a
//! network and with the tiny U-Net on burn and on ONNX Runtime.

use anyhow::Result;
use cotnav_data::timing::Timing;
use cotnav_data::{Dataset, Keyframe};
use cotnav_map::planner::PlanOptions;
use cotnav_robot::engine::{CotEngine, ImagesEngine, OrtEngine, OrtProvider};
use cotnav_robot::error::RobotError;
use cotnav_robot::live::{run_live, FrameRecord, LiveOptions, StageMs};
use cotnav_synth::{Preset, SynthConfig, SynthPlan};
use cotnav_train::bench::DepthInference;
use cotnav_train::samples::Sample;

/// The default network, untrained, on the default device: its inference time is a trained
/// one's.
struct Untrained(DepthInference);

impl CotEngine for Untrained {
    fn describe(&self) -> String {
        format!("the default network, untrained, on {:?}", self.0.device())
    }

    fn predict(&mut self, _: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        Ok(self.0.cot(&sample.depth))
    }
}

/// The `q` quantile of `seconds` (nearest rank).
fn percentile(seconds: &[f64], q: f64) -> f64 {
    let mut sorted = seconds.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len()) - 1]
}

/// Replays `dataset` `replays` times with `engine`, replanning every frame; prints the medians.
fn replay(
    dataset: &Dataset,
    engine: &mut dyn CotEngine,
    options: &LiveOptions,
    replays: usize,
) -> Result<()> {
    let mut records = Vec::new();
    let mut seconds = Vec::new();
    for n in 0..replays + 1 {
        let live = run_live(dataset, engine, options, &mut |_, _| Ok(()))?;
        // The first replay warms up (allocation, caches) and is not counted.
        if n > 0 {
            seconds.push(live.seconds);
            records.extend(live.frames);
        }
    }
    let frames: Vec<&FrameRecord> = records.iter().collect();
    let plans: Vec<&FrameRecord> = frames
        .iter()
        .copied()
        .filter(|f| f.plan.is_some())
        .collect();
    let fps = Timing::of(&seconds).per(dataset.keyframes.len() as f64);
    let rest: Vec<f64> = frames
        .iter()
        .map(|f| (f.ms.projection + f.ms.merge + f.ms.plan) / 1e3)
        .collect();
    println!(
        "run 640x480, {} frames x {replays} replays, replanning every frame ({}, {} threads): {}",
        dataset.keyframes.len(),
        engine.describe(),
        rayon::current_num_threads(),
        fps.rate(1.0, "frames")
    );
    let median = StageMs::medians(&frames, &plans);
    let fresh: Vec<f64> = plans
        .iter()
        .filter(|f| f.plan.as_ref().is_some_and(|p| p.fresh))
        .map(|f| f.ms.plan / 1e3)
        .collect();
    let repairs: Vec<f64> = plans
        .iter()
        .filter(|f| f.plan.as_ref().is_some_and(|p| !p.fresh))
        .map(|f| f.ms.plan / 1e3)
        .collect();
    println!(
        "  median ms per frame: read {:.2}, inference {:.2}, projection {:.2}, merge {:.2}, plan {:.2} ({} of {} frames planned); projection + merge + plan {:.2} (95 % of frames within {:.2}, {} of {} within 10 ms, max {:.2})",
        median.read,
        median.inference,
        median.projection,
        median.merge,
        median.plan,
        plans.len(),
        frames.len(),
        Timing::of(&rest).median_s * 1e3,
        percentile(&rest, 0.95) * 1e3,
        rest.iter().filter(|&&s| s <= 0.010).count(),
        rest.len(),
        Timing::of(&rest).max_s * 1e3,
    );
    let worst =
        |stage: fn(&StageMs) -> f64| frames.iter().map(|f| stage(&f.ms)).fold(0.0, f64::max);
    println!(
        "  max ms per frame: projection {:.2}, merge {:.2} (the map and the planner growing by a block), plan {:.2}",
        worst(|s| s.projection),
        worst(|s| s.merge),
        worst(|s| s.plan)
    );
    let summary = |seconds: &[f64]| match seconds {
        [] => "none".to_string(),
        _ => {
            let t = Timing::of(seconds);
            format!(
                "{}, median {:.2} ms, max {:.2}",
                t.runs,
                t.median_s * 1e3,
                t.max_s * 1e3
            )
        }
    };
    println!(
        "  plans (D* Lite): repairs {}; searches afresh (the goal first reachable, a COT below the heuristic's floor) {}",
        summary(&repairs),
        summary(&fresh)
    );
    Ok(())
}

/// Runs `cotnav bench run`.
pub fn run(
    frames: usize,
    model_frames: usize,
    runs: usize,
    providers: &[OrtProvider],
) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let world = dir.path().join("world");
    let config = SynthConfig::preset_with(Preset::Paper, 1, Some(frames));
    SynthPlan::generate(&config, None, &world, false, &|| {})?;
    let dataset = Dataset::open(&world)?;
    // The goal: where the robot was 40 % into its drive, behind it at the end.
    let at = dataset.trajectory[dataset.trajectory.len() * 4 / 10]
        .world_t_base
        .translation();
    let options = LiveOptions {
        goal: (at.x, at.y),
        replan_every: 1,
        resolution: 0.1,
        plan: PlanOptions {
            max_cot: 2.0,
            unknown_cost: None,
        },
        rate: None,
    };
    let mut images = ImagesEngine::new(&world.join(cotnav_data::dataset::files::GT));
    replay(&dataset, &mut images, &options, runs.max(1))?;
    if model_frames > 0 {
        let mut shorter = dataset.clone();
        shorter.keyframes.truncate(model_frames.min(frames));
        let mut network = Untrained(DepthInference::new(480, 640));
        replay(&shorter, &mut network, &options, 1)?;
        // The same network, freshly initialised, exported and run by ONNX Runtime.
        let onnx = dir.path().join("tiny.onnx");
        let exported = std::process::Command::new(std::env::current_exe()?)
            .args(["export", "--model", "unet-resnet", "--size", "tiny"])
            .args(["--height", "480", "--width", "640", "--out"])
            .arg(&onnx)
            .output()?;
        if !exported.status.success() {
            anyhow::bail!(
                "cotnav export: {}",
                String::from_utf8_lossy(&exported.stderr)
            );
        }
        match crate::run::ort_library(None) {
            Ok(library) => {
                for &provider in providers {
                    match OrtEngine::open(&onnx, &library, provider) {
                        Ok(mut ort) => replay(&shorter, &mut ort, &options, 1)?,
                        Err(e) => println!("ONNX Runtime {}: skipped ({e})", provider.name()),
                    }
                }
            }
            Err(e) => println!("ONNX Runtime: skipped ({e})"),
        }
    }
    Ok(())
}
