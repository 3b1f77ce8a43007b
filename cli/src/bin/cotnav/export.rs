//! `cotnav export`: a trained run, a checkpoint or a fresh network as an ONNX file for TensorRT,
//! with `--verify` running it in ONNX Runtime against burn.

use anyhow::{bail, Context, Result};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_data::Dataset;
use cotnav_export::verify::{max_abs_diff, Feed};
use cotnav_export::{export, tensorrt, ExportSpec};
use cotnav_model::autoencoder::{NestedAutoencoder, NestedAutoencoderConfig};
use cotnav_model::{CotNetwork, ModelKind, ModelSize};
use cotnav_train::batch::{Batch, IMAGENET_MEAN, IMAGENET_STD};
use cotnav_train::checkpoint::{load_weights, trained_network};
use cotnav_train::config::ModelConfig;
use cotnav_train::network::seeded;
use cotnav_train::network::Network;
use cotnav_train::samples::fit;
use cotnav_train::sources::dataset_root;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

/// Largest ONNX Runtime − burn difference `--verify` accepts.
const TOLERANCE: f32 = 1e-4;

/// Arguments of `cotnav export`.
#[derive(clap::Args)]
pub struct Args {
    /// A trained run (runs/<name>): its best checkpoint, else its latest.
    #[arg(long, conflicts_with_all = ["checkpoint", "model"])]
    run: Option<PathBuf>,
    /// A burnpack checkpoint (`*.model.bpk`) of the network named by --model.
    #[arg(long, requires = "model")]
    checkpoint: Option<PathBuf>,
    /// unet-resnet, asymformer or nested-autoencoder (`autoencoder`, its name before 0.2, is
    /// still accepted); alone, exports freshly initialised weights.
    #[arg(long)]
    model: Option<ModelKind>,
    /// small (unet-resnet), tiny or paper (with --model).
    #[arg(long, default_value = "tiny")]
    size: ModelSize,
    /// Input height (a multiple of 32).
    #[arg(long, default_value_t = 480)]
    height: usize,
    /// Input width (a multiple of 32).
    #[arg(long, default_value_t = 640)]
    width: usize,
    /// Batch size of the inputs (ignored with --dynamic-batch).
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// Leave the batch axis symbolic.
    #[arg(long)]
    dynamic_batch: bool,
    /// Depth normalisation in metres (default: the run's dataset camera, else 10).
    #[arg(long)]
    max_depth: Option<f64>,
    /// Seed of fresh weights and of the random --verify inputs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
    /// Check the file with the ONNX checker and compare ONNX Runtime with burn on random and
    /// (for a run) real inputs.
    #[arg(long)]
    verify: bool,
}

/// What is exported.
enum Source {
    Network(Box<Network>),
    Autoencoder(Box<NestedAutoencoder>),
}

/// A trained run's dataset, where it can be opened, with the label set it trained on.
struct RunData {
    dataset: Dataset,
    labels: PathBuf,
}

fn fresh(kind: ModelKind, size: ModelSize, seed: u64, device: &Device) -> Result<Source> {
    if let Err(e) = kind.check_size(size) {
        bail!("--size {e}");
    }
    Ok(if kind == ModelKind::NestedAutoencoder {
        Source::Autoencoder(Box::new(seeded(device, seed, || {
            if size == ModelSize::Paper {
                NestedAutoencoderConfig::paper()
            } else {
                NestedAutoencoderConfig::tiny()
            }
            .init(device)
        })))
    } else {
        let config = ModelConfig { kind, size };
        Source::Network(Box::new(seeded(device, seed, || {
            Network::new(&config, device)
        })))
    })
}

/// The model, a description of its weights, its kind and size, and the run's data if any.
fn source(args: &Args, device: &Device) -> Result<(Source, String, String, Option<RunData>)> {
    if let Some(run) = &args.run {
        let trained = trained_network(run, &[])?;
        let model = trained.model.to_device(device);
        let root = dataset_root(&trained.config);
        let data = Dataset::open(&root).ok().and_then(|dataset| {
            cotnav_train::samples::label_set_dir(&dataset, trained.config.data.label_set)
                .ok()
                .map(|labels| RunData { dataset, labels })
        });
        let kind = format!(
            "{} {}",
            trained.config.model.kind, trained.config.model.size
        );
        let weights = format!("{} {} step {}", run.display(), trained.tag, trained.step);
        return Ok((Source::Network(Box::new(model)), kind, weights, data));
    }
    let Some(kind) = args.model else {
        bail!("give --run DIR, or --model KIND (with --checkpoint FILE for trained weights)");
    };
    let model = fresh(kind, args.size, args.seed, device)?;
    let name = format!("{kind} {}", args.size);
    Ok(match &args.checkpoint {
        Some(path) => {
            let model = match model {
                Source::Network(n) => Source::Network(Box::new(load_weights(*n, path)?)),
                Source::Autoencoder(a) => Source::Autoencoder(Box::new(load_weights(*a, path)?)),
            };
            (model, name, path.display().to_string(), None)
        }
        None => (model, name, format!("fresh (seed {})", args.seed), None),
    })
}

/// Runs `cotnav export`.
pub fn run(args: Args) -> Result<()> {
    if let Some(e) = cotnav_model::unet_resnet::input_error(args.height, args.width) {
        bail!("--height/--width: {e}");
    }
    if args.batch == 0 {
        bail!("--batch 0; expected at least 1");
    }
    let device = Device::default();
    let (model, kind, weights, data) = source(&args, &device)?;
    let max_depth = args
        .max_depth
        .or_else(|| data.as_ref().map(|d| d.dataset.spec.camera.max_depth_m))
        .unwrap_or(10.0);
    if !(max_depth.is_finite() && max_depth > 0.0) {
        bail!("--max-depth {max_depth}; expected a positive number of metres");
    }
    let (b, h, w) = (args.batch, args.height, args.width);
    let autoencoder = matches!(model, Source::Autoencoder(_));
    let mut spec = ExportSpec {
        inputs: if autoencoder {
            vec![("rgbd".into(), [b, 4, h, w])]
        } else {
            vec![("rgb".into(), [b, 3, h, w]), ("depth".into(), [b, 1, h, w])]
        },
        outputs: vec![if autoencoder { "reconstruction" } else { "cot" }.into()],
        dynamic_batch: args.dynamic_batch,
        metadata: vec![],
    };
    spec.metadata = metadata(&kind, &weights, max_depth, autoencoder);
    let exported = match &model {
        Source::Network(n) => export(n.as_ref(), &spec, &network_forward),
        Source::Autoencoder(a) => export(a.as_ref(), &spec, &autoencoder_forward),
    }
    .with_context(|| format!("exporting {kind} ({weights})"))?;
    cotnav_data::atomic::write_file_atomic(&args.out, &exported.bytes)?;
    let outside = tensorrt::unsupported(&exported.op_types);
    println!(
        "wrote {}: {kind} ({weights}), {:.1} MB, opset {}, inputs {}, operators {}",
        args.out.display(),
        exported.bytes.len() as f64 / 1e6,
        cotnav_export::exporter::OPSET,
        spec.inputs
            .iter()
            .map(|(n, s)| {
                let batch = if spec.dynamic_batch {
                    "batch".to_string()
                } else {
                    s[0].to_string()
                };
                format!("{n} [{batch}, {}, {}, {}]", s[1], s[2], s[3])
            })
            .collect::<Vec<_>>()
            .join(", "),
        exported.op_types.join(" ")
    );
    if outside.is_empty() {
        println!("every operator is in TensorRT's ONNX support list");
    } else {
        println!("not in TensorRT's ONNX support list: {}", outside.join(" "));
    }
    if args.verify {
        verify(&args, &model, &spec, data.as_ref(), max_depth)?;
        if !outside.is_empty() {
            bail!(
                "{}: operators TensorRT does not parse: {}",
                args.out.display(),
                outside.join(" ")
            );
        }
    }
    Ok(())
}

fn network_forward(model: &Network, mut x: Vec<Tensor<4>>) -> Vec<Tensor<4>> {
    let depth = x.pop().expect("rgb and depth");
    let rgb = x.pop().expect("rgb and depth");
    vec![model.cot(rgb, depth)]
}

fn autoencoder_forward(model: &NestedAutoencoder, mut x: Vec<Tensor<4>>) -> Vec<Tensor<4>> {
    vec![model.forward(x.pop().expect("rgbd")).reconstruction]
}

/// The `metadata_props` the robot side needs: producer, model, weights, input normalisation.
fn metadata(kind: &str, weights: &str, max_depth: f64, autoencoder: bool) -> Vec<(String, String)> {
    let normalisation = serde_json::json!({
        "rgb": "RGB order, value / 255, then (x - mean) / std per channel",
        "rgb_mean": IMAGENET_MEAN,
        "rgb_std": IMAGENET_STD,
        "depth": "metres / max_depth_m, 0 where the camera has no return",
        "max_depth_m": max_depth,
        "layout": if autoencoder { "rgbd [B, 4, H, W]: the normalised rgb then depth" } else { "rgb [B, 3, H, W], depth [B, 1, H, W]" },
    });
    let output = if autoencoder {
        "reconstruction [B, 4, H, W] of the normalised input"
    } else {
        "cot [B, 1, H, W]: cost of transport, energy / (m g distance), >= 0"
    };
    [
        ("cotnav_version", env!("CARGO_PKG_VERSION").to_string()),
        ("model_kind", kind.to_string()),
        ("weights", weights.to_string()),
        ("input_normalisation", normalisation.to_string()),
        ("max_depth_m", max_depth.to_string()),
        ("output", output.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Random inputs in the normalised ranges: rgb within ImageNet normalisation of [0, 1], depth
/// in [0, 1] with some pixels without return.
fn random_inputs(spec: &ExportSpec, batch: usize, seed: u64) -> Vec<Feed> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    spec.inputs
        .iter()
        .map(|(name, shape)| {
            let shape = vec![batch, shape[1], shape[2], shape[3]];
            let plane = shape[2] * shape[3];
            let values = (0..shape.iter().product::<usize>())
                .map(|i| {
                    let channel = (i / plane) % shape[1];
                    if name == "depth" || (name == "rgbd" && channel == 3) {
                        if rng.random::<f32>() < 0.1 {
                            0.0
                        } else {
                            rng.random::<f32>()
                        }
                    } else {
                        let c = channel % 3;
                        (rng.random::<f32>() - IMAGENET_MEAN[c]) / IMAGENET_STD[c]
                    }
                })
                .collect();
            Feed {
                name: name.clone(),
                shape,
                values,
            }
        })
        .collect()
}

/// The first keyframe of the run's dataset, cropped or padded to the export size.
fn real_inputs(
    spec: &ExportSpec,
    data: &RunData,
    max_depth: f64,
    device: &Device,
) -> Result<Vec<Feed>> {
    let [_, _, h, w] = spec.inputs[0].1;
    let keyframe = data
        .dataset
        .keyframes
        .first()
        .with_context(|| format!("{}: no keyframes", data.dataset.root.display()))?;
    let sample = cotnav_train::samples::load_sample(&data.dataset, keyframe, &data.labels)?;
    let batch = Batch::from_samples(&[fit(&sample, h, w, None)], max_depth as f32, device);
    let values = |t: Tensor<4>| -> Result<Vec<f32>> {
        t.into_data()
            .try_to_vec()
            .map_err(|e| anyhow::anyhow!("{e:?}"))
    };
    let (rgb, depth) = (values(batch.rgb)?, values(batch.depth)?);
    let feed = |name: &str, channels: usize, values: Vec<f32>| Feed {
        name: name.into(),
        shape: vec![1, channels, h, w],
        values,
    };
    Ok(if spec.inputs[0].0 == "rgbd" {
        vec![feed("rgbd", 4, [rgb, depth].concat())]
    } else {
        vec![feed("rgb", 3, rgb), feed("depth", 1, depth)]
    })
}

fn burn_outputs(model: &Source, inputs: &[Feed], device: &Device) -> Result<Vec<Vec<f32>>> {
    let tensors = inputs
        .iter()
        .map(|Feed { shape, values, .. }| {
            Tensor::<4>::from_data(
                TensorData::new(values.clone(), [shape[0], shape[1], shape[2], shape[3]]),
                device,
            )
        })
        .collect();
    let outputs = match model {
        Source::Network(n) => network_forward(&n.valid(), tensors),
        Source::Autoencoder(a) => autoencoder_forward(&a.valid(), tensors),
    };
    outputs
        .into_iter()
        .map(|t| {
            t.into_data()
                .try_to_vec()
                .map_err(|e| anyhow::anyhow!("{e:?}"))
        })
        .collect()
}

fn verify(
    args: &Args,
    model: &Source,
    spec: &ExportSpec,
    data: Option<&RunData>,
    max_depth: f64,
) -> Result<()> {
    let device = Device::default();
    let mut cases = vec![(
        format!("random, batch {}", spec.inputs[0].1[0]),
        random_inputs(spec, spec.inputs[0].1[0], args.seed),
    )];
    if spec.dynamic_batch {
        let b = spec.inputs[0].1[0] + 2;
        cases.push((
            format!("random, batch {b}"),
            random_inputs(spec, b, args.seed + 1),
        ));
    }
    match data {
        Some(data) => {
            if spec.inputs[0].1[0] == 1 || spec.dynamic_batch {
                cases.push((
                    format!(
                        "keyframe {} of {}",
                        data.dataset.keyframes[0].id,
                        data.dataset.root.display()
                    ),
                    real_inputs(spec, data, max_depth, &device)?,
                ));
            }
        }
        None => println!("no dataset with this model: verifying on random inputs only"),
    }
    let mut worst = 0f32;
    for (label, feeds) in cases {
        let ran = cotnav_export::verify::run(&args.out, &feeds).map_err(anyhow::Error::msg)?;
        let expected = burn_outputs(model, &feeds, &device)?;
        for ((name, _, got), want) in ran.outputs.iter().zip(&expected) {
            let diff = max_abs_diff(got, want);
            let (lo, hi) = want
                .iter()
                .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            println!(
                "verify {label}: `{name}` burn range {lo:.4}..{hi:.4}, ONNX Runtime vs burn max abs diff {diff:.2e}"
            );
            worst = if diff.is_nan() {
                f32::NAN
            } else {
                worst.max(diff)
            };
        }
    }
    if worst.is_nan() || worst > TOLERANCE {
        bail!(
            "{}: ONNX Runtime differs from burn by {worst:.2e} (> {TOLERANCE:.0e})",
            args.out.display()
        );
    }
    println!("verified: the ONNX checker (full_check) passes and ONNX Runtime matches burn within {TOLERANCE:.0e}");
    Ok(())
}
