//! `cotnav synth`: writes a synthetic world as dataset v1.

use anyhow::Result;
use cotnav_data::mode::parse_modes;
use cotnav_synth::locomotion::Locomotion;
use cotnav_synth::{Preset, SynthConfig, SynthPlan, SynthSummary};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Arguments of `cotnav synth`.
#[derive(clap::Args)]
pub struct Args {
    /// Output dataset folder (written through a temporary folder, then renamed).
    #[arg(long)]
    out: PathBuf,
    /// Size preset: tiny, demo or paper.
    #[arg(long, default_value = "demo")]
    preset: Preset,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of keyframes (default: the preset's).
    #[arg(long)]
    frames: Option<usize>,
    /// Folder of PNG textures named after surfaces (asphalt.png, gravel.png, ...).
    #[arg(long)]
    textures: Option<PathBuf>,
    /// Also scan the drive with an Ouster OS1-64-like LiDAR (64 beams x 1024 columns, 10 Hz)
    /// into lidar/ (scans.csv, one .npy per scan, lidar.toml).
    #[arg(long)]
    lidar: bool,
    /// The robot's locomotion modes, comma-separated, the first being the dataset's first
    /// (`drive`, `crawl`): the route's legs take them in turn, `power.csv` names the mode of
    /// each sample, and `world/` and `gt/modes/` hold each mode's true COT. With `crawl` the
    /// world gains low curbs that crawling climbs and driving cannot.
    #[arg(long, default_value = "drive")]
    modes: String,
    /// Length of each leg of the route driven in one mode (with several modes).
    #[arg(long, default_value_t = 12.0)]
    mode_leg_m: f64,
    /// Replace an existing output folder once the new one is complete.
    #[arg(long)]
    force: bool,
}

/// Generates and writes a dataset with a progress bar; the summary's `total_seconds` includes
/// world generation.
fn generate(
    config: &SynthConfig,
    out: &Path,
    textures: Option<&Path>,
    force: bool,
) -> Result<SynthSummary> {
    let started = std::time::Instant::now();
    let plan = SynthPlan::new(config, textures)?;
    let bar = ProgressBar::new(plan.keyframes.len() as u64).with_style(
        ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} keyframes, {per_sec}, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message("rendering");
    let mut summary = plan.write(out, force, &|| bar.inc(1))?;
    bar.finish_and_clear();
    summary.total_seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// Runs `cotnav synth`.
pub fn run(args: Args) -> Result<()> {
    if args.frames == Some(0) {
        anyhow::bail!("--frames 0; expected at least 1 keyframe");
    }
    let mut config = SynthConfig::preset_with(args.preset, args.seed, args.frames);
    if args.lidar {
        config.lidar = Some(cotnav_synth::lidar::LidarParams::default());
    }
    let modes = parse_modes(&args.modes).map_err(|e| anyhow::anyhow!("--modes: {e}"))?;
    config.modes.modes = modes
        .iter()
        .map(Locomotion::from_mode)
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--modes: {e}"))?;
    if args.mode_leg_m.is_nan() || args.mode_leg_m <= 0.0 {
        anyhow::bail!(
            "--mode-leg-m {}; expected a length above 0",
            args.mode_leg_m
        );
    }
    config.modes.leg_m = args.mode_leg_m;
    let summary = generate(&config, &args.out, args.textures.as_deref(), args.force)?;
    println!(
        "wrote {}: {} keyframes {}x{}, route {:.1} m, {} obstacles, cloud {} points, in {:.1} s",
        summary.path.display(),
        summary.keyframes,
        config.width,
        config.height,
        summary.route_length_m,
        summary.obstacles,
        summary.cloud_points,
        summary.total_seconds
    );
    if summary.lidar_scans > 0 {
        println!("  lidar: {} scans", summary.lidar_scans);
    }
    Ok(())
}
