//! `train`: trains a COT network from one config file
//! (`cargo run --release --bin train -- --config configs/demo.toml`).

use anyhow::Result;
use clap::Parser;
use cotnav_cli::keys::keys_help;
use cotnav_cli::progress::Progress;
use cotnav_synth::SynthWorlds;
use cotnav_train::config::TrainConfig;
use cotnav_train::trainer::{train, RunStart};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "train",
    version,
    about = "Train a COT network from a config file"
)]
struct Args {
    /// Config file (TOML); `--help` lists every key.
    #[arg(long, required_unless_present = "print_config", long_help = keys_help("Config file (TOML) of a training run.", &TrainConfig::default()))]
    config: Option<PathBuf>,
    /// Continue the run from its latest checkpoint.
    #[arg(long)]
    resume: bool,
    /// Replace an existing run folder of this name that cotnav wrote: the new run trains in a
    /// staged folder that replaces the old one when it finishes.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Override a config key: --set optim.lr=3e-4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Print the resolved config (every key, defaults included) and exit.
    #[arg(long)]
    print_config: bool,
}

fn run(args: Args) -> Result<()> {
    let config = match &args.config {
        Some(path) => TrainConfig::read(path, &args.overrides)?,
        None => TrainConfig::parse("", "the defaults", &args.overrides)?,
    };
    if args.print_config {
        print!("{}", config.to_toml()?);
        return Ok(());
    }
    let progress = Progress::new("training", "steps");
    let start = match (args.resume, args.force) {
        (true, _) => RunStart::Resume,
        (false, true) => RunStart::Replace,
        (false, false) => RunStart::New,
    };
    let summary = train(&config, &SynthWorlds, start, &|step, total, loss| {
        progress.at(step, total, &format!("loss {loss:.4}"))
    })?;
    progress.finish();
    let run = config.output_dir.join(&config.name);
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    println!(
        "wrote {}: {} steps, last loss {:.4}; best checkpoint (step {}): test MSE vs labels {}, vs gt {} (mean-COT baseline vs gt {})",
        run.display(),
        summary.steps,
        summary.losses.last().copied().unwrap_or(f32::NAN),
        summary.evaluated_step,
        show(summary.figures.test_mse_labels),
        show(summary.figures.test_mse_gt),
        show(summary.figures.baseline_mse_gt)
    );
    Ok(())
}

fn main() {
    if let Err(error) = run(Args::parse()) {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
