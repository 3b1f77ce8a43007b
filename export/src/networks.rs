//! cotnav's networks as ONNX files: the input and output names the robot side reads (`rgb`,
//! `depth` → `cot`, or with several locomotion modes `cot_<mode>` per mode; the autoencoder
//! `rgbd` → `reconstruction`), the metadata it needs
//! (normalisation, depth range, weights), and the check of a written file in ONNX Runtime
//! against burn on random and given inputs.

use crate::exporter::{export, ExportSpec, OnnxModel};
use crate::verify::{max_abs_diff, Feed};
use crate::ExportError;
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_model::autoencoder::NestedAutoencoder;
use cotnav_model::{CotNetwork, InputLight, Network, IMAGENET_MEAN, IMAGENET_STD};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Largest ONNX Runtime − burn difference a verification accepts.
pub const TOLERANCE: f32 = 1e-4;

/// A network to export.
pub enum Exportable {
    /// A COT network: `rgb [B, 3, H, W]`, `depth [B, 1, H, W]` → `cot [B, 1, H, W]` (one
    /// such output per mode of a multimodal network, `cot_<mode>`), with the lighting of its
    /// RGB input (the run's `model.light`) as the graph's first operations.
    Network(Box<Network>, InputLight),
    /// C-SAM's nested autoencoder: `rgbd [B, 4, H, W]` → `reconstruction [B, 4, H, W]`.
    Autoencoder(Box<NestedAutoencoder>),
}

/// The export's inputs, outputs and metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportPlan {
    /// `kind size` of the network, as `cotnav models` names it.
    pub name: String,
    /// Where the weights come from (a run and checkpoint, a file, or fresh).
    pub weights: String,
    /// Batch, height, width of the inputs.
    pub batch: usize,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Leave the batch axis symbolic.
    pub dynamic_batch: bool,
    /// Depth normalisation in metres.
    pub max_depth_m: f64,
    /// The locomotion modes of a multimodal network, one output each (empty: one output,
    /// `cot`).
    pub modes: Vec<cotnav_data::mode::Mode>,
}

impl ExportPlan {
    /// The COT output names: `cot`, or `cot_<mode>` per mode.
    pub fn cot_outputs(&self) -> Vec<String> {
        if self.modes.is_empty() {
            vec!["cot".into()]
        } else {
            self.modes.iter().map(|m| format!("cot_{m}")).collect()
        }
    }
}

impl Exportable {
    fn is_autoencoder(&self) -> bool {
        matches!(self, Exportable::Autoencoder(_))
    }

    /// The capture's spec for `plan`: names, shapes and metadata.
    pub fn spec(&self, plan: &ExportPlan) -> ExportSpec {
        let (b, h, w) = (plan.batch, plan.height, plan.width);
        let autoencoder = self.is_autoencoder();
        ExportSpec {
            inputs: if autoencoder {
                vec![("rgbd".into(), [b, 4, h, w])]
            } else {
                vec![("rgb".into(), [b, 3, h, w]), ("depth".into(), [b, 1, h, w])]
            },
            outputs: if autoencoder {
                vec!["reconstruction".into()]
            } else {
                plan.cot_outputs()
            },
            dynamic_batch: plan.dynamic_batch,
            metadata: metadata(plan, self),
        }
    }

    /// The ONNX model of `spec`.
    pub fn export(&self, spec: &ExportSpec) -> Result<OnnxModel, ExportError> {
        match self {
            Exportable::Network(n, light) => export(n.as_ref(), spec, &|m: &Network, x| {
                network_forward(m, *light, x)
            }),
            Exportable::Autoencoder(a) => export(a.as_ref(), spec, &autoencoder_forward),
        }
    }

    /// burn's outputs on `inputs` (the network in inference mode).
    pub fn outputs(&self, inputs: &[Feed], device: &Device) -> Result<Vec<Vec<f32>>, ExportError> {
        let tensors = inputs
            .iter()
            .map(|Feed { shape, values, .. }| {
                Tensor::<4>::from_data(
                    TensorData::new(values.clone(), [shape[0], shape[1], shape[2], shape[3]]),
                    device,
                )
            })
            .collect();
        let outputs = match self {
            Exportable::Network(n, light) => network_forward(&n.valid(), *light, tensors),
            Exportable::Autoencoder(a) => autoencoder_forward(&a.valid(), tensors),
        };
        outputs
            .into_iter()
            .map(|t| {
                t.into_data()
                    .try_to_vec()
                    .map_err(|e| ExportError::Runtime(format!("burn output: {e:?}")))
            })
            .collect()
    }
}

/// The network's COT of its input lit by `light`, one output per channel when it has several
/// (one per mode).
fn network_forward(model: &Network, light: InputLight, mut x: Vec<Tensor<4>>) -> Vec<Tensor<4>> {
    let depth = x.pop().expect("rgb and depth");
    let rgb = x.pop().expect("rgb and depth");
    let cot = model.cot(light.apply(rgb), depth);
    match cot.dims()[1] {
        1 => vec![cot],
        modes => (0..modes).map(|m| cot.clone().narrow(1, m, 1)).collect(),
    }
}

fn autoencoder_forward(model: &NestedAutoencoder, mut x: Vec<Tensor<4>>) -> Vec<Tensor<4>> {
    vec![model.forward(x.pop().expect("rgbd")).reconstruction]
}

/// The `metadata_props` the robot side needs: producer, model, weights, input normalisation
/// (and a COT network's lighting of its RGB, which the graph does itself).
fn metadata(plan: &ExportPlan, model: &Exportable) -> Vec<(String, String)> {
    let autoencoder = model.is_autoencoder();
    let mut normalisation = serde_json::json!({
        "rgb": "RGB order, value / 255, then (x - mean) / std per channel",
        "rgb_mean": IMAGENET_MEAN,
        "rgb_std": IMAGENET_STD,
        "depth": "metres / max_depth_m, 0 where the camera has no return",
        "max_depth_m": plan.max_depth_m,
        "layout": if autoencoder { "rgbd [B, 4, H, W]: the normalised rgb then depth" } else { "rgb [B, 3, H, W], depth [B, 1, H, W]" },
    });
    if let Exportable::Network(_, light) = model {
        normalisation["rgb_light"] = serde_json::json!(format!(
            "{}: done inside the graph; feed the normalised image as recorded",
            light.name()
        ));
    }
    let output = if autoencoder {
        "reconstruction [B, 4, H, W] of the normalised input".to_string()
    } else {
        format!(
            "{} [B, 1, H, W]: cost of transport, energy / (m g distance), >= 0",
            plan.cot_outputs().join(", ")
        )
    };
    [
        ("cotnav_version", env!("CARGO_PKG_VERSION").to_string()),
        ("model_kind", plan.name.clone()),
        ("weights", plan.weights.clone()),
        ("input_normalisation", normalisation.to_string()),
        ("max_depth_m", plan.max_depth_m.to_string()),
        ("output", output),
        (
            "modes",
            serde_json::json!(plan.modes.iter().map(|m| m.as_str()).collect::<Vec<_>>())
                .to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Random inputs of `spec` at `batch` in the normalised ranges: rgb within ImageNet
/// normalisation of [0, 1], depth in [0, 1] with a tenth of the pixels without return.
pub fn random_inputs(spec: &ExportSpec, batch: usize, seed: u64) -> Vec<Feed> {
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

/// A recorded keyframe as the network's input, for a verification case on real data.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyframeFeed {
    /// The case's name (`keyframe 1 of DATASET`).
    pub label: String,
    /// ImageNet-normalised RGB, channel planes at the spec's height and width.
    pub rgb: Vec<f32>,
    /// Depth over the maximum depth, one plane.
    pub depth: Vec<f32>,
}

/// Whether a keyframe (batch 1) is a verification case of `spec`: at batch 1 or a dynamic batch.
pub fn takes_keyframe(spec: &ExportSpec) -> bool {
    spec.inputs[0].1[0] == 1 || spec.dynamic_batch
}

/// The verification cases of `spec`: random inputs at its batch (and at two more with a
/// dynamic batch) drawn from `seed`, and `keyframe` when given and [`takes_keyframe`].
pub fn verification_cases(
    spec: &ExportSpec,
    seed: u64,
    keyframe: Option<KeyframeFeed>,
) -> Vec<(String, Vec<Feed>)> {
    let batch = spec.inputs[0].1[0];
    let mut cases = vec![(
        format!("random, batch {batch}"),
        random_inputs(spec, batch, seed),
    )];
    if spec.dynamic_batch {
        let b = batch + 2;
        cases.push((
            format!("random, batch {b}"),
            random_inputs(spec, b, seed + 1),
        ));
    }
    if let Some(k) = keyframe.filter(|_| takes_keyframe(spec)) {
        let [_, _, h, w] = spec.inputs[0].1;
        let feed = |name: &str, channels: usize, values: Vec<f32>| Feed {
            name: name.into(),
            shape: vec![1, channels, h, w],
            values,
        };
        let feeds = if spec.inputs[0].0 == "rgbd" {
            vec![feed("rgbd", 4, [k.rgb, k.depth].concat())]
        } else {
            vec![feed("rgb", 3, k.rgb), feed("depth", 1, k.depth)]
        };
        cases.push((k.label, feeds));
    }
    cases
}

/// One output of one verification case.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseOutput {
    /// The case: `random, batch 1`, a keyframe, ...
    pub case: String,
    /// The output's name.
    pub output: String,
    /// burn's smallest and largest value.
    pub burn_range: (f32, f32),
    /// Largest |ONNX Runtime − burn| (NaN where either is NaN).
    pub max_abs_diff: f32,
}

/// Runs the ONNX file `onnx` (ONNX checker with full_check, then ONNX Runtime) on every case and
/// compares each output with burn's: the same number of outputs, the same shapes, values within
/// [`TOLERANCE`]. Returns the comparison of every output, or the first mismatch as an error.
pub fn verify_file(
    onnx: &Path,
    model: &Exportable,
    cases: &[(String, Vec<Feed>)],
    device: &Device,
) -> Result<Vec<CaseOutput>, ExportError> {
    let mut found = Vec::new();
    for (case, feeds) in cases {
        let ran = crate::verify::run(onnx, feeds)?;
        let expected = model.outputs(feeds, device)?;
        let batch = feeds.first().map_or(0, |f| f.shape[0]);
        found.extend(compare(onnx, case, batch, &ran.outputs, &expected)?);
    }
    Ok(found)
}

/// The comparison of one case: ONNX Runtime's outputs `ran` (name, shape, values) against
/// burn's `expected`, output by output. The same number of outputs, each of batch `batch` and
/// of burn's size, or a [`ExportError::Mismatch`] naming the file and the case.
fn compare(
    onnx: &Path,
    case: &str,
    batch: usize,
    ran: &[(String, Vec<usize>, Vec<f32>)],
    expected: &[Vec<f32>],
) -> Result<Vec<CaseOutput>, ExportError> {
    if ran.len() != expected.len() {
        return Err(ExportError::Mismatch(format!(
            "{}: {case}: ONNX Runtime gave {} outputs, burn {}",
            onnx.display(),
            ran.len(),
            expected.len()
        )));
    }
    let mut found = Vec::new();
    for ((name, shape, got), want) in ran.iter().zip(expected) {
        if shape.first() != Some(&batch)
            || shape.iter().product::<usize>() != want.len()
            || got.len() != want.len()
        {
            return Err(ExportError::Mismatch(format!(
                "{}: {case}: `{name}` has shape {shape:?}; expected batch {batch} and {} values",
                onnx.display(),
                want.len()
            )));
        }
        let diff = max_abs_diff(got, want);
        let burn_range = want
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        found.push(CaseOutput {
            case: case.to_string(),
            output: name.clone(),
            burn_range,
            max_abs_diff: diff,
        });
    }
    Ok(found)
}

/// The largest difference over `outputs` (NaN if any is NaN), and whether it is within
/// [`TOLERANCE`].
pub fn worst(outputs: &[CaseOutput]) -> (f32, bool) {
    let worst = outputs
        .iter()
        .fold(0f32, |w, o| crate::verify::nan_max(w, o.max_abs_diff));
    (worst, !worst.is_nan() && worst <= TOLERANCE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_output_or_a_wrong_shape_is_a_mismatch_not_a_shorter_comparison() {
        let onnx = Path::new("model.onnx");
        let want = vec![vec![0.5f32; 6]];
        let ran = |shape: Vec<usize>, n: usize| vec![("cot".to_string(), shape, vec![0.25f32; n])];
        let same = compare(onnx, "random", 1, &ran(vec![1, 1, 2, 3], 6), &want).unwrap();
        assert_eq!(same.len(), 1);
        assert_eq!(
            (same[0].max_abs_diff, same[0].burn_range),
            (0.25, (0.5, 0.5))
        );
        let none = compare(onnx, "random", 1, &[], &want)
            .unwrap_err()
            .to_string();
        assert!(
            none.contains("model.onnx: random: ONNX Runtime gave 0 outputs, burn 1"),
            "{none}"
        );
        let extra = [ran(vec![1, 1, 2, 3], 6), ran(vec![1, 1, 2, 3], 6)].concat();
        assert!(compare(onnx, "random", 1, &extra, &want).is_err());
        // Fewer values than burn's (a zip would compare the first 4 and pass).
        let short = compare(onnx, "random", 1, &ran(vec![1, 1, 2, 2], 4), &want)
            .unwrap_err()
            .to_string();
        assert!(
            short.contains("`cot` has shape [1, 1, 2, 2]; expected batch 1 and 6 values"),
            "{short}"
        );
        let batch = compare(onnx, "random", 2, &ran(vec![1, 1, 2, 3], 6), &want).unwrap_err();
        assert!(batch.to_string().contains("expected batch 2"), "{batch}");
    }
}
