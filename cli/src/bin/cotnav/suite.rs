//! `cotnav suite`: one training recipe on many synthetic worlds and run seeds, summarised by
//! mean, median and worst world (`suite.md`, `suite.csv`).

use anyhow::Result;
use cotnav_cli::keys::keys_help;
use cotnav_labels::LabelSet;
use cotnav_synth::SynthWorlds;
use cotnav_train::confidence::config::ConfidenceConfig;
use cotnav_train::config::TrainConfig;
use cotnav_train::suite::{run_suite, tables, SuitePlan, SuiteProgress};
use std::path::PathBuf;

/// Arguments of `cotnav suite`.
#[derive(clap::Args)]
pub struct Args {
    /// The recipe: a training config (e.g. configs/demo.toml); its dataset, label set, seed,
    /// name and output folder are set per run.
    #[arg(long)]
    config: PathBuf,
    /// Override a recipe key: --set optim.epochs=8 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Number of worlds; even positions keep the procedural look, odd ones are re-textured.
    #[arg(long, default_value_t = 6)]
    worlds: usize,
    /// Seed of the first world (the next ones count up).
    #[arg(long, default_value_t = 2)]
    first_seed: u64,
    /// Run seeds tried on every world, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    run_seeds: Vec<u64>,
    /// Label sets trained on, comma-separated (default: the recipe's).
    #[arg(long, value_delimiter = ',')]
    label_sets: Vec<LabelSet>,
    /// A folder of `<surface>.png` textures for the re-textured worlds (repeatable, taken in
    /// turn); without any, cotnav's own variant texture sets.
    #[arg(long)]
    textures: Vec<PathBuf>,
    /// Make C-SAM labels on every world for their figures, even if no run trains on them.
    #[arg(long)]
    c_sam: bool,
    /// Also train on the first N worlds together and test on the others, held out whole.
    #[arg(long, value_name = "N")]
    cross: Option<usize>,
    /// Skip the runs on one world each (with --cross: only the held-out runs).
    #[arg(long)]
    no_per_world: bool,
    /// Config of C-SAM (TOML); `--help` lists every key.
    #[arg(long, long_help = keys_help("Config (TOML) of C-SAM's confidence extension.", &cotnav_train::confidence::config::ConfidenceConfig::default()))]
    confidence: Option<PathBuf>,
    /// Suite folder.
    #[arg(long, default_value = "runs/suite")]
    out: PathBuf,
}

struct Printer;

impl SuiteProgress for Printer {
    fn world(&self, name: &str, what: &str) {
        eprintln!("{name}: {what}");
    }

    fn run(&self, name: &str, index: usize, total: usize) {
        eprintln!("run {index}/{total}: {name}");
    }
}

/// Runs `cotnav suite`.
pub fn run(args: Args) -> Result<()> {
    let recipe = TrainConfig::read(&args.config, &args.overrides)?;
    let label_sets = if args.label_sets.is_empty() {
        vec![recipe.data.label_set]
    } else {
        args.label_sets
    };
    let plan = SuitePlan {
        worlds: SuitePlan::worlds(args.worlds, args.first_seed, &args.textures),
        run_seeds: args.run_seeds,
        label_sets,
        confidence: ConfidenceConfig::read(args.confidence.as_deref(), &[])?,
        c_sam: args.c_sam,
        per_world: !args.no_per_world,
        cross: args.cross,
        out: args.out,
        recipe,
    };
    let summary = run_suite(&plan, &SynthWorlds, &Printer)?;
    let (markdown, _) = tables(&plan, &summary);
    print!("{markdown}");
    println!(
        "wrote {} and {}",
        plan.out.join("suite.md").display(),
        plan.out.join("suite.csv").display()
    );
    Ok(())
}
