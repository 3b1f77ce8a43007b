//! `cotnav ablate`: the label-set ablation of the paper's Table II.

use anyhow::Result;
use cotnav_data::atomic::Existing;
use cotnav_synth::SynthWorlds;
use cotnav_train::ablation::{ablate, AblationConfig};
use std::path::PathBuf;

/// Arguments of `cotnav ablate`.
#[derive(clap::Args)]
pub struct Args {
    /// Sweep config (configs/ablation-demo.toml, configs/ablation-paper.toml).
    #[arg(long)]
    config: PathBuf,
    /// Replace an existing sweep folder of this name that cotnav wrote (whole, at the end).
    #[arg(long)]
    force: bool,
}

/// Runs `cotnav ablate`.
pub fn run(args: Args) -> Result<()> {
    let config = AblationConfig::read(&args.config)?;
    let existing = Existing::from_force(args.force);
    let summary = ablate(&config, &SynthWorlds, existing, &|set, model| {
        eprintln!("training {model} on {set} labels");
    })?;
    let root = config.output_dir.join(&config.name);
    let (markdown, _) = cotnav_train::ablation::tables(&config, &summary);
    print!("{markdown}");
    println!(
        "wrote {} and {}",
        root.join("ablation.md").display(),
        root.join("ablation.csv").display()
    );
    Ok(())
}
