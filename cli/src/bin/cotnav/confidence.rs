//! `cotnav confidence`: the C-SAM labels of a dataset (paper §III-D).

use anyhow::Result;
use cotnav_cli::keys::keys_help;
use cotnav_cli::progress::Progress;
use cotnav_data::atomic::Existing;
use cotnav_train::confidence::config::ConfidenceConfig;
use cotnav_train::confidence::pipeline::{run as run_confidence, turned_terrain_warning, Outputs};
use std::path::PathBuf;

/// Arguments of `cotnav confidence`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder (with labels/sl-sam/ from `cotnav label --set sl-sam`).
    dataset: PathBuf,
    /// Config file (TOML); `--help` lists every key.
    #[arg(long, long_help = keys_help("Config file (TOML) of the confidence extension.", &ConfidenceConfig::default()))]
    config: Option<PathBuf>,
    /// Override a config key: --set epochs=10 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Replace an existing labels/c-sam/ that cotnav wrote (checked before training).
    #[arg(long)]
    force: bool,
    /// Also write labels/c-sam/preview/: each keyframe's C-SAM labels over its RGB image, with
    /// a legend.
    #[arg(long)]
    preview: bool,
}

/// Runs `cotnav confidence`.
pub fn run(args: Args) -> Result<()> {
    let config = ConfidenceConfig::read(args.config.as_deref(), &args.overrides)?;
    let progress = Progress::new("confidence training", "steps");
    let outputs = Outputs {
        existing: Existing::from_force(args.force),
        preview: args.preview,
    };
    let summary = run_confidence(&args.dataset, &config, outputs, &|step, total, loss| {
        progress.at(step, total, &format!("autoencoder loss {loss:.4}"))
    })?;
    progress.finish();
    let on_obstacles = summary
        .turned_on_gt_obstacles_pct
        .map_or(String::new(), |p| {
            format!(
                "; of those with ground truth {p:.1} % gt obstacles, {} px without",
                summary.turned_without_gt_pixels
            )
        });
    println!(
        "wrote {}: {} keyframes; SE over {} held-out traversable masks μ {:.4} σ {:.4}, boundary {:.4}; {} of {} unlabelled masks ({} px{on_obstacles}) made non-traversable; labelled {:.1} % (SL-SAM {:.1} %)",
        args.dataset.join("labels/c-sam").display(),
        summary.keyframes,
        summary.masks.calibration_traversable,
        summary.error_model.mean,
        summary.error_model.std,
        summary.decision_boundary,
        summary.masks.turned,
        summary.masks.unlabelled,
        summary.turned_pixels,
        summary.labelled_pct,
        summary.sl_sam_labelled_pct
    );
    if let Some(warning) = turned_terrain_warning(&summary) {
        eprintln!("warning: {warning}");
    }
    Ok(())
}
