//! The training benchmark (`cotnav bench train`): ms per training step of a network on a
//! backend, split into forward, backward and AdamW, and the same of its PyTorch twin
//! (scripts/reference/bench_train.py) measured on the same machine.

use crate::batch::Batch;
use crate::config::ModelConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::loss::CotLoss;
use crate::network::seeded;
use crate::reference_scripts::ReferenceScripts;
use crate::step::{cot_loss, train_step};
use burn::optim::GradientsParams;
use burn::tensor::{Distribution, Tensor};
use cotnav_data::timing::Timing;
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

/// Median ms of a training step and of its phases over the timed steps, with the fastest and
/// slowest whole step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    /// The whole step (median).
    pub step: f64,
    /// Forward pass and loss (median).
    pub forward: f64,
    /// Backward pass, gradients by parameter (median).
    pub backward: f64,
    /// AdamW update (median).
    pub optimizer: f64,
    /// The fastest whole step.
    pub step_min: f64,
    /// The slowest whole step.
    pub step_max: f64,
}

impl StepTimes {
    /// The medians of each phase and the spread of the whole step over `steps`, each
    /// `[step, forward, backward, optimizer]` in ms.
    fn of(steps: &[[f64; 4]]) -> StepTimes {
        let phase = |i: usize| Timing::of(&steps.iter().map(|s| s[i]).collect::<Vec<_>>());
        let step = phase(0);
        StepTimes {
            step: step.median_s,
            forward: phase(1).median_s,
            backward: phase(2).median_s,
            optimizer: phase(3).median_s,
            step_min: step.min_s,
            step_max: step.max_s,
        }
    }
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
    let config = ModelConfig {
        kind,
        size,
        ..ModelConfig::default()
    };
    let shape = |c: usize| [options.batch, c, options.height, options.width];
    let (model, batch) = seeded(&device, 1, || {
        let model = crate::network::network(&config, &device);
        let batch = Batch {
            rgb: Tensor::random(shape(3), Distribution::Normal(0.0, 1.0), &device),
            depth: Tensor::random(shape(1), Distribution::Uniform(0.0, 1.0), &device),
            label: Tensor::random(shape(1), Distribution::Uniform(0.5, 2.0), &device),
            shadowed_copies: 0,
        };
        (model, batch)
    });
    let mut optimizer = FusedAdamW::new(0.01).init();
    let mut model = model;
    for _ in 0..2 {
        model = train_step(model, &mut optimizer, &batch, 1e-4).0;
    }
    let ms = |since: Instant| since.elapsed().as_secs_f64() * 1e3;
    let mut steps = Vec::with_capacity(options.steps);
    for _ in 0..options.steps.max(1) {
        let started = Instant::now();
        let loss = cot_loss(&model, &batch, CotLoss::Mae);
        let _ = loss.clone().into_scalar::<f32>();
        let forward = ms(started);
        let phase = Instant::now();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let backward = ms(phase);
        let phase = Instant::now();
        model = optimizer.step(1e-4, model, grads);
        steps.push([ms(started), forward, backward, ms(phase)]);
    }
    Ok(StepTimes::of(&steps))
}

/// Runs the PyTorch twin `script` (under scripts/reference/) with `args` by `python` on as many
/// threads as flex's rayon pool has (OMP_NUM_THREADS), checks that PyTorch reports that count
/// (`torch <version>, N threads`), and returns what it printed.
fn run_twin(python: &Path, name: &str, args: &[String]) -> Result<String> {
    let scripts = ReferenceScripts::unpack()
        .map_err(|e| TrainError::Reference(format!("cannot unpack {name}: {e}")))?;
    let script = scripts
        .script(name)
        .ok_or_else(|| TrainError::Reference(format!("{name}: not a reference script")))?;
    let shown = Path::new("scripts/reference").join(name);
    let mut command = Command::new(python);
    command.env("OMP_NUM_THREADS", rayon::current_num_threads().to_string());
    let output = command
        .arg(&script)
        .args(args)
        .output()
        .on_file(python, "cannot run")?;
    if !output.status.success() {
        return Err(TrainError::Reference(format!(
            "{}: {}",
            shown.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let threads = format!(", {} threads", rayon::current_num_threads());
    if !stdout
        .lines()
        .any(|l| l.starts_with("torch ") && l.ends_with(&threads))
    {
        return Err(TrainError::Reference(format!(
            "{}: expected PyTorch to report `torch <version>{threads}`, the thread count of flex's side; it printed {}",
            shown.display(),
            stdout.trim()
        )));
    }
    Ok(stdout)
}

/// The numbers after `prefix` and `fields` names on each line of `printed` that starts with
/// `prefix`, or an error quoting the line and the layout `expected`.
fn twin_lines(
    printed: &str,
    prefix: &str,
    names: usize,
    numbers: usize,
    expected: &str,
) -> Result<Vec<(Vec<String>, Vec<f64>)>> {
    printed
        .lines()
        .filter_map(|l| l.strip_prefix(prefix))
        .map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            let values: Option<Vec<f64>> = fields
                .get(names..)
                .filter(|v| v.len() == numbers)
                .and_then(|v| v.iter().map(|f| f.parse().ok()).collect());
            let names = fields.iter().take(names).map(|s| s.to_string()).collect();
            values.map(|v| (names, v)).ok_or_else(|| {
                TrainError::Reference(format!("`{prefix}{l}`: expected `{prefix}{expected}`"))
            })
        })
        .collect()
}

/// Step times of the PyTorch twins, by size, from scripts/reference/bench_train.py run by
/// `python` (one with PyTorch) on as many threads as flex's rayon pool has.
pub fn pytorch_steps(options: &Options, python: &Path) -> Result<Vec<(String, StepTimes)>> {
    let mut args: Vec<String> = [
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
    ]
    .map(String::from)
    .to_vec();
    if let Some(src) = &options.asymformer_src {
        args.extend(ASYMFORMER.args(src)?);
    }
    let printed = run_twin(python, "bench_train.py", &args)?;
    Ok(twin_lines(
        &printed,
        "ms/step ",
        1,
        6,
        "SIZE STEP FORWARD BACKWARD OPTIMIZER STEP_MIN STEP_MAX",
    )?
    .into_iter()
    .map(|(names, v)| {
        (
            names[0].clone(),
            StepTimes {
                step: v[0],
                forward: v[1],
                backward: v[2],
                optimizer: v[3],
                step_min: v[4],
                step_max: v[5],
            },
        )
    })
    .collect())
}

/// An official implementation a twin imports: its option, a file any checkout of it holds, and
/// its repository.
struct Official {
    flag: &'static str,
    file: &'static str,
    repo: &'static str,
}

const ASYMFORMER: Official = Official {
    flag: "--asymformer-src",
    file: "src/AsymFormer.py",
    repo: "Fourier7754/AsymFormer",
};
const DFORMER: Official = Official {
    flag: "--dformer-src",
    file: "models/encoders/DFormer.py",
    repo: "VCIP-RGBD/DFormer",
};
const CMX: Official = Official {
    flag: "--cmx-src",
    file: "models/encoders/dual_segformer.py",
    repo: "huaaaliu/RGBX_Semantic_Segmentation",
};

impl Official {
    /// The twin script's arguments for the checkout `src`, refused by name when `src` does not
    /// hold the file the twins import.
    fn args(&self, src: &Path) -> Result<[String; 2]> {
        if !src.join(self.file).is_file() {
            return Err(TrainError::Input(format!(
                "{} {}: no {} there; expected a checkout of {}",
                self.flag,
                src.display(),
                self.file,
                self.repo
            )));
        }
        Ok([self.flag.to_string(), src.display().to_string()])
    }
}

/// Inference ms per frame of a PyTorch twin of `cotnav bench model`: its network, input height
/// and width, and median, fastest and slowest run.
#[derive(Debug, Clone, PartialEq)]
pub struct TwinInference {
    /// The network's name (`unet-resnet`, `nested-autoencoder`, `asymformer`, `dformer`, `cmx`).
    pub kind: String,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Median, min and max ms per frame.
    pub ms: [f64; 3],
}

/// Checkouts of the official implementations whose networks become PyTorch twins.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OfficialSources {
    /// Fourier7754/AsymFormer (B0_T).
    pub asymformer: Option<std::path::PathBuf>,
    /// VCIP-RGBD/DFormer (DFormer-Large, and the official classes at the tiny sizes).
    pub dformer: Option<std::path::PathBuf>,
    /// huaaaliu/RGBX_Semantic_Segmentation (CMX-B2 and tiny).
    pub cmx: Option<std::path::PathBuf>,
}

/// Inference times of the PyTorch twins (scripts/reference/bench_models.py) of the networks of
/// `sizes`, `runs` timed runs of `batch` frames each, on flex's thread count; the official
/// networks of `official` among them.
pub fn pytorch_inference(
    python: &Path,
    runs: usize,
    batch: usize,
    sizes: &[ModelSize],
    official: &OfficialSources,
) -> Result<Vec<TwinInference>> {
    let names: Vec<&str> = sizes.iter().map(|s| s.name()).collect();
    let mut args = vec![
        "--runs".to_string(),
        runs.to_string(),
        "--batch".to_string(),
        batch.to_string(),
        "--sizes".to_string(),
        names.join(","),
    ];
    for (checkout, src) in [
        (ASYMFORMER, &official.asymformer),
        (DFORMER, &official.dformer),
        (CMX, &official.cmx),
    ] {
        if let Some(src) = src {
            args.extend(checkout.args(src)?);
        }
    }
    let printed = run_twin(python, "bench_models.py", &args)?;
    twin_lines(
        &printed,
        "ms/frame ",
        1,
        5,
        "KIND HEIGHT WIDTH MEDIAN MIN MAX",
    )?
    .into_iter()
    .map(|(names, v)| {
        Ok(TwinInference {
            kind: names[0].clone(),
            height: v[0] as usize,
            width: v[1] as usize,
            ms: [v[2], v[3], v[4]],
        })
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
