//! `train`: trains a COT network from one config file
//! (`cargo run --release --bin train -- --config configs/demo.toml`).

use anyhow::Result;
use clap::Parser;
use cotnav_cli::keys::keys_help;
use cotnav_cli::progress::Progress;
use cotnav_synth::SynthWorlds;
use cotnav_train::checkpoint::latest_step;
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
    let run = config.output_dir.join(&config.name);
    let total = config.optim.steps;
    let resumed_from = if args.resume {
        latest_step(&run)?
    } else {
        None
    };
    if args.resume {
        match resumed_from {
            Some(step) => eprintln!(
                "resuming {} from its latest checkpoint, step {step}{}",
                run.display(),
                total.map_or(String::new(), |t| format!(" of {t}"))
            ),
            None => eprintln!("{}: no checkpoint to resume from", run.display()),
        }
    }
    interrupt_hint(&run, args.config.as_deref())?;
    for step in cotnav_train::sources::preparation(&config) {
        eprintln!("{step}");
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
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let last = match summary.losses.last() {
        _ if resumed_from == Some(summary.steps) => "no step trained (the run had finished)".into(),
        Some(loss) => format!("last loss {loss:.4}"),
        None => "no step trained".into(),
    };
    println!(
        "wrote {}: {} steps, {last}; best checkpoint (step {}): test MSE vs labels {}, vs gt {} (mean-COT baseline vs gt {})",
        run.display(),
        summary.steps,
        summary.evaluated_step,
        show(summary.figures.test_mse_labels),
        show(summary.figures.test_mse_gt),
        show(summary.figures.baseline_mse_gt)
    );
    for mode in &summary.figures.per_mode {
        println!(
            "  mode {}: test MSE vs its gt {} (its mean-COT baseline {})",
            mode.mode,
            show(mode.test_mse_gt),
            show(mode.baseline_mse_gt)
        );
    }
    Ok(())
}

fn main() {
    cotnav_cli::allocator::keep_freed_memory();
    cotnav_cli::pipe::end_quietly_on_broken_pipe();
    if let Err(error) = run(Args::parse()) {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}

/// On Ctrl-C (or SIGTERM), says how to continue before exiting with 130: checkpoints are written
/// atomically, so the run resumes from its latest one.
fn interrupt_hint(run: &std::path::Path, config: Option<&std::path::Path>) -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    let run = run.to_path_buf();
    let config = config.map_or("CONFIG".into(), |c| c.display().to_string());
    std::thread::spawn(move || {
        if signals.forever().next().is_some() {
            let at = latest_step(&run).ok().flatten();
            eprintln!(
                "\ninterrupted; {} continues {} from its latest checkpoint{}",
                format_args!("`train --config {config} --resume`"),
                run.display(),
                at.map_or(" (none written yet: train anew)".into(), |s| format!(
                    " (step {s})"
                ))
            );
            std::process::exit(130);
        }
    });
    Ok(())
}
