//! `cotnav bench train`: training ms/step of the U-Net-ResNet (tiny: ResNet-18, paper:
//! ResNet-50) and AsymFormer (tiny, paper: B0_T) on each backend, beside their PyTorch twins
//! on the same machine, with the kernels each backend ran.

use anyhow::{bail, Context, Result};
use burn::optim::GradientsParams;
use burn::tensor::{Distribution, Tensor};
use cotnav_kernels::FusedAdamW;
use cotnav_model::CotNetwork;
use cotnav_train::batch::Batch;
use cotnav_train::config::ModelConfig;
use cotnav_train::loss::masked_mae;
use cotnav_train::network::seeded;
use cotnav_train::step::train_step;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// What to time.
pub struct Options {
    /// Timed steps (after two warm-up steps).
    pub steps: usize,
    /// Batch size.
    pub batch: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Model sizes.
    pub sizes: Vec<String>,
    /// Networks (`model.kind`).
    pub kinds: Vec<String>,
    /// A checkout of the official AsymFormer, for the B0_T twin.
    pub asymformer_src: Option<std::path::PathBuf>,
    /// Backends.
    pub backends: Vec<String>,
    /// Also time the PyTorch twin.
    pub pytorch: bool,
}

/// Mean ms of a training step and of its phases.
#[derive(Debug, Clone, Copy, Default)]
struct StepTimes {
    /// The whole step.
    step: f64,
    /// Forward pass and loss.
    forward: f64,
    /// Backward pass (gradients by parameter).
    backward: f64,
    /// AdamW update.
    optimizer: f64,
}

/// Times `options.steps` training steps of `size` on `backend` after two warm-up steps. The
/// backends run eagerly on the CPU, so a phase ends when its last operation returns; the loss
/// is read back to close the forward phase.
fn time_steps(options: &Options, kind: &str, size: &str, backend: &str) -> Result<StepTimes> {
    let device = cotnav_train::backend::device(backend, "cpu")?.autodiff();
    let config = ModelConfig {
        kind: kind.parse().map_err(anyhow::Error::msg)?,
        size: size.parse().map_err(anyhow::Error::msg)?,
    };
    let shape = |c: usize| [options.batch, c, options.height, options.width];
    let (model, batch) = seeded(&device, 1, || {
        let model = cotnav_train::network::network(&config, &device);
        let batch = Batch {
            rgb: Tensor::random(shape(3), Distribution::Normal(0.0, 1.0), &device),
            depth: Tensor::random(shape(1), Distribution::Uniform(0.0, 1.0), &device),
            label: Tensor::random(shape(1), Distribution::Uniform(0.5, 2.0), &device),
        };
        (model, batch)
    });
    let mut optimizer = FusedAdamW::new(0.01).init();
    let mut model = model;
    for _ in 0..2 {
        model = train_step(model, &mut optimizer, &batch, 1e-4).0;
    }
    let mut times = StepTimes::default();
    let ms = |since: Instant| since.elapsed().as_secs_f64() * 1e3 / options.steps as f64;
    for _ in 0..options.steps {
        let started = Instant::now();
        let loss = masked_mae(
            model.cot(batch.rgb.clone(), batch.depth.clone()),
            batch.label.clone(),
        );
        let _ = loss.clone().into_scalar::<f32>();
        times.forward += ms(started);
        let phase = Instant::now();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        times.backward += ms(phase);
        let phase = Instant::now();
        model = optimizer.step(1e-4, model, grads);
        times.optimizer += ms(phase);
        times.step += ms(started);
    }
    Ok(times)
}

/// Step times of the PyTorch twins, by size, from scripts/reference/bench_train.py.
fn pytorch_steps(options: &Options) -> Result<Vec<(String, StepTimes)>> {
    let python = cotnav_export::verify::test_python().context(
        "no Python with PyTorch: run scripts/setup-python.sh or set COTNAV_PYTHON (or pass --no-pytorch)",
    )?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/bench_train.py");
    let mut command = Command::new(&python);
    command.arg(&script).args([
        "--steps",
        &options.steps.to_string(),
        "--batch",
        &options.batch.to_string(),
        "--height",
        &options.height.to_string(),
        "--width",
        &options.width.to_string(),
        "--sizes",
        &options.sizes.join(","),
    ]);
    if let Some(src) = &options.asymformer_src {
        command.arg("--asymformer-src").arg(src);
    }
    let output = command
        .output()
        .with_context(|| format!("{}: cannot run", python.display()))?;
    if !output.status.success() {
        bail!(
            "{}: {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| l.strip_prefix("ms/step "))
        .map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            let number = |i: usize| -> Result<f64> {
                fields
                    .get(i)
                    .context("expected `ms/step SIZE STEP FORWARD BACKWARD OPTIMIZER`")?
                    .parse()
                    .with_context(|| format!("{}: `{l}`", script.display()))
            };
            Ok((
                fields[0].to_string(),
                StepTimes {
                    step: number(1)?,
                    forward: number(2)?,
                    backward: number(3)?,
                    optimizer: number(4)?,
                },
            ))
        })
        .collect()
}

/// The kernels a training step runs on `backend` (cotnav-kernels' backend extensions).
fn kernels_of(backend: &str) -> &'static str {
    match backend {
        "flex" => "convolution im2col + GEMM (gemm crate) forward, input and weight gradients; batch norm two passes each way; AdamW one fused pass",
        "tch" => "convolution at::conv2d + at::convolution_backward; batch norm at::native_batch_norm and its backward; AdamW in place (ATen lerp_/addcmul_/addcdiv_)",
        _ => "burn's own operations",
    }
}

/// Runs the benchmark and prints its table.
pub fn run(options: &Options) -> Result<()> {
    let threads = std::env::var("OMP_NUM_THREADS")
        .unwrap_or_else(|_| rayon::current_num_threads().to_string());
    let reference = if options.pytorch {
        pytorch_steps(options)?
    } else {
        Vec::new()
    };
    println!(
        "train step (forward, masked MAE, backward, AdamW), batch {} at {}x{}, {} threads",
        options.batch, options.height, options.width, threads
    );
    for backend in &options.backends {
        println!("kernels on {backend}: {}", kernels_of(backend));
    }
    println!(
        "| model | size | backend | ms/step | forward | backward | optimizer | PyTorch ms/step (fwd / bwd / optim) | ratio |"
    );
    println!("|---|---|---|---:|---:|---:|---:|---:|---:|");
    for (kind, size) in options
        .kinds
        .iter()
        .flat_map(|k| options.sizes.iter().map(move |s| (k, s)))
    {
        let twin = match kind.as_str() {
            "asymformer" => format!("asymformer-{size}"),
            _ => size.clone(),
        };
        let torch = reference.iter().find(|(s, _)| *s == twin).map(|(_, t)| *t);
        for backend in &options.backends {
            let t = time_steps(options, kind, size, backend)?;
            let (reference, ratio) = torch.map_or(("-".into(), "-".into()), |p| {
                (
                    format!(
                        "{:.1} ({:.1} / {:.1} / {:.1})",
                        p.step, p.forward, p.backward, p.optimizer
                    ),
                    format!("{:.2}", t.step / p.step),
                )
            });
            println!(
                "| {kind} | {size} | {backend} | {:.1} | {:.1} | {:.1} | {:.1} | {reference} | {ratio} |",
                t.step, t.forward, t.backward, t.optimizer
            );
        }
    }
    Ok(())
}
