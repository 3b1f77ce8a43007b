//! `cotnav eval`: re-evaluates a trained run on its test split or on any dataset.

use anyhow::Result;
use cotnav_synth::SynthWorlds;
use cotnav_train::evaluate::evaluate_run;
use std::path::PathBuf;

/// Arguments of `cotnav eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Run folder (runs/<name>).
    #[arg(long)]
    run: PathBuf,
    /// Dataset to evaluate on (default: the run's own, on its test split).
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Also write the figures as JSON to this file (written to a temporary name, then renamed).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Runs `cotnav eval`.
pub fn run(args: Args) -> Result<()> {
    let summary = evaluate_run(&args.run, args.dataset.as_deref(), &[], &SynthWorlds)?;
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    println!(
        "{}: {} keyframes, MSE vs labels {}, vs gt {} (on labelled pixels {}, on unlabelled {}; on pixels with depth {})",
        args.run.display(),
        summary.keyframes,
        show(summary.mse_labels),
        show(summary.mse_gt),
        show(summary.mse_gt_labelled),
        show(summary.mse_gt_unlabelled),
        show(summary.mse_gt_with_depth)
    );
    print!(
        "{}",
        cotnav_train::report::terrain_table(&summary.mae_per_terrain)
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&summary)?;
        cotnav_data::atomic::write_file_atomic(path, text.as_bytes())?;
    }
    Ok(())
}
