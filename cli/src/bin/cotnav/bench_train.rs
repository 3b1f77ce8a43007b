//! `cotnav bench train`: training ms/step of the U-Net-ResNet (tiny: ResNet-18, paper:
//! ResNet-50) and AsymFormer (tiny, paper: B0_T) on each backend, beside their PyTorch twins
//! on the same machine, taking turns with them in rounds, with the kernels each backend ran
//! (`cotnav_train::bench`).

use anyhow::{Context, Result};
use cotnav_train::bench::{
    kernels_of, ratio_cell, Options, Paired, StepBench, StepTimes, TrainTwin,
};

/// Runs the benchmark and prints its table.
pub fn run(options: &Options) -> Result<()> {
    let threads = rayon::current_num_threads();
    for &backend in &options.backends {
        cotnav_train::backend::device(backend, options.device)?;
    }
    let mut twin = if options.pytorch {
        let python = cotnav_export::verify::test_python().context(
            "no Python with PyTorch: run scripts/setup-python.sh or set COTNAV_PYTHON (or pass --no-pytorch)",
        )?;
        Some(TrainTwin::start(options, &python)?)
    } else {
        None
    };
    println!(
        "train step (forward, masked MAE, backward, AdamW), batch {} at {}x{} on {}, {} threads on both sides (RAYON_NUM_THREADS sets them)",
        options.batch, options.height, options.width, options.device, threads
    );
    for &backend in &options.backends {
        println!("kernels on {backend}: {}", kernels_of(backend));
    }
    let rounds = options.rounds.max(1);
    println!(
        "{rounds} rounds of {} timed steps a side, each side after 2 warm-up steps, the twin first in odd rounds: medians of the rounds' medians, [fastest-slowest step]; ratio: the median of the rounds' ratios (each round's)",
        options.steps.max(1)
    );
    println!(
        "| model | size | backend | ms/step | forward | backward | optimizer | PyTorch ms/step (fwd / bwd / optim) | ratio |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|");
    for (kind, size) in options
        .kinds
        .iter()
        .flat_map(|k| options.sizes.iter().map(move |s| (*k, *s)))
    {
        for &backend in &options.backends {
            let mut ours = StepBench::new(options, kind, size, backend)?;
            let paired = Paired::take_turns(
                rounds,
                || Ok(ours.time(options.steps)?),
                || -> Result<Option<StepTimes>> {
                    twin.as_mut()
                        .map_or(Ok(None), |t| Ok(t.time(kind, size, options.steps)?))
                },
            )?;
            let t = StepTimes::across(&paired.ours);
            let (reference, ratio) = if paired.twin.is_empty() {
                ("-".to_string(), "-".to_string())
            } else {
                let p = StepTimes::across(&paired.twin);
                (
                    format!(
                        "{:.1} [{:.1}-{:.1}] ({:.1} / {:.1} / {:.1})",
                        p.step, p.step_min, p.step_max, p.forward, p.backward, p.optimizer
                    ),
                    ratio_cell(&paired.ratios(|t: &StepTimes| t.step)),
                )
            };
            println!(
                "| {kind} | {size} | {backend} | {:.1} [{:.1}-{:.1}] | {:.1} | {:.1} | {:.1} | {reference} | {ratio} |",
                t.step, t.step_min, t.step_max, t.forward, t.backward, t.optimizer
            );
        }
    }
    Ok(())
}
