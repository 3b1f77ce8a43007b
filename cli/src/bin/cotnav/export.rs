//! `cotnav export`: a trained run, a checkpoint or a fresh network as an ONNX file for TensorRT,
//! with `--verify` running it in ONNX Runtime against burn.

use anyhow::{bail, Context, Result};
use burn::module::Module;
use burn::tensor::Device;
use cotnav_data::atomic::{check_output_file, Existing};
use cotnav_data::mode::Mode;
use cotnav_data::Dataset;
use cotnav_export::networks::{
    takes_keyframe, verification_cases, verify_file, worst, ExportPlan, Exportable, KeyframeFeed,
    TOLERANCE,
};
use cotnav_export::proto::written_by_cotnav;
use cotnav_export::{tensorrt, ExportSpec};
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::{ModelKind, ModelSize};
use cotnav_train::checkpoint::{load_weights, trained_network};
use cotnav_train::config::ModelConfig;
use cotnav_train::network::seeded;
use cotnav_train::predict::keyframe_input;
use cotnav_train::sources::dataset_root;
use std::path::PathBuf;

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
    /// Input height, a multiple of 32 (default: the run's training height, else 480).
    #[arg(long)]
    height: Option<usize>,
    /// Input width, a multiple of 32 (default: the run's training width, else 640).
    #[arg(long)]
    width: Option<usize>,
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
    /// Replace an existing ONNX file that cotnav wrote.
    #[arg(long)]
    force: bool,
    /// Check the file with the ONNX checker and compare ONNX Runtime with burn on random and
    /// (for a run) real inputs.
    #[arg(long)]
    verify: bool,
}

fn fresh(kind: ModelKind, size: ModelSize, seed: u64, device: &Device) -> Result<Exportable> {
    if let Err(e) = kind.check_size(size) {
        bail!("--size {e}");
    }
    Ok(if kind == ModelKind::NestedAutoencoder {
        Exportable::Autoencoder(Box::new(seeded(device, seed, || {
            NestedAutoencoderConfig::of_size(size).init(device)
        })))
    } else {
        let config = ModelConfig {
            kind,
            size,
            ..ModelConfig::default()
        };
        Exportable::Network(
            Box::new(seeded(device, seed, || {
                cotnav_train::network::network(&config, device)
            })),
            config.light,
        )
    })
}

/// What is exported: the model, its name, a description of its weights, the run's dataset if it
/// opens and holds the label set the run trained on, and the run's input size (height, width).
struct Source {
    model: Exportable,
    name: String,
    weights: String,
    data: Option<Dataset>,
    trained_size: Option<(usize, usize)>,
    modes: Vec<Mode>,
}

fn source(args: &Args, device: &Device) -> Result<Source> {
    if let Some(run) = &args.run {
        let trained = trained_network(run, &[])?;
        let model = trained.model.to_device(device);
        let root = dataset_root(&trained.config);
        let data = Dataset::open(&root).ok().and_then(|dataset| {
            cotnav_train::samples::label_set_dir(&dataset, trained.config.data.label_set)
                .ok()
                .map(|_| dataset)
        });
        let kind = format!(
            "{} {}",
            trained.config.model.kind, trained.config.model.size
        );
        let weights = format!("{} {} step {}", run.display(), trained.tag, trained.step);
        return Ok(Source {
            model: Exportable::Network(Box::new(model), trained.config.model.light),
            name: kind,
            weights,
            data,
            trained_size: Some((trained.config.height, trained.config.width)),
            modes: trained.config.model.modes.clone(),
        });
    }
    let Some(kind) = args.model else {
        bail!("give --run DIR, or --model KIND (with --checkpoint FILE for trained weights)");
    };
    let model = fresh(kind, args.size, args.seed, device)?;
    let name = format!("{kind} {}", args.size);
    let (model, weights) = match &args.checkpoint {
        Some(path) => {
            let model = match model {
                Exportable::Network(n, light) => {
                    Exportable::Network(Box::new(load_weights(*n, path)?), light)
                }
                Exportable::Autoencoder(a) => {
                    Exportable::Autoencoder(Box::new(load_weights(*a, path)?))
                }
            };
            (model, path.display().to_string())
        }
        None => (model, format!("fresh (seed {})", args.seed)),
    };
    Ok(Source {
        model,
        name,
        weights,
        data: None,
        trained_size: None,
        modes: Vec::new(),
    })
}

/// Runs `cotnav export`.
pub fn run(args: Args) -> Result<()> {
    if args.batch == 0 {
        bail!("--batch 0; expected at least 1");
    }
    let device = Device::default();
    let Source {
        model,
        name,
        weights,
        data,
        trained_size,
        modes,
    } = source(&args, &device)?;
    let (default_height, default_width) = trained_size.unwrap_or((480, 640));
    let (height, width) = (
        args.height.unwrap_or(default_height),
        args.width.unwrap_or(default_width),
    );
    if let Some(e) = cotnav_model::unet_resnet::input_error(height, width) {
        bail!("--height/--width: {e}");
    }
    let max_depth = args
        .max_depth
        .or_else(|| data.as_ref().map(|d| d.spec.camera.max_depth_m))
        .unwrap_or(10.0);
    if !(max_depth.is_finite() && max_depth > 0.0) {
        bail!("--max-depth {max_depth}; expected a positive number of metres");
    }
    let plan = ExportPlan {
        name: name.clone(),
        weights: weights.clone(),
        batch: args.batch,
        height,
        width,
        dynamic_batch: args.dynamic_batch,
        max_depth_m: max_depth,
        modes: modes.clone(),
    };
    let spec = model.spec(&plan);
    check_output_file(
        &args.out,
        Existing::from_force(args.force),
        "an ONNX model",
        written_by_cotnav,
    )?;
    let exported = model
        .export(&spec)
        .with_context(|| format!("exporting {name} ({weights})"))?;
    cotnav_data::atomic::write_file_atomic(&args.out, &exported.bytes)?;
    let outside = tensorrt::unsupported(&exported.op_types);
    println!(
        "wrote {}: {name} ({weights}), {:.1} MB, opset {}, inputs {}, operators {}",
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

/// The first keyframe of the run's dataset as the network's input, for the verification.
fn first_keyframe(data: &Dataset, spec: &ExportSpec, max_depth: f64) -> Result<KeyframeFeed> {
    let keyframe = data
        .keyframes
        .first()
        .with_context(|| format!("{}: no keyframes", data.root.display()))?;
    let [_, _, h, w] = spec.inputs[0].1;
    let (rgb, depth) = keyframe_input(data, keyframe, h, w, max_depth as f32)?;
    Ok(KeyframeFeed {
        label: format!("keyframe {} of {}", keyframe.id, data.root.display()),
        rgb,
        depth,
    })
}

fn verify(
    args: &Args,
    model: &Exportable,
    spec: &ExportSpec,
    data: Option<&Dataset>,
    max_depth: f64,
) -> Result<()> {
    let keyframe = match data {
        Some(data) if takes_keyframe(spec) => Some(first_keyframe(data, spec, max_depth)?),
        Some(_) => None,
        None => {
            println!("no dataset with this model: verifying on random inputs only");
            None
        }
    };
    let cases = verification_cases(spec, args.seed, keyframe);
    let outputs = verify_file(&args.out, model, &cases, &Device::default())?;
    for o in &outputs {
        let (lo, hi) = o.burn_range;
        println!(
            "verify {}: `{}` burn range {lo:.4}..{hi:.4}, ONNX Runtime vs burn max abs diff {:.2e}",
            o.case, o.output, o.max_abs_diff
        );
    }
    let (worst, within) = worst(&outputs);
    if !within {
        bail!(
            "{}: ONNX Runtime differs from burn by {worst:.2e} (> {TOLERANCE:.0e})",
            args.out.display()
        );
    }
    println!("verified: the ONNX checker (full_check) passes and ONNX Runtime matches burn within {TOLERANCE:.0e}");
    Ok(())
}
