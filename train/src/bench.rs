//! The training benchmark (`cotnav bench train`): ms per training step of a network on a
//! backend, split into forward, backward and AdamW, and the same of its PyTorch twin
//! (scripts/reference/bench_train.py) measured on the same machine.

use crate::backend::{Backend, ComputeDevice};
use crate::batch::Batch;
use crate::config::ModelConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::loss::CotLoss;
use crate::network::seeded;
use crate::reference_scripts::ReferenceScripts;
use crate::step::{cot_loss, train_step};
use burn::optim::GradientsParams;
use burn::optim::ModuleOptimizer;
use burn::tensor::{Distribution, Tensor};
use cotnav_data::timing::Timing;
use cotnav_kernels::FusedAdamW;
use cotnav_model::{CotNetwork, ModelKind, ModelSize, Network};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Instant;

/// What to time.
pub struct Options {
    /// Timed steps per round (after two warm-up steps).
    pub steps: usize,
    /// Rounds, our steps and the twin's taking turns.
    pub rounds: usize,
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
    pub backends: Vec<Backend>,
    /// The device of every backend and of the twin (CUDA with LibTorch only).
    pub device: ComputeDevice,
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

impl StepTimes {
    /// The figure of a network timed in rounds: each phase the median of the rounds' medians,
    /// the fastest and slowest step of all rounds (`rounds` not empty).
    pub fn across(rounds: &[StepTimes]) -> StepTimes {
        let median = |f: fn(&StepTimes) -> f64| {
            Timing::of(&rounds.iter().map(f).collect::<Vec<_>>()).median_s
        };
        StepTimes {
            step: median(|t| t.step),
            forward: median(|t| t.forward),
            backward: median(|t| t.backward),
            optimizer: median(|t| t.optimizer),
            step_min: rounds
                .iter()
                .map(|t| t.step_min)
                .fold(f64::INFINITY, f64::min),
            step_max: rounds.iter().map(|t| t.step_max).fold(0.0, f64::max),
        }
    }
}

/// One network training on one backend, timed step by step: a seeded network, a random batch
/// and cotnav's AdamW, after two warm-up steps.
pub struct StepBench {
    model: Option<Network>,
    optimizer: ModuleOptimizer,
    batch: Batch,
    device: burn::tensor::Device,
}

impl StepBench {
    /// `kind` at `size` on `backend` and `options`' device for its batch and input size, warmed
    /// up. A phase ends when the device has finished its operations: the loss is read back to
    /// close the forward phase, and the device synchronised to close the others (a no-op on
    /// the CPU, where the backends run eagerly; LibTorch on CUDA queues its kernels).
    pub fn new(
        options: &Options,
        kind: ModelKind,
        size: ModelSize,
        backend: Backend,
    ) -> Result<Self> {
        let device = crate::backend::device(backend, options.device)?.autodiff();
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
        sync(&device)?;
        Ok(StepBench {
            model: Some(model),
            optimizer,
            batch,
            device,
        })
    }

    /// Times `steps` (at least one) more training steps.
    pub fn time(&mut self, steps: usize) -> Result<StepTimes> {
        let ms = |since: Instant| since.elapsed().as_secs_f64() * 1e3;
        let mut model = self.model.take().expect("a network between steps");
        let mut times = Vec::with_capacity(steps.max(1));
        for _ in 0..steps.max(1) {
            let started = Instant::now();
            let loss = cot_loss(&model, &self.batch, CotLoss::Mae);
            let _ = loss.clone().into_scalar::<f32>();
            let forward = ms(started);
            let phase = Instant::now();
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            sync(&self.device)?;
            let backward = ms(phase);
            let phase = Instant::now();
            model = self.optimizer.step(1e-4, model, grads);
            sync(&self.device)?;
            times.push([ms(started), forward, backward, ms(phase)]);
        }
        self.model = Some(model);
        Ok(StepTimes::of(&times))
    }
}

/// Waits for `device` to finish the operations it was given.
fn sync(device: &burn::tensor::Device) -> Result<()> {
    device
        .sync()
        .map_err(|e| TrainError::Tensor(format!("{device:?} could not finish a step: {e:?}")))
}

/// A network's figure timed in rounds beside its twin: the two sides take turns (the twin first
/// in the first, third, ... round, last in the others), so a drift of the machine's speed falls
/// on both sides alike.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired<T> {
    /// Our side, round by round.
    pub ours: Vec<T>,
    /// The twin's, round by round; empty without a twin.
    pub twin: Vec<T>,
}

impl<T> Paired<T> {
    /// Takes `rounds` (at least one) turns of `ours` and `twin`; the twin is asked no more from
    /// the first round on where it answers `None` (no twin of the network, or none at all).
    pub fn take_turns<E>(
        rounds: usize,
        mut ours: impl FnMut() -> std::result::Result<T, E>,
        mut twin: impl FnMut() -> std::result::Result<Option<T>, E>,
    ) -> std::result::Result<Self, E> {
        let mut paired = Paired {
            ours: Vec::new(),
            twin: Vec::new(),
        };
        let mut asking = true;
        for round in 0..rounds.max(1) {
            if round % 2 == 1 {
                paired.ours.push(ours()?);
            }
            if asking {
                match twin()? {
                    Some(t) => paired.twin.push(t),
                    None => asking = false,
                }
            }
            if round % 2 == 0 {
                paired.ours.push(ours()?);
            }
        }
        Ok(paired)
    }

    /// The ratio of our side to the twin's in each round by `figure`, sorted; empty without a
    /// twin. Their median is the benchmark's ratio.
    pub fn ratios(&self, figure: impl Fn(&T) -> f64) -> Vec<f64> {
        let mut ratios: Vec<f64> = self
            .ours
            .iter()
            .zip(&self.twin)
            .map(|(o, t)| figure(o) / figure(t))
            .collect();
        ratios.sort_by(f64::total_cmp);
        ratios
    }
}

/// "M (r1, r2, ...)": the median of the rounds' `ratios` (sorted), then each.
pub fn ratio_cell(ratios: &[f64]) -> String {
    let median = Timing::of(ratios).median_s;
    let each: Vec<String> = ratios.iter().map(|r| format!("{r:.2}")).collect();
    format!("{median:.2} ({})", each.join(", "))
}

/// A PyTorch twin script (under scripts/reference/) running with `--serve`: it answers one
/// request on its stdin with one line, on as many threads as flex's rayon pool has
/// (OMP_NUM_THREADS), and ends when its stdin closes.
struct Twin {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    stderr: std::path::PathBuf,
    shown: std::path::PathBuf,
    _scripts: ReferenceScripts,
}

impl Twin {
    /// Starts `name` with `args` by `python` and checks that PyTorch reports the thread count of
    /// flex's side (`torch <version>, N threads`, its first line that starts with `torch `).
    fn start(python: &Path, name: &str, args: &[String]) -> Result<Twin> {
        let scripts = ReferenceScripts::unpack()
            .map_err(|e| TrainError::Reference(format!("cannot unpack {name}: {e}")))?;
        let script = scripts
            .script(name)
            .ok_or_else(|| TrainError::Reference(format!("{name}: not a reference script")))?;
        let stderr = script.with_extension("stderr");
        let log = std::fs::File::create(&stderr).on_file(&stderr, "cannot create")?;
        let mut child = Command::new(python)
            .env("OMP_NUM_THREADS", rayon::current_num_threads().to_string())
            .arg(&script)
            .args(args)
            .arg("--serve")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .on_file(python, "cannot run")?;
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().expect("a piped stdout"));
        let mut twin = Twin {
            child,
            stdin,
            stdout,
            stderr,
            shown: Path::new("scripts/reference").join(name),
            _scripts: scripts,
        };
        let first = loop {
            let line = twin.line("start")?;
            if line.starts_with("torch ") {
                break line;
            }
        };
        let threads = format!(", {} threads", rayon::current_num_threads());
        if !first.ends_with(&threads) {
            return Err(TrainError::Reference(format!(
                "{}: expected PyTorch to report `torch <version>{threads}`, the thread count of flex's side; it printed {first}",
                twin.shown.display(),
            )));
        }
        Ok(twin)
    }

    /// The next line the twin prints, or an error with what it wrote to stderr when it ended
    /// before printing one (`awaited` says what it was asked).
    fn line(&mut self, awaited: &str) -> Result<String> {
        let mut line = String::new();
        let read = self.stdout.read_line(&mut line).unwrap_or(0);
        if read == 0 {
            let _ = self.child.wait();
            let stderr = std::fs::read_to_string(&self.stderr).unwrap_or_default();
            return Err(TrainError::Reference(format!(
                "{}: ended without answering `{awaited}`: {}",
                self.shown.display(),
                stderr.trim()
            )));
        }
        Ok(line.trim_end().to_string())
    }

    /// The twin's answer to `request`, its first line that starts with `prefix` (the official
    /// networks print lines of their own while they are built); `None` where it answers `none
    /// ...` (no twin of what was asked for).
    fn ask(&mut self, request: &str, prefix: &str) -> Result<Option<String>> {
        let stdin = self.stdin.as_mut().expect("stdin open until drop");
        // A twin that has ended refuses the write; the read below then reports its stderr.
        let _ = writeln!(stdin, "{request}").and_then(|_| stdin.flush());
        loop {
            let answer = self.line(request)?;
            if answer.starts_with("none ") {
                return Ok(None);
            }
            if answer.starts_with(prefix) {
                return Ok(Some(answer));
            }
        }
    }
}

impl Drop for Twin {
    fn drop(&mut self) {
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}

/// The numbers after `prefix` and one name of the line `printed`, which must start with
/// `prefix` and hold `numbers` of them, or an error quoting it and the layout `expected`.
fn twin_numbers(printed: &str, prefix: &str, numbers: usize, expected: &str) -> Result<Vec<f64>> {
    printed
        .strip_prefix(prefix)
        .map(|l| l.split_whitespace().skip(1).collect::<Vec<_>>())
        .filter(|v| v.len() == numbers)
        .and_then(|v| v.iter().map(|f| f.parse().ok()).collect())
        .ok_or_else(|| TrainError::Reference(format!("`{printed}`: expected `{prefix}{expected}`")))
}

/// The PyTorch twin of `cotnav bench train` (scripts/reference/bench_train.py), serving step
/// times by size on as many threads as flex's rayon pool has.
pub struct TrainTwin(Twin);

impl TrainTwin {
    /// Starts the twin by `python` (one with PyTorch) for `options`' batch, input size and
    /// device.
    pub fn start(options: &Options, python: &Path) -> Result<Self> {
        let mut args: Vec<String> = [
            "--batch",
            &options.batch.to_string(),
            "--height",
            &options.height.to_string(),
            "--width",
            &options.width.to_string(),
            "--device",
            &options.device.to_string(),
        ]
        .map(String::from)
        .to_vec();
        if let Some(src) = &options.asymformer_src {
            args.extend(ASYMFORMER.args(src)?);
        }
        Twin::start(python, "bench_train.py", &args).map(TrainTwin)
    }

    /// Times `steps` more steps of the twin of `kind` at `size`; `None` where it has none
    /// (AsymFormer tiny; B0_T without `--asymformer-src`).
    pub fn time(
        &mut self,
        kind: ModelKind,
        size: ModelSize,
        steps: usize,
    ) -> Result<Option<StepTimes>> {
        let name = match kind {
            ModelKind::AsymFormer => format!("asymformer-{size}"),
            _ => size.to_string(),
        };
        let Some(answer) = self
            .0
            .ask(&format!("{name} {}", steps.max(1)), "ms/step ")?
        else {
            return Ok(None);
        };
        let v = twin_numbers(
            &answer,
            "ms/step ",
            6,
            "SIZE STEP FORWARD BACKWARD OPTIMIZER STEP_MIN STEP_MAX",
        )?;
        Ok(Some(StepTimes {
            step: v[0],
            forward: v[1],
            backward: v[2],
            optimizer: v[3],
            step_min: v[4],
            step_max: v[5],
        }))
    }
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

/// The PyTorch twins of `cotnav bench model` (scripts/reference/bench_models.py), serving
/// inference times by network on as many threads as flex's rayon pool has.
pub struct ModelTwin(Twin);

impl ModelTwin {
    /// Starts the twins by `python` for batches of `batch` frames on `device`, the official
    /// networks of `official` among them.
    pub fn start(
        python: &Path,
        batch: usize,
        device: ComputeDevice,
        official: &OfficialSources,
    ) -> Result<Self> {
        let mut args = [
            "--batch",
            &batch.to_string(),
            "--device",
            &device.to_string(),
        ]
        .map(String::from)
        .to_vec();
        for (checkout, src) in [
            (ASYMFORMER, &official.asymformer),
            (DFORMER, &official.dformer),
            (CMX, &official.cmx),
        ] {
            if let Some(src) = src {
                args.extend(checkout.args(src)?);
            }
        }
        Twin::start(python, "bench_models.py", &args).map(ModelTwin)
    }

    /// The seconds per frame of `runs` more inferences of the twin of `kind` at `size` (built and
    /// warmed up when first asked for) at `input` (height, width), checked against the twin's;
    /// `None` where it has none.
    pub fn time(
        &mut self,
        kind: ModelKind,
        size: ModelSize,
        input: [usize; 2],
        runs: usize,
    ) -> Result<Option<Timing>> {
        let request = format!("{} {size} {}", kind.name(), runs.max(1));
        let Some(answer) = self.0.ask(&request, "ms/frame ")? else {
            return Ok(None);
        };
        let v = twin_numbers(&answer, "ms/frame ", 5, "KIND HEIGHT WIDTH MEDIAN MIN MAX")?;
        if [v[0], v[1]] != input.map(|d| d as f64) {
            return Err(TrainError::Reference(format!(
                "`{answer}`: expected the twin of {request} at {}x{}",
                input[0], input[1]
            )));
        }
        Ok(Some(Timing {
            median_s: v[2] / 1e3,
            min_s: v[3] / 1e3,
            max_s: v[4] / 1e3,
            runs: runs.max(1),
        }))
    }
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
pub fn kernels_of(backend: Backend) -> &'static str {
    match backend {
        Backend::Flex => "convolution im2col + GEMM (gemm crate) forward, input and weight gradients; batch norm two passes each way; AdamW one fused pass; GELU and its gradient eight lanes at a time; bilinear resampling and its gradient with each row's and column's taps computed once",
        Backend::Tch => "convolution at::conv2d + at::convolution_backward; batch norm at::native_batch_norm and its backward; AdamW in place (ATen lerp_/addcmul_/addcdiv_)",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sides_take_turns_the_twin_first_in_the_first_and_third_round() {
        let order = std::cell::RefCell::new(Vec::new());
        let mut twin = || -> std::result::Result<Option<f64>, ()> {
            order.borrow_mut().push("twin");
            Ok(Some(2.0 * order.borrow().len() as f64))
        };
        let paired = Paired::take_turns(
            3,
            || {
                order.borrow_mut().push("ours");
                Ok(3.0 * order.borrow().len() as f64)
            },
            &mut twin,
        )
        .unwrap();
        assert_eq!(
            *order.borrow(),
            ["twin", "ours", "ours", "twin", "twin", "ours"]
        );
        // Ours at calls 2, 3, 6 (x3), the twin's at calls 1, 4, 5 (x2): rounds 6/2, 9/8, 18/10.
        assert_eq!(paired.ours, [6.0, 9.0, 18.0]);
        assert_eq!(paired.twin, [2.0, 8.0, 10.0]);
        assert_eq!(paired.ratios(|t| *t), [9.0 / 8.0, 1.8, 3.0]);
        assert_eq!(
            ratio_cell(&paired.ratios(|t| *t)),
            "1.80 (1.12, 1.80, 3.00)"
        );
        assert_eq!(ratio_cell(&[0.9, 1.25]), "1.07 (0.90, 1.25)");
    }

    #[test]
    fn a_twin_without_the_network_is_asked_once_and_gives_no_ratio() {
        let mut asked = 0;
        let mut twin = || -> std::result::Result<Option<f64>, ()> {
            asked += 1;
            Ok(None)
        };
        let paired = Paired::take_turns(4, || Ok(1.0), &mut twin).unwrap();
        assert_eq!(asked, 1);
        assert_eq!((paired.ours.len(), paired.twin.len()), (4, 0));
        assert!(paired.ratios(|t| *t).is_empty());
        let alone = Paired::<f64>::take_turns(0, || Ok::<_, ()>(1.0), || Ok(None)).unwrap();
        assert_eq!(alone.ours, [1.0]);
    }

    #[test]
    fn step_times_across_rounds_take_the_median_of_medians_and_the_whole_spread() {
        let round = |step, min, max| StepTimes {
            step,
            forward: step / 2.0,
            backward: step / 4.0,
            optimizer: step / 4.0,
            step_min: min,
            step_max: max,
        };
        let t = StepTimes::across(&[
            round(10.0, 9.0, 12.0),
            round(30.0, 8.0, 40.0),
            round(20.0, 15.0, 21.0),
        ]);
        assert_eq!(
            [
                t.step,
                t.forward,
                t.backward,
                t.optimizer,
                t.step_min,
                t.step_max
            ],
            [20.0, 10.0, 5.0, 5.0, 8.0, 40.0]
        );
    }
}
