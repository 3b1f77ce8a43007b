//! `cotnav bench`: prints the figure that matters for a capability.

use anyhow::Result;
use cotnav_data::Dataset;
use cotnav_labels::{LabelSet, Labeller, MaskSource};
use cotnav_synth::Preset;
use std::path::PathBuf;
use std::time::Instant;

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
    /// Inference ms/frame of every network: paper configs at 480x640, tiny configs at 128x160.
    Model {
        /// Timed runs per network (after one warm-up run).
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Batch size.
        #[arg(long, default_value_t = 1)]
        batch: usize,
        /// Backend (flex, or tch when built with it).
        #[arg(long, default_value = "flex")]
        backend: String,
    },
    /// Training ms/step (forward, masked MAE, backward, AdamW) of the tiny and paper U-Net and
    /// AsymFormer on every backend built in, and of their PyTorch twins
    /// (scripts/reference/bench_train.py: SMP's Unet; the official B0_T with --asymformer-src)
    /// where the test Python environment has PyTorch.
    Train {
        /// Timed steps per network (after two warm-up steps).
        #[arg(long, default_value_t = 5)]
        steps: usize,
        /// Batch size.
        #[arg(long, default_value_t = 4)]
        batch: usize,
        /// Input height (a multiple of 32: the 120 is not, so 128 is the default).
        #[arg(long, default_value_t = 128)]
        height: usize,
        /// Input width.
        #[arg(long, default_value_t = 160)]
        width: usize,
        /// Only this size (tiny or paper).
        #[arg(long)]
        size: Option<String>,
        /// Only this backend (flex, tch).
        #[arg(long)]
        backend: Option<String>,
        /// Only this network (unet-resnet or asymformer).
        #[arg(long)]
        model: Option<String>,
        /// A checkout of the official AsymFormer (Fourier7754/AsymFormer), for the B0_T twin.
        #[arg(long)]
        asymformer_src: Option<std::path::PathBuf>,
        /// Skip the PyTorch twin.
        #[arg(long)]
        no_pytorch: bool,
    },
    /// Keyframes/s of mapping at 640x480: projection and merge, with PNG decoding, with the tiny
    /// U-Net's inference.
    Map {
        /// Keyframes mapped without the model.
        #[arg(long, default_value_t = 200)]
        frames: usize,
        /// Keyframes mapped with the model's inference (0: skip).
        #[arg(long, default_value_t = 4)]
        model_frames: usize,
    },
    /// Time of planning (energy-optimal and shortest path) across a map of SIZE x SIZE cells.
    Plan {
        /// Map side in cells.
        #[arg(long, default_value_t = 2000)]
        size: usize,
    },
    /// MB/s of `cotnav ingest bag` on a bag of 640x480 images: a synthetic paper world of
    /// `--frames` keyframes written as a bag by scripts/reference/dataset_to_bag.py (rosbags; not
    /// timed), then ingested.
    Ingest {
        /// Keyframes of the generated world.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Chunk compression of the bag: none, lz4 or bz2.
        #[arg(long, default_value = "none")]
        compression: String,
    },
    /// Keyframes/s of `cotnav label` on a dataset (default: a fresh synthetic paper world).
    Label {
        /// Label set to time.
        #[arg(long, default_value = "sl")]
        set: LabelSet,
        /// Mask source for sl-sam and un-sam.
        #[arg(long, default_value = "builtin")]
        masks: MaskSource,
        /// Dataset to label (its labels/<set>/ is overwritten); without it a synthetic world of
        /// `--preset` is generated in a temporary folder first (not timed).
        #[arg(long)]
        dataset: Option<PathBuf>,
        /// Preset of the generated world.
        #[arg(long, default_value = "paper")]
        preset: Preset,
        /// Keyframes of the generated world (default: the preset's).
        #[arg(long)]
        frames: Option<usize>,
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
        Bench::Map {
            frames,
            model_frames,
        } => crate::bench_map::map(frames, model_frames),
        Bench::Plan { size } => crate::bench_map::plan_time(size),
        Bench::Ingest {
            frames,
            compression,
        } => ingest(frames, &compression),
        Bench::Model {
            runs,
            batch,
            backend,
        } => {
            let device = cotnav_train::backend::device(&backend, "cpu")?;
            let threads = std::env::var("OMP_NUM_THREADS")
                .unwrap_or_else(|_| rayon::current_num_threads().to_string());
            println!("| model | config | input | ms/frame | backend |");
            println!("|---|---|---|---:|---|");
            for (name, config, [h, w], forward) in model_runs(&device, batch) {
                forward();
                let started = Instant::now();
                for _ in 0..runs {
                    forward();
                }
                let ms = started.elapsed().as_secs_f64() * 1000.0 / (runs * batch) as f64;
                println!(
                    "| {name} | {config} | {h}x{w} | {ms:.1} | {:?}, {threads} threads |",
                    device
                );
            }
            Ok(())
        }
        Bench::Train {
            steps,
            batch,
            height,
            width,
            size,
            backend,
            model,
            asymformer_src,
            no_pytorch,
        } => crate::bench_train::run(&cotnav_train::bench::Options {
            steps,
            batch,
            height,
            width,
            sizes: size.map_or(vec!["tiny".into(), "paper".into()], |s| vec![s]),
            backends: backend.map_or_else(
                || {
                    cotnav_train::backend::built_in()
                        .into_iter()
                        .map(String::from)
                        .collect()
                },
                |b| vec![b],
            ),
            kinds: model.map_or(vec!["unet-resnet".into(), "asymformer".into()], |m| vec![m]),
            asymformer_src,
            pytorch: !no_pytorch,
        }),
        Bench::Label {
            set,
            masks,
            dataset,
            preset,
            frames,
        } => {
            let scratch =
                std::env::temp_dir().join(format!("cotnav-bench-label-{}", std::process::id()));
            let root = match dataset {
                Some(root) => root,
                None => {
                    let config = crate::synth::config(preset, 1, frames);
                    crate::synth::generate(&config, &scratch, None, true)?.path
                }
            };
            let dataset = Dataset::open(&root)?;
            let started = Instant::now();
            let labeller = Labeller::new(&dataset, cotnav_labels::LabelParams::default())?;
            let setup = started.elapsed().as_secs_f64();
            let started = Instant::now();
            let stats = labeller.write_set(set, masks, false, &|| {})?;
            let seconds = started.elapsed().as_secs_f64();
            let (w, h) = dataset.image_size();
            println!(
                "label {} {}x{}{}: {} keyframes in {:.2} s = {:.1} keyframes/s ({} threads; {:.2}% labelled); path COT, ribbon and cloud index {:.2} s once",
                set.name(),
                w,
                h,
                if set == LabelSet::Sl { String::new() } else { format!(" --masks {masks:?}").to_lowercase() },
                stats.keyframes,
                seconds,
                stats.keyframes as f64 / seconds,
                rayon::current_num_threads(),
                stats.labelled_pct,
                setup
            );
            if scratch.exists() {
                std::fs::remove_dir_all(&scratch)?;
            }
            Ok(())
        }
    }
}

type Forward = Box<dyn Fn()>;

/// The timed networks: (model, config, [height, width], one inference of `batch` frames).
fn model_runs(
    device: &burn::tensor::Device,
    batch: usize,
) -> Vec<(&'static str, &'static str, [usize; 2], Forward)> {
    use burn::tensor::{Distribution, Tensor};
    use cotnav_model::asymformer::AsymFormerConfig;
    use cotnav_model::autoencoder::NestedAutoencoderConfig;
    use cotnav_model::UNetResNetConfig;
    let input = move |h: usize, w: usize, c: usize| {
        Tensor::<4>::random([batch, c, h, w], Distribution::Normal(0.0, 1.0), device)
    };
    let unet = |config: UNetResNetConfig, h: usize, w: usize| -> Forward {
        let model = config.init(device);
        let (rgb, depth) = (input(h, w, 3), input(h, w, 1));
        Box::new(move || {
            let _ = model.forward(rgb.clone(), depth.clone()).into_data();
        })
    };
    let asymformer = |config: AsymFormerConfig, h: usize, w: usize| -> Forward {
        let model = config.init(device);
        let (rgb, depth) = (input(h, w, 3), input(h, w, 1));
        Box::new(move || {
            let _ = model.forward(rgb.clone(), depth.clone()).into_data();
        })
    };
    let autoencoder = |config: NestedAutoencoderConfig, h: usize, w: usize| -> Forward {
        let model = config.init(device);
        let rgbd = input(h, w, 4);
        Box::new(move || {
            let _ = model.forward(rgbd.clone()).reconstruction.into_data();
        })
    };
    vec![
        (
            "unet-resnet",
            "tiny (ResNet-18)",
            [128, 160],
            unet(UNetResNetConfig::tiny(), 128, 160),
        ),
        (
            "unet-resnet",
            "paper (ResNet-50)",
            [480, 640],
            unet(UNetResNetConfig::paper(), 480, 640),
        ),
        (
            "asymformer",
            "tiny",
            [128, 160],
            asymformer(AsymFormerConfig::tiny(), 128, 160),
        ),
        (
            "asymformer",
            "paper (B0_T)",
            [480, 640],
            asymformer(AsymFormerConfig::b0_t(), 480, 640),
        ),
        (
            "nested-autoencoder",
            "tiny",
            [128, 160],
            autoencoder(NestedAutoencoderConfig::tiny(), 128, 160),
        ),
        (
            "nested-autoencoder",
            "paper",
            [480, 640],
            autoencoder(NestedAutoencoderConfig::paper(), 480, 640),
        ),
    ]
}

/// `cotnav bench ingest`.
fn ingest(frames: usize, compression: &str) -> Result<()> {
    use cotnav_ingest::bag_ingest::{ingest_bag, BagOptions, PoseSource};
    let dir = tempfile::tempdir()?;
    let world = dir.path().join("world");
    let config = crate::synth::config(Preset::Paper, 1, Some(frames));
    crate::synth::generate(&config, &world, None, true)?;
    let bag = dir.path().join("bench.bag");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scripts/reference/dataset_to_bag.py");
    let python = cotnav_export::verify::python();
    let made = std::process::Command::new(&python)
        .arg(&script)
        .arg(&world)
        .arg(&bag)
        .args(["--compression", compression])
        .output()?;
    if !made.status.success() {
        anyhow::bail!(
            "{} {}: {} (run scripts/setup-python.sh for rosbags)",
            python.display(),
            script.display(),
            String::from_utf8_lossy(&made.stderr).trim()
        );
    }
    let dataset = Dataset::open(&world)?;
    let options = BagOptions {
        rgb: "/camera/color/image_raw".into(),
        depth: "/camera/depth/image_rect_raw".into(),
        camera_info: "/camera/color/camera_info".into(),
        poses: PoseSource::Topic("/odom".into()),
        battery: "/battery".into(),
        speed: None,
        rules: cotnav_ingest::keyframes::KeyframeRules {
            distance_m: 0.0,
            angle_deg: 0.0,
            max_gap_s: 0.02,
        },
        base_t_camera: dataset.spec.camera.base_t_camera,
        robot: dataset.spec.robot.clone(),
        min_depth_m: dataset.spec.camera.min_depth_m,
        max_depth_m: dataset.spec.camera.max_depth_m,
        cloud: None,
    };
    let started = Instant::now();
    let summary = ingest_bag(&bag, &dir.path().join("ingested"), &options, false, &|_| {})?;
    let seconds = started.elapsed().as_secs_f64();
    println!(
        "ingest bag ({compression}), {}x{}: {:.1} MB, {} keyframes in {seconds:.2} s = {:.1} MB/s ({:.1} keyframes/s; PNG encoding included, {} threads)",
        dataset.spec.camera.width,
        dataset.spec.camera.height,
        summary.bytes as f64 / 1e6,
        summary.keyframes,
        summary.bytes as f64 / 1e6 / seconds,
        summary.keyframes as f64 / seconds,
        rayon::current_num_threads()
    );
    Ok(())
}
