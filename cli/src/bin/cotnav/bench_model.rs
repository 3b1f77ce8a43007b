//! `cotnav bench model`: inference ms per frame of every network (`cotnav_model::bench`) beside
//! its PyTorch twin (`cotnav_train::bench::pytorch_inference`) on the same thread count.

use anyhow::{Context, Result};
use cotnav_data::timing::Timing;
use cotnav_model::ModelSize;
use cotnav_train::bench::{pytorch_inference, OfficialSources};

/// Runs the benchmark on `backend` and prints its table: `runs` timed runs of `batch` frames
/// per network of `size` (both sizes without one), the twins' beside them when `pytorch` (the
/// official networks of `official` among them).
pub fn run(
    backend: &str,
    batch: usize,
    runs: usize,
    size: Option<ModelSize>,
    pytorch: bool,
    official: &OfficialSources,
) -> Result<()> {
    let sizes = size.map_or(vec![ModelSize::Tiny, ModelSize::Paper], |s| vec![s]);
    if sizes.contains(&ModelSize::Small) {
        anyhow::bail!("--size small; expected tiny or paper (the sizes of every network)");
    }
    let twins = if pytorch {
        let python = cotnav_export::verify::test_python().context(
            "no Python with PyTorch: run scripts/setup-python.sh or set COTNAV_PYTHON (or pass --no-pytorch)",
        )?;
        pytorch_inference(&python, runs, batch, &sizes, official)?
    } else {
        Vec::new()
    };
    let device = cotnav_train::backend::device(backend, "cpu")?;
    println!(
        "inference, batch {batch}, {} threads on both sides (RAYON_NUM_THREADS sets them); medians of {} runs after a warm-up run, [fastest-slowest]",
        rayon::current_num_threads(),
        runs.max(1)
    );
    println!("| model | config | input | ms/frame | PyTorch ms/frame | ratio | backend |");
    println!("|---|---|---|---:|---:|---:|---|");
    for t in cotnav_model::bench::time_inference(&device, batch, runs, &sizes) {
        let ms = Timing::of(&t.per_frame_s);
        let twin = twins
            .iter()
            .find(|p| p.kind == t.kind.name() && (p.height, p.width) == (t.height, t.width));
        let (reference, ratio) = twin.map_or(("-".into(), "-".into()), |p| {
            (
                format!("{:.1} [{:.1}-{:.1}]", p.ms[0], p.ms[1], p.ms[2]),
                format!("{:.2}", ms.median_s * 1e3 / p.ms[0]),
            )
        });
        println!(
            "| {} | {} | {}x{} | {:.1} [{:.1}-{:.1}] | {reference} | {ratio} | {device:?} |",
            t.kind,
            t.config,
            t.height,
            t.width,
            ms.median_s * 1e3,
            ms.min_s * 1e3,
            ms.max_s * 1e3
        );
    }
    Ok(())
}
