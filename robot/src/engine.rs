//! The network of the live pipeline behind one trait, so the robot can run what it has: burn
//! (a trained run on its backend, flex or LibTorch), ONNX Runtime (a `cotnav export` file, the
//! runtime's shared library loaded when the engine opens); and COT images standing in for a network
//! (a label set or a synthetic world's gt/), to run and time the rest of the pipeline alone.

use crate::error::RobotError;
use cotnav_data::names::UnknownName;
use cotnav_data::Keyframe;
use cotnav_map::build::read_cot_png;
use cotnav_train::checkpoint::{trained_network, TrainedNetwork};
use cotnav_train::predict::predict_samples;
use cotnav_train::samples::Sample;
use std::path::{Path, PathBuf};

/// Runs a COT network on one RGB-D frame at a time.
pub trait CotEngine {
    /// What runs the network (for `run.json`).
    fn describe(&self) -> String;

    /// The COT per pixel of `sample`, the frame of `keyframe` (row-major at its size).
    fn predict(&mut self, keyframe: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError>;
}

/// A trained run's network through burn on the run's backend and device.
pub struct BurnEngine {
    trained: TrainedNetwork,
    device: burn::tensor::Device,
    max_depth_m: f32,
    describe: String,
}

impl BurnEngine {
    /// The network of the run in `run_dir` (its best checkpoint, else the latest), with depth
    /// normalised by `max_depth_m` (the recording's valid range, as training did).
    pub fn open(run_dir: &Path, max_depth_m: f64) -> Result<Self, RobotError> {
        let trained = trained_network(run_dir, &[])?;
        let device = trained.config.device()?;
        let describe = format!(
            "burn {} ({} {} checkpoint, step {}) of {}",
            trained.config.backend,
            trained.config.model.kind,
            trained.tag,
            trained.step,
            run_dir.display()
        );
        Ok(BurnEngine {
            trained,
            device,
            max_depth_m: max_depth_m as f32,
            describe,
        })
    }
}

impl CotEngine for BurnEngine {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn predict(&mut self, _: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        let mut cot = predict_samples(
            &self.trained,
            std::slice::from_ref(sample),
            self.max_depth_m,
            0,
            &self.device,
        )
        .map_err(RobotError::Engine)?;
        Ok(cot.pop().unwrap_or_default())
    }
}

/// COT images in place of a network: `<dir>/<keyframe>.png` (a label set, or a synthetic
/// world's `gt/`), for timing and checking the pipeline without inference.
pub struct ImagesEngine {
    dir: PathBuf,
}

impl ImagesEngine {
    /// The COT images of folder `dir`.
    pub fn new(dir: &Path) -> Self {
        ImagesEngine {
            dir: dir.to_path_buf(),
        }
    }
}

impl CotEngine for ImagesEngine {
    fn describe(&self) -> String {
        format!("COT images of {}", self.dir.display())
    }

    fn predict(&mut self, keyframe: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        let path = self.dir.join(format!("{}.png", keyframe.file_stem()));
        Ok(read_cot_png(
            &path,
            (sample.width as u32, sample.height as u32),
        )?)
    }
}

/// The ONNX Runtime execution provider a network runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrtProvider {
    /// The CPU (every build of ONNX Runtime has it).
    Cpu,
    /// NVIDIA CUDA (the `onnxruntime-gpu` wheel, JetPack's build).
    Cuda,
    /// NVIDIA TensorRT (the paper's runtime on the Orin Nano), through ONNX Runtime.
    TensorRt,
}

impl OrtProvider {
    /// ONNX Runtime's name of the provider.
    pub fn name(self) -> &'static str {
        use ort::ep::ExecutionProvider;
        match self {
            OrtProvider::Cpu => ort::ep::CPU::NAME,
            OrtProvider::Cuda => ort::ep::CUDA::NAME,
            OrtProvider::TensorRt => ort::ep::TensorRT::NAME,
        }
    }

    /// Whether the loaded library has it.
    fn available(self) -> ort::Result<bool> {
        use ort::ep::ExecutionProvider;
        match self {
            OrtProvider::Cpu => ort::ep::CPU::is_available(),
            OrtProvider::Cuda => ort::ep::CUDA::is_available(),
            OrtProvider::TensorRt => ort::ep::TensorRT::is_available(),
        }
    }

    /// The provider registered on a session, failing if it cannot be.
    fn dispatch(self) -> ort::ep::ExecutionProviderDispatch {
        match self {
            OrtProvider::Cpu => ort::ep::CPU::default().build(),
            OrtProvider::Cuda => ort::ep::CUDA::default().build(),
            OrtProvider::TensorRt => ort::ep::TensorRT::default().build(),
        }
        .error_on_failure()
    }
}

impl std::str::FromStr for OrtProvider {
    type Err = UnknownName;

    fn from_str(text: &str) -> Result<Self, UnknownName> {
        match text {
            "cpu" => Ok(OrtProvider::Cpu),
            "cuda" => Ok(OrtProvider::Cuda),
            "tensorrt" => Ok(OrtProvider::TensorRt),
            _ => Err(UnknownName {
                what: "execution provider",
                given: text.into(),
                expected: "cpu, cuda or tensorrt",
            }),
        }
    }
}

/// A network exported by `cotnav export`, run by ONNX Runtime on one execution provider,
/// the inputs normalised as the file's `input_normalisation` metadata says and each frame padded
/// at its bottom-right to the file's input size (as burn pads to a multiple of 32).
pub struct OrtEngine {
    session: ort::session::Session,
    /// The runtime's environment, kept for as long as its session.
    _environment: ort::environment::Environment,
    /// Input height and width of the file.
    size: (usize, usize),
    rgb_mean: [f32; 3],
    rgb_std: [f32; 3],
    max_depth_m: f32,
    describe: String,
}

/// What the engine reads of a `cotnav export` file's metadata.
#[derive(serde::Deserialize)]
struct Normalisation {
    rgb_mean: [f32; 3],
    rgb_std: [f32; 3],
    max_depth_m: f32,
}

impl OrtEngine {
    /// The network in `onnx` on ONNX Runtime's shared library at `library` (the pip
    /// `onnxruntime` wheel's `capi/libonnxruntime.so.*`, or a robot's own build) with
    /// `provider`, refused if the library lacks it.
    pub fn open(onnx: &Path, library: &Path, provider: OrtProvider) -> Result<Self, RobotError> {
        let on = |what: &str, e: &dyn std::fmt::Display| {
            RobotError::Engine(format!("{}: {what}: {e}", onnx.display()))
        };
        let environment = ort::init_from(library)
            .map_err(|e| {
                RobotError::Engine(format!(
                    "{}: ONNX Runtime's shared library could not be loaded: {e}",
                    library.display()
                ))
            })?
            .build()
            .map_err(|e| on("ONNX Runtime environment", &e))?;
        if !provider
            .available()
            .map_err(|e| on("execution providers", &e))?
        {
            return Err(RobotError::Engine(format!(
                "the ONNX Runtime of {} has no {}; use --provider cpu, or --ort-lib with a build that has it (the onnxruntime-gpu wheel, JetPack's onnxruntime)",
                library.display(),
                provider.name()
            )));
        }
        let mut builder = ort::session::Session::builder(&environment)
            .map_err(|e| on("ONNX Runtime session", &e))?
            .with_execution_providers([provider.dispatch()])
            .map_err(|e| on(provider.name(), &e))?;
        let session = builder
            .commit_from_file(onnx)
            .map_err(|e| on("not an ONNX file ONNX Runtime can run", &e))?;
        let text = {
            let metadata = session.metadata().map_err(|e| on("metadata", &e))?;
            metadata.custom("input_normalisation")
        };
        let text = text.ok_or_else(|| {
            RobotError::Engine(format!(
                "{}: no `input_normalisation` metadata; expected a file written by `cotnav export` (it says how RGB and depth are normalised)",
                onnx.display()
            ))
        })?;
        let norm: Normalisation = serde_json::from_str(&text).map_err(|e| {
            on(
                "`input_normalisation` metadata: expected rgb_mean, rgb_std, max_depth_m",
                &e,
            )
        })?;
        let names: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
        if names != ["rgb", "depth"] {
            return Err(RobotError::Engine(format!(
                "{}: inputs {names:?}; expected a COT network's [\"rgb\", \"depth\"]",
                onnx.display()
            )));
        }
        let shape = session.inputs()[0]
            .dtype()
            .tensor_shape()
            .map(|s| s.to_vec())
            .unwrap_or_default();
        let (height, width) = match shape[..] {
            [_, 3, h, w] if h > 0 && w > 0 => (h as usize, w as usize),
            _ => {
                return Err(RobotError::Engine(format!(
                    "{}: rgb input of shape {shape:?}; expected [B, 3, H, W] with a fixed H and W",
                    onnx.display()
                )))
            }
        };
        Ok(OrtEngine {
            describe: format!(
                "ONNX Runtime ({}) of {} ({}x{})",
                provider.name(),
                onnx.display(),
                width,
                height
            ),
            session,
            _environment: environment,
            size: (height, width),
            rgb_mean: norm.rgb_mean,
            rgb_std: norm.rgb_std,
            max_depth_m: norm.max_depth_m,
        })
    }
}

impl CotEngine for OrtEngine {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn predict(&mut self, _: &Keyframe, sample: &Sample) -> Result<Vec<f32>, RobotError> {
        let (ph, pw) = self.size;
        let (h, w) = (sample.height, sample.width);
        if h > ph || w > pw {
            return Err(RobotError::Engine(format!(
                "frames of {w}x{h} are larger than the ONNX file's {pw}x{ph} input; export it with --height {} --width {}",
                h.div_ceil(32) * 32,
                w.div_ceil(32) * 32
            )));
        }
        // Padded with zeros at the bottom-right first, then normalised, as burn's batch is.
        let mut rgb = vec![0.0f32; 3 * ph * pw];
        let mut depth = vec![0.0f32; ph * pw];
        for c in 0..3 {
            let plane = &mut rgb[c * ph * pw..(c + 1) * ph * pw];
            for y in 0..ph {
                for x in 0..pw {
                    let v = if y < h && x < w {
                        sample.rgb[3 * (y * w + x) + c]
                    } else {
                        0.0
                    };
                    plane[y * pw + x] = (v - self.rgb_mean[c]) / self.rgb_std[c];
                }
            }
        }
        for y in 0..h {
            for x in 0..w {
                depth[y * pw + x] = sample.depth[y * w + x] / self.max_depth_m;
            }
        }
        let fail = |e: ort::Error| RobotError::Engine(format!("ONNX Runtime: {e}"));
        let rgb = ort::value::TensorRef::from_array_view(([1usize, 3, ph, pw], rgb.as_slice()))
            .map_err(fail)?;
        let depth = ort::value::TensorRef::from_array_view(([1usize, 1, ph, pw], depth.as_slice()))
            .map_err(fail)?;
        let outputs = self
            .session
            .run(ort::inputs!["rgb" => rgb, "depth" => depth])
            .map_err(fail)?;
        let (_, cot) = outputs["cot"].try_extract_tensor::<f32>().map_err(fail)?;
        Ok((0..h)
            .flat_map(|y| cot[y * pw..y * pw + w].iter().copied())
            .collect())
    }
}
