//! The training benchmark (`cotnav bench train`): ms per training step of a network on a
//! backend, split into forward, backward and AdamW, and the same of its PyTorch twin
//! (scripts/reference/bench_train.py) measured on the same machine.

use crate::batch::Batch;
use crate::config::ModelConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::loss::masked_mae;
use crate::network::seeded;
use crate::step::train_step;
use burn::optim::GradientsParams;
use burn::tensor::{Distribution, Tensor};
use cotnav_kernels::FusedAdamW;
use cotnav_model::{CotNetwork, ModelKind, ModelSize};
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
    pub sizes: Vec<ModelSize>,
    /// Networks.
    pub kinds: Vec<ModelKind>,
    /// A checkout of the official AsymFormer, for the B0_T twin.
    pub asymformer_src: Option<std::path::PathBuf>,
    /// Backends.
    pub backends: Vec<String>,
    /// Also time the PyTorch twin.
    pub pytorch: bool,
}

/// Mean ms of a training step and of its phases.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    /// The whole step.
    pub step: f64,
    /// Forward pass and loss.
    pub forward: f64,
    /// Backward pass (gradients by parameter).
    pub backward: f64,
    /// AdamW update.
    pub optimizer: f64,
}

/// Times `options.steps` training steps of `size` on `backend` after two warm-up steps. The
/// backends run eagerly on the CPU, so a phase ends when its last operation returns; the loss
/// is read back to close the forward phase.
pub fn time_steps(
    options: &Options,
    kind: ModelKind,
    size: ModelSize,
    backend: &str,
) -> Result<StepTimes> {
    let device = crate::backend::device(backend, "cpu")?.autodiff();
    let config = ModelConfig { kind, size };
    let shape = |c: usize| [options.batch, c, options.height, options.width];
    let (model, batch) = seeded(&device, 1, || {
        let model = crate::network::network(&config, &device);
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

/// Step times of the PyTorch twins, by size, from scripts/reference/bench_train.py run by
/// `python` (one with PyTorch) on as many threads as flex's rayon pool has.
pub fn pytorch_steps(options: &Options, python: &Path) -> Result<Vec<(String, StepTimes)>> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/bench_train.py");
    let mut command = Command::new(python);
    // Both sides on the same number of threads: PyTorch's intra-op pool gets flex's rayon pool.
    command.env("OMP_NUM_THREADS", rayon::current_num_threads().to_string());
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
        &options
            .sizes
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>()
            .join(","),
    ]);
    if let Some(src) = &options.asymformer_src {
        command.arg("--asymformer-src").arg(src);
    }
    let output = command.output().on_file(python, "cannot run")?;
    if !output.status.success() {
        return Err(TrainError::Reference(format!(
            "{}: {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let threads = format!(", {} threads", rayon::current_num_threads());
    if !stdout
        .lines()
        .any(|l| l.starts_with("torch ") && l.ends_with(&threads))
    {
        return Err(TrainError::Reference(format!(
            "{}: expected PyTorch to report `torch <version>{threads}`, the thread count of flex's side; it printed {}",
            script.display(),
            stdout.trim()
        )));
    }
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix("ms/step "))
        .map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            let number = |i: usize| -> Result<f64> {
                fields.get(i).and_then(|f| f.parse().ok()).ok_or_else(|| {
                    TrainError::Reference(format!(
                        "{}: `{l}`: expected `ms/step SIZE STEP FORWARD BACKWARD OPTIMIZER`",
                        script.display()
                    ))
                })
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

/// The default model config's network, untrained, predicting COT per pixel for a black image
/// and a depth frame: the inference `cotnav bench map` adds per keyframe.
pub struct DepthInference {
    network: cotnav_model::Network,
    device: burn::tensor::Device,
    size: [usize; 2],
}

impl DepthInference {
    /// The network on the default device for `height` x `width` frames.
    pub fn new(height: usize, width: usize) -> Self {
        let device = burn::tensor::Device::default();
        DepthInference {
            network: crate::network::network(&ModelConfig::default(), &device),
            device,
            size: [height, width],
        }
    }

    /// The device it runs on.
    pub fn device(&self) -> &burn::tensor::Device {
        &self.device
    }

    /// COT per pixel (row-major) for `depth` in metres, normalised by a 10 m maximum depth.
    pub fn cot(&self, depth: &[f32]) -> Vec<f32> {
        let [h, w] = self.size;
        let rgb = Tensor::<4>::zeros([1, 3, h, w], &self.device);
        let depth = Tensor::<4>::from_data(
            burn::tensor::TensorData::new(
                depth.iter().map(|d| d / 10.0).collect::<Vec<f32>>(),
                [1, 1, h, w],
            ),
            &self.device,
        );
        self.network
            .cot(rgb, depth)
            .into_data()
            .try_to_vec()
            .expect("the network's output is f32")
    }
}

/// The kernels a training step runs on `backend` (cotnav-kernels' backend extensions).
pub fn kernels_of(backend: &str) -> &'static str {
    match backend {
        "flex" => "convolution im2col + GEMM (gemm crate) forward, input and weight gradients; batch norm two passes each way; AdamW one fused pass",
        "tch" => "convolution at::conv2d + at::convolution_backward; batch norm at::native_batch_norm and its backward; AdamW in place (ATen lerp_/addcmul_/addcdiv_)",
        _ => "burn's own operations",
    }
}
