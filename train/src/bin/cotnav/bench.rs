//! `cotnav bench`: prints the figure that matters for a capability.

use anyhow::Result;
use cotnav_data::synth::Preset;

/// Benchmarks.
#[derive(clap::Subcommand)]
pub enum Bench {
    /// Keyframes/s of `cotnav synth` (render, sensor models, PNG writing).
    Synth {
        /// Size preset.
        #[arg(long, default_value = "paper")]
        preset: Preset,
        /// Keyframes to generate (default: the preset's).
        #[arg(long)]
        frames: Option<usize>,
        /// World seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

/// Runs a benchmark.
pub fn run(bench: Bench) -> Result<()> {
    match bench {
        Bench::Synth {
            preset,
            frames,
            seed,
        } => {
            let config = crate::synth::config(preset, seed, frames);
            let dir =
                std::env::temp_dir().join(format!("cotnav-bench-synth-{}", std::process::id()));
            let summary = crate::synth::generate(&config, &dir, None, true)?;
            std::fs::remove_dir_all(&dir)?;
            println!(
                "synth {preset:?} {}x{}: {} keyframes in {:.1} s = {:.2} keyframes/s (render + sensors + PNG, {} threads); whole dataset {:.1} s",
                config.width,
                config.height,
                summary.keyframes,
                summary.keyframe_seconds,
                summary.keyframes as f64 / summary.keyframe_seconds,
                rayon::current_num_threads(),
                summary.total_seconds
            );
            Ok(())
        }
    }
}
