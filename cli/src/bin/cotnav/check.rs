//! `cotnav check`: lists every problem of a dataset folder.

use anyhow::{bail, Result};
use cotnav_data::check::check_dataset;
use cotnav_data::Dataset;
use std::path::PathBuf;

/// Arguments of `cotnav check`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder.
    dir: PathBuf,
}

/// Runs `cotnav check`.
pub fn run(args: Args) -> Result<()> {
    let problems = check_dataset(&args.dir);
    if !problems.is_empty() {
        for problem in &problems {
            println!(
                "{}",
                args.dir.join(problem.file.as_path()).display().to_string()
                    + &format!(": {}: {}", problem.at, problem.expected)
            );
        }
        bail!("{}: {} problem(s)", args.dir.display(), problems.len());
    }
    let dataset = Dataset::open(&args.dir)?;
    println!(
        "{}: ok, {} keyframes {}x{}, {} trajectory samples, {} power samples",
        args.dir.display(),
        dataset.keyframes.len(),
        dataset.spec.camera.width,
        dataset.spec.camera.height,
        dataset.trajectory.len(),
        dataset.power.len()
    );
    Ok(())
}
