//! `cotnav bench model`: inference ms per frame of every network (`cotnav_model::bench`) beside
//! its PyTorch twin (`cotnav_train::bench::ModelTwin`) on the same thread count, the two taking
//! turns in rounds.

use anyhow::{Context, Result};
use cotnav_data::timing::Timing;
use cotnav_model::{ModelKind, ModelSize};
use cotnav_train::backend::{Backend, ComputeDevice};
use cotnav_train::bench::{ratio_cell, ModelTwin, OfficialSources, Paired};

/// What `cotnav bench model` times.
pub struct Options {
    /// Backend.
    pub backend: Backend,
    /// Device of the backend and of the twins.
    pub device: ComputeDevice,
    /// Frames per inference.
    pub batch: usize,
    /// Timed runs per network and round.
    pub runs: usize,
    /// Rounds, each network and its twin taking turns.
    pub rounds: usize,
    /// Only this size (both sizes without one).
    pub size: Option<ModelSize>,
    /// Only this network.
    pub kind: Option<ModelKind>,
    /// Time the PyTorch twins too.
    pub pytorch: bool,
    /// Checkouts of the official networks for the twins.
    pub official: OfficialSources,
}

/// Runs the benchmark and prints its table: `rounds` rounds of `runs` timed runs of `batch`
/// frames per network, taking turns with the twins when `pytorch`.
pub fn run(options: &Options) -> Result<()> {
    let sizes = options
        .size
        .map_or(vec![ModelSize::Tiny, ModelSize::Paper], |s| vec![s]);
    if sizes.contains(&ModelSize::Small) {
        anyhow::bail!("--size small; expected tiny or paper (the sizes of every network)");
    }
    let device = cotnav_train::backend::device(options.backend, options.device)?;
    let mut twin = if options.pytorch {
        let python = cotnav_export::verify::test_python().context(
            "no Python with PyTorch: run scripts/setup-python.sh or set COTNAV_PYTHON (or pass --no-pytorch)",
        )?;
        Some(ModelTwin::start(
            &python,
            options.batch,
            options.device,
            &options.official,
        )?)
    } else {
        None
    };
    println!(
        "inference, batch {}, {} threads on both sides (RAYON_NUM_THREADS sets them); {} rounds of {} runs a side after a warm-up run, the twin first in odd rounds: medians of the rounds' medians, [fastest-slowest]; ratio: the median of the rounds' ratios (each round's)",
        options.batch,
        rayon::current_num_threads(),
        options.rounds.max(1),
        options.runs.max(1)
    );
    println!("| model | config | input | ms/frame | PyTorch ms/frame | ratio | backend |");
    println!("|---|---|---|---:|---:|---:|---|");
    for network in cotnav_model::bench::networks(&device, options.batch, &sizes, options.kind) {
        network.time(1);
        let paired = Paired::take_turns(
            options.rounds,
            || Ok(Timing::of(&network.time(options.runs))),
            || -> Result<Option<Timing>> {
                twin.as_mut().map_or(Ok(None), |t| {
                    Ok(t.time(network.kind, network.size, network.input, options.runs)?)
                })
            },
        )?;
        let ours = Timing::across(&paired.ours);
        let (reference, ratio) = if paired.twin.is_empty() {
            ("-".to_string(), "-".to_string())
        } else {
            let p = Timing::across(&paired.twin);
            (
                format!(
                    "{:.1} [{:.1}-{:.1}]",
                    p.median_s * 1e3,
                    p.min_s * 1e3,
                    p.max_s * 1e3
                ),
                ratio_cell(&paired.ratios(|t: &Timing| t.median_s)),
            )
        };
        println!(
            "| {} | {} | {}x{} | {:.1} [{:.1}-{:.1}] | {reference} | {ratio} | {device:?} |",
            network.kind,
            network.config,
            network.input[0],
            network.input[1],
            ours.median_s * 1e3,
            ours.min_s * 1e3,
            ours.max_s * 1e3
        );
    }
    Ok(())
}
