//! `cotnav`: the command line of cotnav (docs/architecture.md §CLI). It parses arguments and calls the
//! library crates; every command prints what it wrote and exits non-zero on bad input.

mod ablate;
mod bench;
mod bench_model;
mod bench_run;
mod bench_train;
mod check;
mod confidence;
mod eval;
mod export;
mod ingest;
mod label;
mod map;
mod models;
mod plan;
mod run;
mod suite;
mod synth;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "cotnav",
    version,
    about = "Self-supervised cost-of-transport estimation and energy-optimal planning"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate a synthetic world as a dataset v1 folder with ground truth.
    Synth(synth::Args),
    /// Validate a dataset folder and list every problem.
    Check(check::Args),
    /// Ingest a recording (ROS1 bag) into a dataset folder.
    #[command(subcommand)]
    Ingest(ingest::Ingest),
    /// Generate self-supervised COT labels (SL, SL-SAM, UN-SAM).
    Label(label::Args),
    /// Extend SL-SAM with the autoencoder's confidence: the C-SAM labels.
    Confidence(confidence::Args),
    /// Train each model on each label set and write the Table II ablation.
    Ablate(ablate::Args),
    /// Try a training recipe on many synthetic worlds and run seeds (mean, median, worst).
    Suite(suite::Args),
    /// Re-evaluate a trained run on its test split or another dataset.
    Eval(eval::Args),
    /// Export a trained run, a checkpoint or a fresh network to ONNX (for TensorRT).
    Export(export::Args),
    /// Build the global BEV COT map of a dataset (paper §III-G).
    Map(map::Args),
    /// Plan the energy-optimal and the shortest path on a map (paper Fig. 2).
    Plan(plan::Args),
    /// The live pipeline over a recording: predict, project, merge and replan per frame.
    Run(Box<run::Args>),
    /// List the networks and their parameter counts.
    Models,
    /// Measure the speed of a capability.
    #[command(subcommand)]
    Bench(bench::Bench),
}

fn main() {
    cotnav_cli::allocator::keep_freed_memory();
    cotnav_cli::pipe::end_quietly_on_broken_pipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Synth(args) => synth::run(args),
        Command::Check(args) => check::run(args),
        Command::Ingest(ingest) => ingest::run(ingest),
        Command::Label(args) => label::run(args),
        Command::Confidence(args) => confidence::run(args),
        Command::Ablate(args) => ablate::run(args),
        Command::Suite(args) => suite::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Export(args) => export::run(args),
        Command::Map(args) => map::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Run(args) => run::run(*args),
        Command::Models => models::run(),
        Command::Bench(bench) => bench::run(bench),
    };
    if let Err(error) = result {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
