//! `cotnav bench`: prints the figure that matters for a capability.

use anyhow::{bail, Context, Result};
use cotnav_data::frame::Frame;
use cotnav_data::timing::{repeat, Timing, RUNS};
use cotnav_data::Dataset;
use cotnav_labels::{LabelSet, MaskSource};
use cotnav_map::bench::{time_planning, MapScene};
use cotnav_model::{ModelKind, ModelSize};
use cotnav_synth::{Preset, SynthConfig, SynthPlan};
use cotnav_train::backend::{Backend, ComputeDevice};
use std::path::PathBuf;

/// Rounds of `cotnav bench model` and `bench train` when the user gives none (`--rounds`): each
/// side of a comparison is timed three times, taking turns.
const ROUNDS: usize = 3;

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
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
    },
    /// Inference ms/frame of every network (paper configs at 480x640, tiny configs at 128x160)
    /// beside its PyTorch twin (scripts/reference/bench_models.py) on the same thread count: SMP's
    /// Unet, a PyTorch copy of the autoencoder, and the official AsymFormer, DFormer and CMX
    /// where their checkouts are given.
    Model {
        /// Timed runs per network and round, after one warm-up run: a round's figure is their
        /// median, printed with the fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
        /// Rounds, each network and its twin taking turns: the figure is the median of the
        /// rounds' medians, the ratio the median of the rounds' ratios.
        #[arg(long, default_value_t = ROUNDS)]
        rounds: usize,
        /// Only this size (tiny or paper).
        #[arg(long)]
        size: Option<ModelSize>,
        /// Only this network (any network `cotnav models` lists).
        #[arg(long)]
        model: Option<ModelKind>,
        /// Skip the PyTorch twins.
        #[arg(long)]
        no_pytorch: bool,
        /// Batch size.
        #[arg(long, default_value_t = 1)]
        batch: usize,
        /// Backend (flex, or tch when built with it).
        #[arg(long, default_value = "flex")]
        backend: Backend,
        /// Device of the backend and of the twins: cpu, cuda or cuda:N (cuda with tch only).
        #[arg(long, default_value = "cpu")]
        device: ComputeDevice,
        /// A checkout of the official AsymFormer (Fourier7754/AsymFormer), for the B0_T twin.
        #[arg(long)]
        asymformer_src: Option<std::path::PathBuf>,
        /// A checkout of the official DFormer (VCIP-RGBD/DFormer), for the DFormer twins.
        #[arg(long)]
        dformer_src: Option<std::path::PathBuf>,
        /// A checkout of the official CMX (huaaaliu/RGBX_Semantic_Segmentation), for the CMX
        /// twins.
        #[arg(long)]
        cmx_src: Option<std::path::PathBuf>,
    },
    /// Training ms/step (forward, masked MAE, backward, AdamW) of the tiny and paper U-Net and
    /// AsymFormer on every backend built in, and of their PyTorch twins
    /// (scripts/reference/bench_train.py: SMP's Unet; the official B0_T with --asymformer-src)
    /// where the test Python environment has PyTorch.
    Train {
        /// Timed steps per network and round (after two warm-up steps).
        #[arg(long, default_value_t = 5)]
        steps: usize,
        /// Rounds, each network and its twin taking turns: the figure is the median of the
        /// rounds' medians, the ratio the median of the rounds' ratios.
        #[arg(long, default_value_t = ROUNDS)]
        rounds: usize,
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
        size: Option<ModelSize>,
        /// Only this backend (flex, tch). Without it: every backend built in on the CPU, tch on
        /// a CUDA device.
        #[arg(long)]
        backend: Option<Backend>,
        /// Device of the backends and of the twin: cpu, cuda or cuda:N (cuda with tch only).
        #[arg(long, default_value = "cpu")]
        device: ComputeDevice,
        /// Only this network (any COT network `cotnav models` lists; DFormer and CMX have no
        /// training twin).
        #[arg(long)]
        model: Option<ModelKind>,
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
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
    },
    /// Time of planning (energy-optimal and shortest path) across a map of SIZE x SIZE cells.
    Plan {
        /// Map side in cells.
        #[arg(long, default_value_t = 2000)]
        size: usize,
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
        /// Also plan over this many locomotion modes (each its own relief, a switch energy of
        /// 0.5 m) beside the single-mode search (1: only the single-mode figures).
        #[arg(long, default_value_t = 1)]
        modes: usize,
    },
    /// MB/s of `cotnav ingest bag` on a bag of 640x480 images: a synthetic paper world of
    /// `--frames` keyframes written as a bag by scripts/reference/dataset_to_bag.py (rosbags; not
    /// timed), then ingested.
    Ingest {
        /// Keyframes of the generated world.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Chunk compression of a ROS1 bag: none, lz4 or bz2.
        #[arg(long, default_value = "none")]
        compression: String,
        /// Bag formats timed one after the other on the same images, comma-separated: ros1,
        /// ros2-sqlite3, ros2-mcap.
        #[arg(long, default_value = "ros1,ros2-sqlite3,ros2-mcap")]
        format: String,
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
    },
    /// Time of each camera-image conversion of `cotnav ingest` on one 640x480 keyframe of a
    /// synthetic paper world (Bayer demosaicing, 4:2:2 Y'CbCr, rectification through a plumb_bob
    /// lens, compressedDepth PNG and RVL decoding) beside OpenCV's on the same bytes and thread
    /// count (scripts/reference/bench_camera.py, opencv-python-headless).
    Camera {
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = 20)]
        runs: usize,
    },
    /// Frames/s and ms per stage of `cotnav run` at 640x480 on a synthetic paper world of
    /// `--frames` keyframes, replanning every frame: with the world's gt/ images standing in for
    /// the network (the pipeline alone), then with the default network's inference (untrained
    /// weights) on `--model-frames` of them, through burn (the default backend) and ONNX Runtime.
    Run {
        /// Keyframes of the generated world.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Keyframes replayed with the network's inference (0: skip).
        #[arg(long, default_value_t = 10)]
        model_frames: usize,
        /// Replays of the whole world without the network, after one warm-up replay: the figures
        /// are medians over every frame of them.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
        /// ONNX Runtime's execution providers timed, comma-separated (cpu, cuda, tensorrt).
        #[arg(long, value_delimiter = ',', default_value = "cpu")]
        providers: Vec<cotnav_robot::engine::OrtProvider>,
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
        /// Timed runs, after one warm-up run: the figure is their median, printed with the
        /// fastest and slowest.
        #[arg(long, default_value_t = RUNS)]
        runs: usize,
    },
}

/// Runs a benchmark.
pub fn run(bench: Bench) -> Result<()> {
    let threads = rayon::current_num_threads();
    match bench {
        Bench::Synth {
            preset,
            frames,
            seed,
            runs,
        } => {
            let config = SynthConfig::preset_with(preset, seed, frames);
            let dir = tempfile::tempdir()?;
            let mut run = 0;
            let mut rendering = Vec::new();
            let (whole, summary) = repeat(1, runs, || {
                run += 1;
                let world = dir.path().join(format!("world{run}"));
                let summary = SynthPlan::generate(&config, None, &world, false, &|| {})?;
                rendering.push(summary.keyframe_seconds);
                std::fs::remove_dir_all(&world)?;
                anyhow::Ok(summary)
            })?;
            let keyframes = Timing::of(&rendering[1..]);
            println!(
                "synth {preset:?} {}x{}, {} keyframes (render + sensors + PNG, {threads} threads): {}; whole dataset {}",
                config.width,
                config.height,
                summary.keyframes,
                keyframes.rate(summary.keyframes as f64, "keyframes"),
                whole.ms(1.0)
            );
        }
        Bench::Map {
            frames,
            model_frames,
            runs,
        } => {
            let scene = MapScene::new(frames);
            let t = scene.time_mapping(runs)?;
            let n = frames as f64;
            println!(
                "map 640x480, {frames} keyframes ({threads} threads; {} cells observed): projection + merge {}",
                t.observed_cells,
                t.in_memory.rate(n, "keyframes")
            );
            println!(
                "map 640x480, COT and depth PNG decoding + projection + merge (cotnav map --labels): {}",
                t.decoded.rate(n, "keyframes")
            );
            if model_frames > 0 {
                let n = model_frames.min(frames);
                let network = cotnav_train::bench::DepthInference::new(480, 640);
                let timing = scene.time_sequential(n, runs, &mut |ground| {
                    Ok(Frame {
                        cot: network.cot(&ground.depth),
                        depth: ground.depth.clone(),
                    })
                })?;
                println!(
                    "map 640x480 with the tiny U-Net's inference ({:?}), {n} keyframes: {}",
                    network.device(),
                    timing.rate(n as f64, "keyframes")
                );
            }
        }
        Bench::Run {
            frames,
            model_frames,
            runs,
            providers,
        } => crate::bench_run::run(frames, model_frames, runs, &providers)?,
        Bench::Plan { size, runs, modes } => {
            if modes == 0 {
                anyhow::bail!("--modes 0; expected at least 1");
            }
            if modes > 1 {
                let t = cotnav_map::bench::time_planning_modes(size, modes, runs)?;
                println!(
                    "plan on {size} x {size} cells over {modes} modes, corner to corner, 1 thread: {} against one mode's {} ({:.2}x; energy / m g {:.1} m with {} switches, one mode {:.1} m)",
                    t.multimodal.ms(1.0),
                    t.single.ms(1.0),
                    t.multimodal.median_s / t.single.median_s,
                    t.path.energy_m,
                    t.path.switches().len(),
                    t.single_energy_m,
                );
            }
            let t = time_planning(size, runs)?;
            println!(
                "plan on {size} x {size} cells, each search alone on 1 thread: energy-optimal path {}, shortest {}",
                t.energy_alone.ms(1.0),
                t.shortest_alone.ms(1.0)
            );
            println!(
                "plan on {size} x {size} cells, corner to corner, both searches side by side ({threads} threads): {} ({:.1} m, energy / m g {:.1} m; shortest {:.1} m, {:.1} m)",
                t.both.ms(1.0),
                t.energy.length_m,
                t.energy.energy_m,
                t.shortest.length_m,
                t.shortest.energy_m
            );
        }
        Bench::Ingest {
            frames,
            compression,
            format,
            runs,
        } => ingest(frames, &format, &compression, runs)?,
        Bench::Camera { runs } => camera(runs)?,
        Bench::Model {
            runs,
            rounds,
            batch,
            backend,
            device,
            size,
            model,
            no_pytorch,
            asymformer_src,
            dformer_src,
            cmx_src,
        } => crate::bench_model::run(&crate::bench_model::Options {
            backend,
            device,
            batch,
            runs,
            rounds,
            size,
            kind: model,
            pytorch: !no_pytorch,
            official: cotnav_train::bench::OfficialSources {
                asymformer: asymformer_src,
                dformer: dformer_src,
                cmx: cmx_src,
            },
        })?,
        Bench::Train {
            steps,
            rounds,
            batch,
            height,
            width,
            size,
            backend,
            device,
            model,
            asymformer_src,
            no_pytorch,
        } => crate::bench_train::run(&cotnav_train::bench::Options {
            steps,
            rounds,
            batch,
            height,
            width,
            sizes: size.map_or(vec![ModelSize::Tiny, ModelSize::Paper], |s| vec![s]),
            backends: backend.map_or_else(
                || match device {
                    ComputeDevice::Cpu => cotnav_train::backend::built_in(),
                    ComputeDevice::Cuda(_) => vec![Backend::Tch],
                },
                |b| vec![b],
            ),
            device,
            kinds: model.map_or(vec![ModelKind::UNetResNet, ModelKind::AsymFormer], |m| {
                vec![m]
            }),
            asymformer_src,
            pytorch: !no_pytorch,
        })?,
        Bench::Label {
            set,
            masks,
            dataset,
            preset,
            frames,
            runs,
        } => {
            let scratch = tempfile::tempdir()?;
            let root = match dataset {
                Some(root) => root,
                None => {
                    let config = SynthConfig::preset_with(preset, 1, frames);
                    SynthPlan::generate(
                        &config,
                        None,
                        &scratch.path().join("world"),
                        false,
                        &|| {},
                    )?
                    .path
                }
            };
            let dataset = Dataset::open(&root)?;
            let t = cotnav_labels::bench::time_labelling(&dataset, set, masks, runs)?;
            let (w, h) = dataset.image_size();
            println!(
                "label {set} {w}x{h}{}, {} keyframes ({threads} threads; {:.2}% labelled): {}; path COT, ribbon and cloud index once {}",
                if set == LabelSet::Sl { String::new() } else { format!(" --masks {masks:?}").to_lowercase() },
                t.stats.keyframes,
                t.stats.labelled_pct,
                t.label.rate(t.stats.keyframes as f64, "keyframes"),
                t.setup.ms(1.0)
            );
        }
    }
    Ok(())
}

/// Runs the reference script `script` (`name` in scripts/reference/: a writer or a twin) with
/// `args` under `python`; its standard output.
fn run_twin(
    python: &std::path::Path,
    script: &std::path::Path,
    args: &[std::ffi::OsString],
    name: &str,
) -> Result<String> {
    let twin = std::process::Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .with_context(|| format!("{}: cannot run", python.display()))?;
    if !twin.status.success() {
        bail!(
            "{} scripts/reference/{name}: {} (run scripts/setup-python.sh for rosbags and OpenCV)",
            python.display(),
            String::from_utf8_lossy(&twin.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&twin.stdout).into_owned())
}

/// The bytes of a dataset's rgb/ and depth/ PNGs.
fn dataset_png_bytes(root: &std::path::Path) -> Result<u64> {
    let mut bytes = 0;
    for dir in ["rgb", "depth"] {
        for entry in std::fs::read_dir(root.join(dir))? {
            bytes += entry?.metadata()?.len();
        }
    }
    Ok(bytes)
}

/// The plumb_bob lens of `cotnav bench camera`: a wide-angle camera's barrel distortion.
const BENCH_LENS: [f64; 5] = [-0.28, 0.07, 0.0005, -0.0008, 0.0];

/// `cotnav bench camera`: one keyframe of a paper world, its images written by the OpenCV twin
/// (which times OpenCV on them), then converted by cotnav.
fn camera(runs: usize) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let world = dir.path().join("world");
    let config = SynthConfig::preset_with(Preset::Paper, 1, Some(1));
    SynthPlan::generate(&config, None, &world, false, &|| {})?;
    let dataset = Dataset::open(&world)?;
    let k = &dataset.keyframes[0];
    let c = &dataset.spec.camera;
    let scripts = cotnav_train::reference_scripts::ReferenceScripts::unpack()?;
    let script = scripts
        .script("bench_camera.py")
        .context("bench_camera.py is not built into this binary")?;
    let python = cotnav_export::verify::python();
    let threads = rayon::current_num_threads();
    let lens = BENCH_LENS.map(|v| v.to_string()).join(",");
    let printed = run_twin(
        &python,
        &script,
        &[
            world.join(&k.rgb).into_os_string(),
            world.join(&k.depth).into_os_string(),
            dir.path().as_os_str().to_owned(),
            format!("--intrinsics={},{},{},{}", c.fx, c.fy, c.cx, c.cy).into(),
            format!("--distortion={lens}").into(),
            "--runs".into(),
            runs.to_string().into(),
            "--threads".into(),
            threads.to_string().into(),
        ],
        "bench_camera.py",
    )?;
    let opencv: std::collections::BTreeMap<&str, f64> = printed
        .lines()
        .filter_map(|l| {
            let mut words = l.split_whitespace();
            (words.next() == Some("ms")).then_some(())?;
            Some((words.next()?, words.next()?.parse().ok()?))
        })
        .collect();
    let camera = cotnav_ingest::rectify::CalibratedCamera::monocular(
        c.width,
        c.height,
        cotnav_ingest::rectify::Intrinsics {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
        },
        Some(cotnav_ingest::rectify::Distortion::PlumbBob(BENCH_LENS)),
    );
    let images = cotnav_ingest::bench::CameraImages::read(dir.path(), camera)?;
    println!(
        "camera images {}x{}, {threads} threads, against {}",
        c.width,
        c.height,
        printed.lines().next().unwrap_or("OpenCV")
    );
    for (name, t) in cotnav_ingest::bench::time_camera(&images, runs)? {
        let against = match (name, opencv.get(name)) {
            ("depth-rvl", _) => match opencv.get("depth-png") {
                Some(png) => format!(
                    "; OpenCV reads no RVL: {:.2}x its PNG decoding of the same depth",
                    t.median_s * 1e3 / png
                ),
                None => String::new(),
            },
            (_, Some(ms)) => format!("; OpenCV {ms:.2} ms: {:.2}x", t.median_s * 1e3 / ms),
            (_, None) => "; OpenCV: not timed".into(),
        };
        println!("  {name}: {}{against}", t.ms(1.0));
    }
    Ok(())
}

/// `cotnav bench ingest`: a paper world written as a bag by scripts/reference/dataset_to_bag.py
/// (not timed), then ingested.
fn ingest(frames: usize, formats: &str, compression: &str, runs: usize) -> Result<()> {
    let formats: Vec<&str> = formats.split(',').collect();
    if let Some(bad) = formats
        .iter()
        .find(|f| !["ros1", "ros2-sqlite3", "ros2-mcap"].contains(f))
    {
        bail!("--format {bad}; expected ros1, ros2-sqlite3 or ros2-mcap (comma-separated)");
    }
    let dir = tempfile::tempdir()?;
    let world = dir.path().join("world");
    let config = SynthConfig::preset_with(Preset::Paper, 1, Some(frames));
    SynthPlan::generate(&config, None, &world, false, &|| {})?;
    let scripts = cotnav_train::reference_scripts::ReferenceScripts::unpack()?;
    let script = scripts
        .script("dataset_to_bag.py")
        .context("dataset_to_bag.py is not built into this binary")?;
    let twin_script = scripts
        .script("bench_ingest.py")
        .context("bench_ingest.py is not built into this binary")?;
    let python = cotnav_export::verify::python();
    let dataset = Dataset::open(&world)?;
    let mut first: Option<f64> = None;
    for format in formats {
        // A ROS1 bag is a `.bag` file, a ROS2 bag a folder (named without it, as rosbags wants).
        let bag = dir.path().join(match format {
            "ros1" => "ros1.bag",
            folder => folder,
        });
        run_twin(
            &python,
            &script,
            &[
                world.clone().into_os_string(),
                bag.clone().into_os_string(),
                "--format".into(),
                format.into(),
                "--compression".into(),
                compression.into(),
            ],
            "dataset_to_bag.py",
        )?;
        let out = dir.path().join(format!("{format}-ingested"));
        let t = cotnav_ingest::bench::time_ingest(&bag, &dataset, &out, runs)?;
        let seconds = t.timing.median_s;
        let mut against = first.map_or(String::new(), |s| {
            format!(" ({:.2}x the time of the first format)", seconds / s)
        });
        first.get_or_insert(seconds);
        // The last run's dataset: one warm-up run, then `runs` (time_ingest names them run1...).
        let png_bytes = dataset_png_bytes(&out.join(format!("run{}", runs.max(1) + 1)))?;
        let twin_dir = dir.path().join(format!("{format}-twin"));
        std::fs::create_dir_all(&twin_dir)?;
        let printed = run_twin(
            &python,
            &twin_script,
            &[
                bag.clone().into_os_string(),
                twin_dir.clone().into_os_string(),
                "--runs".into(),
                runs.max(1).to_string().into(),
                "--threads".into(),
                rayon::current_num_threads().to_string().into(),
            ],
            "bench_ingest.py",
        )?;
        let field = |key: &str| {
            printed
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|rest| rest.split_whitespace().next())
                .and_then(|v| v.parse::<f64>().ok())
                .with_context(|| format!("bench_ingest.py printed no `{key}`: {printed}"))
        };
        let (twin_ms, twin_bytes) = (field("ms ingest ")?, field("bytes ")?);
        against.push_str(&format!(
            "; {:.2}x the rosbags + OpenCV twin's {twin_ms:.1} ms (it reads and writes the images \
             only; PNGs {:.1} MB here, {:.1} MB there)",
            seconds * 1e3 / twin_ms,
            png_bytes as f64 / 1e6,
            twin_bytes / 1e6
        ));
        let mb = t.summary.bytes as f64 / 1e6;
        println!(
            "ingest bag ({format}{}), {}x{}: {mb:.1} MB, {} keyframes (PNG encoding included, {} threads): {}; {}{against}",
            if format == "ros1" { format!(", {compression}") } else { String::new() },
            dataset.spec.camera.width,
            dataset.spec.camera.height,
            t.summary.keyframes,
            rayon::current_num_threads(),
            t.timing.rate(mb, "MB"),
            t.timing.rate(t.summary.keyframes as f64, "keyframes")
        );
        std::fs::remove_dir_all(&out)?;
    }
    Ok(())
}
