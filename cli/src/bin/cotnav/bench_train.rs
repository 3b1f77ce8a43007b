//! `cotnav bench train`: training ms/step of the U-Net-ResNet (tiny: ResNet-18, paper:
//! ResNet-50) and AsymFormer (tiny, paper: B0_T) on each backend, beside their PyTorch twins
//! on the same machine, with the kernels each backend ran (`cotnav_train::bench`).

use anyhow::{Context, Result};
use cotnav_model::ModelKind;
use cotnav_train::bench::{kernels_of, pytorch_steps, time_steps, Options};

/// Runs the benchmark and prints its table.
pub fn run(options: &Options) -> Result<()> {
    let threads = rayon::current_num_threads();
    let reference = if options.pytorch {
        let python = cotnav_export::verify::test_python().context(
            "no Python with PyTorch: run scripts/setup-python.sh or set COTNAV_PYTHON (or pass --no-pytorch)",
        )?;
        pytorch_steps(options, &python)?
    } else {
        Vec::new()
    };
    println!(
        "train step (forward, masked MAE, backward, AdamW), batch {} at {}x{}, {} threads on both sides (RAYON_NUM_THREADS sets them)",
        options.batch, options.height, options.width, threads
    );
    for backend in &options.backends {
        println!("kernels on {backend}: {}", kernels_of(backend));
    }
    println!(
        "medians of {} timed steps after 2 warm-up steps, [fastest-slowest step]",
        options.steps.max(1)
    );
    println!(
        "| model | size | backend | ms/step | forward | backward | optimizer | PyTorch ms/step (fwd / bwd / optim) | ratio |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|");
    for (kind, size) in options
        .kinds
        .iter()
        .flat_map(|k| options.sizes.iter().map(move |s| (k, s)))
    {
        let twin = match kind {
            ModelKind::AsymFormer => format!("asymformer-{size}"),
            _ => size.to_string(),
        };
        let torch = reference.iter().find(|(s, _)| *s == twin).map(|(_, t)| *t);
        for backend in &options.backends {
            let t = time_steps(options, *kind, *size, backend)?;
            let (reference, ratio) = torch.map_or(("-".into(), "-".into()), |p| {
                (
                    format!(
                        "{:.1} [{:.1}-{:.1}] ({:.1} / {:.1} / {:.1})",
                        p.step, p.step_min, p.step_max, p.forward, p.backward, p.optimizer
                    ),
                    format!("{:.2}", t.step / p.step),
                )
            });
            println!(
                "| {kind} | {size} | {backend} | {:.1} [{:.1}-{:.1}] | {:.1} | {:.1} | {:.1} | {reference} | {ratio} |",
                t.step, t.step_min, t.step_max, t.forward, t.backward, t.optimizer
            );
        }
    }
    Ok(())
}
