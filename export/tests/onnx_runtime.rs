//! Every cotnav network exported to ONNX, checked by the ONNX checker (full_check) and run in
//! ONNX Runtime against burn's own forward pass.

use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};
use cotnav_export::verify::{max_abs_diff, run, Feed};
use cotnav_export::{export, tensorrt, ExportSpec, OnnxModel};
use cotnav_model::asymformer::AsymFormerConfig;
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::cmx::CmxConfig;
use cotnav_model::dformer::DFormerConfig;
use cotnav_model::UNetResNetConfig;

type Forward<M> = dyn Fn(&M, Vec<Tensor<4>>) -> Vec<Tensor<4>>;

/// The network's logits and COT (at random initialisation the COT, a ReLU of the logits, can be
/// zero everywhere; the logits are what the comparison can see).
fn cot_forward<M, F: Fn(&M, Tensor<4>, Tensor<4>) -> Tensor<4>>(
    logits: F,
) -> impl Fn(&M, Vec<Tensor<4>>) -> Vec<Tensor<4>> {
    move |m, mut x| {
        let depth = x.pop().expect("depth");
        let rgb = x.pop().expect("rgb");
        let logits = logits(m, rgb, depth);
        vec![logits.clone(), burn::tensor::activation::relu(logits)]
    }
}

fn rgbd_spec(b: usize, h: usize, w: usize, dynamic_batch: bool) -> ExportSpec {
    ExportSpec {
        inputs: vec![("rgb".into(), [b, 3, h, w]), ("depth".into(), [b, 1, h, w])],
        outputs: vec!["logits".into(), "cot".into()],
        dynamic_batch,
        metadata: vec![("cotnav_test".into(), "1".into())],
    }
}

/// Exports, writes, runs in ONNX Runtime at batch `batch` and returns the max abs difference
/// from burn's output.
fn runtime_diff<M: Module>(
    model: &M,
    exported: &OnnxModel,
    spec: &ExportSpec,
    batch: usize,
    forward: &Forward<M>,
) -> f32 {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.onnx");
    std::fs::write(&path, &exported.bytes).unwrap();
    let device = Device::default();
    let inputs: Vec<Tensor<4>> = spec
        .inputs
        .iter()
        .map(|(name, shape)| {
            let mut shape = *shape;
            shape[0] = batch;
            let dist = if name == "depth" {
                Distribution::Uniform(0.0, 1.0)
            } else {
                Distribution::Normal(0.0, 1.0)
            };
            Tensor::random(shape, dist, &device)
        })
        .collect();
    let feeds: Vec<Feed> = spec
        .inputs
        .iter()
        .zip(&inputs)
        .map(|((name, _), t)| Feed {
            name: name.clone(),
            shape: t.dims().to_vec(),
            values: t.to_data().try_to_vec().unwrap(),
        })
        .collect();
    let expected = forward(model, inputs);
    let ran = run(&path, &feeds).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ran.view.opset[0].version, 17);
    assert_eq!(ran.view.metadata["cotnav_test"], "1");
    assert_eq!(ran.outputs.len(), expected.len());
    let mut worst = 0f32;
    for ((name, shape, values), want) in ran.outputs.iter().zip(expected) {
        assert_eq!(shape, &want.dims().to_vec(), "{name}");
        let want: Vec<f32> = want.to_data().try_to_vec().unwrap();
        if name != "cot" {
            let (lo, hi) = want
                .iter()
                .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            assert!(hi - lo > 1e-3, "{name}: burn's output is flat ({lo}..{hi})");
        }
        worst = worst.max(max_abs_diff(values, &want));
    }
    worst
}

fn check<M: Module>(label: &str, model: &M, spec: &ExportSpec, forward: &Forward<M>) {
    let exported = export(model, spec, forward).unwrap_or_else(|e| panic!("{label}: {e}"));
    let outside = tensorrt::unsupported(&exported.op_types);
    assert!(
        outside.is_empty(),
        "{label}: not in TensorRT's list: {outside:?}"
    );
    let diff = runtime_diff(model, &exported, spec, spec.inputs[0].1[0], forward);
    println!(
        "{label}: {} bytes, ops {:?}, ONNX Runtime max abs diff {diff:.2e}",
        exported.bytes.len(),
        exported.op_types
    );
    assert!(diff <= 1e-4, "{label}: max abs diff {diff}");
}

#[test]
fn unet_tiny_and_r50_match_onnx_runtime() {
    let device = Device::default();
    let forward =
        cot_forward(|m: &cotnav_model::UNetResNet, r, d| m.logits(Tensor::cat(vec![r, d], 1)));
    check(
        "unet tiny",
        &UNetResNetConfig::tiny().init(&device),
        &rgbd_spec(2, 64, 96, false),
        &forward,
    );
    check(
        "unet R50",
        &UNetResNetConfig::paper().init(&device),
        &rgbd_spec(1, 64, 96, false),
        &forward,
    );
}

#[test]
fn asymformer_tiny_and_b0_t_match_onnx_runtime() {
    let device = Device::default();
    let forward = cot_forward(|m: &cotnav_model::asymformer::AsymFormer, r, d| m.logits(r, d));
    check(
        "asymformer tiny",
        &AsymFormerConfig::tiny().init(&device),
        &rgbd_spec(2, 64, 96, false),
        &forward,
    );
    check(
        "asymformer B0_T",
        &AsymFormerConfig::b0_t().init(&device),
        &rgbd_spec(1, 64, 96, false),
        &forward,
    );
}

/// DFormer's global attention pools to 7x7 from maps that 7 does not divide (8x12 at 64x96) and
/// that are smaller than 7 (2x3), which the export writes as two matrix products.
#[test]
fn dformer_tiny_and_large_match_onnx_runtime() {
    let device = Device::default();
    let forward = cot_forward(|m: &cotnav_model::dformer::DFormer, r, d| m.logits(r, d));
    check(
        "dformer tiny",
        &DFormerConfig::tiny().init(&device),
        &rgbd_spec(2, 64, 96, false),
        &forward,
    );
    check(
        "dformer large",
        &DFormerConfig::large().init(&device),
        &rgbd_spec(1, 64, 96, false),
        &forward,
    );
}

#[test]
fn cmx_tiny_and_b2_match_onnx_runtime() {
    let device = Device::default();
    let forward = cot_forward(|m: &cotnav_model::cmx::Cmx, r, d| m.logits(r, d));
    check(
        "cmx tiny",
        &CmxConfig::tiny().init(&device),
        &rgbd_spec(2, 64, 96, false),
        &forward,
    );
    check(
        "cmx B2",
        &CmxConfig::b2().init(&device),
        &rgbd_spec(1, 64, 96, false),
        &forward,
    );
}

/// The official implementations' micro fixture `model/tests/fixtures/<arch>-micro`: cotnav's
/// config of it and its weights (random, but with layer scales and norms far from burn's
/// initialisation, so every block's attention and MLP reach the output; see
/// model/tests/pytorch_parity.rs).
fn official_micro(arch: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or(env!("CARGO_MANIFEST_DIR").into(), std::path::PathBuf::from)
        .join(format!("../model/tests/fixtures/{arch}-micro"));
    (dir.join("config.json"), dir.join("state_dict.pt"))
}

#[test]
fn dformer_and_cmx_with_the_official_micro_weights_match_onnx_runtime() {
    use burn::config::Config;
    let device = Device::default();
    let (config, weights) = official_micro("dformer");
    let dformer = DFormerConfig::load(config).unwrap().init(&device);
    let dformer = cotnav_model::weights::load_official_dformer(dformer, &weights).unwrap();
    check(
        "dformer micro (official weights)",
        &dformer,
        &rgbd_spec(2, 64, 96, false),
        &cot_forward(|m: &cotnav_model::dformer::DFormer, r, d| m.logits(r, d)),
    );
    let (config, weights) = official_micro("cmx");
    let cmx = CmxConfig::load(config).unwrap().init(&device);
    let cmx = cotnav_model::weights::load_official_cmx(cmx, &weights).unwrap();
    check(
        "cmx micro (official weights)",
        &cmx,
        &rgbd_spec(2, 64, 96, false),
        &cot_forward(|m: &cotnav_model::cmx::Cmx, r, d| m.logits(r, d)),
    );
}

#[test]
fn autoencoder_matches_onnx_runtime() {
    let device = Device::default();
    let spec = ExportSpec {
        inputs: vec![("rgbd".into(), [2, 4, 64, 96])],
        outputs: vec!["reconstruction".into()],
        dynamic_batch: false,
        metadata: vec![("cotnav_test".into(), "1".into())],
    };
    let forward = |m: &cotnav_model::autoencoder::NestedAutoencoder, mut x: Vec<Tensor<4>>| {
        vec![m.forward(x.pop().expect("rgbd")).reconstruction]
    };
    check(
        "autoencoder tiny",
        &NestedAutoencoderConfig::tiny().init(&device),
        &spec,
        &forward,
    );
}

#[test]
fn a_dynamic_batch_runs_at_batch_one_and_three() {
    let device = Device::default();
    let unet = UNetResNetConfig::tiny().init(&device);
    let asym = AsymFormerConfig::tiny().init(&device);
    let unet_forward =
        cot_forward(|m: &cotnav_model::UNetResNet, r, d| m.logits(Tensor::cat(vec![r, d], 1)));
    let asym_forward = cot_forward(|m: &cotnav_model::asymformer::AsymFormer, r, d| m.logits(r, d));
    let spec = rgbd_spec(1, 64, 96, true);
    let unet_file = export(&unet, &spec, &unet_forward).unwrap();
    let asym_file = export(&asym, &spec, &asym_forward).unwrap();
    for batch in [1, 3] {
        let a = runtime_diff(&unet, &unet_file, &spec, batch, &unet_forward);
        let b = runtime_diff(&asym, &asym_file, &spec, batch, &asym_forward);
        println!("dynamic batch {batch}: unet {a:.2e}, asymformer {b:.2e}");
        assert!(a <= 1e-4 && b <= 1e-4, "batch {batch}: {a} {b}");
    }
}

#[test]
fn an_operation_without_lowering_is_named_with_its_position() {
    #[derive(Module, Debug)]
    struct CumulativeSum {
        scale: burn::module::Param<Tensor<1>>,
    }
    let device = Device::default();
    let model = CumulativeSum {
        scale: burn::module::Param::from_data([2.0f32], &device),
    };
    let spec = ExportSpec {
        inputs: vec![("x".into(), [1, 2, 3, 4])],
        outputs: vec!["y".into()],
        dynamic_batch: false,
        metadata: vec![],
    };
    let forward = |m: &CumulativeSum, mut x: Vec<Tensor<4>>| {
        let x = x.pop().unwrap() * m.scale.val().reshape([1, 1, 1, 1]);
        vec![x.cumsum(3)]
    };
    // Operations 0-2: the input, the reshape of the scale, the product.
    let error = export(&model, &spec, &forward).unwrap_err().to_string();
    assert_eq!(
        error,
        "operation 3 (NumericFloat CumSum, output [1, 2, 3, 4]) cannot be lowered to ONNX: no ONNX lowering for this operation"
    );
}

#[test]
fn a_network_of_two_modes_exports_one_output_per_mode_that_matches_burn() {
    use cotnav_export::networks::{verification_cases, verify_file, worst, Exportable};
    let device = Device::default();
    device.seed(4);
    let mut network = cotnav_model::Network::new(
        cotnav_model::ModelKind::UNetResNet,
        cotnav_model::ModelSize::Small,
        2,
        &device,
    )
    .unwrap();
    // A fresh network's logits vary by a few hundredths around its head's random bias, which
    // here lies below zero, so its COT (their ReLU) would be zero everywhere and compare
    // nothing: biases of 1.0 and 0.5 lift each mode's channel above it.
    let cotnav_model::Network::UNet(unet) = &mut network else {
        panic!("a U-Net was asked for");
    };
    unet.segmentation_head.conv.bias = Some(burn::module::Param::from_tensor(
        Tensor::<1>::from_floats([1.0, 0.5], &device),
    ));
    let model = Exportable::Network(Box::new(network), cotnav_model::InputLight::Recorded);
    let plan = small_plan(cotnav_data::mode::parse_modes("drive,crawl").unwrap());
    let spec = model.spec(&plan);
    assert_eq!(spec.outputs, ["cot_drive", "cot_crawl"]);
    let exported = model.export(&spec).unwrap();
    assert!(tensorrt::unsupported(&exported.op_types).is_empty());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("modes.onnx");
    std::fs::write(&path, &exported.bytes).unwrap();
    let found = verify_file(&path, &model, &verification_cases(&spec, 7, None), &device).unwrap();
    let names: Vec<&str> = found.iter().map(|o| o.output.as_str()).collect();
    assert_eq!(names, ["cot_drive", "cot_crawl"]);
    let (diff, within) = worst(&found);
    assert!(within, "max abs diff {diff}");
    let ran = run(&path, &random_feeds(&spec)).unwrap();
    assert_eq!(ran.view.metadata["modes"], r#"["drive","crawl"]"#);
    for (name, shape, values) in &ran.outputs {
        assert_eq!(shape, &[1, 1, 64, 96], "{name}");
        let positive = values.iter().filter(|&&v| v > 0.0).count();
        assert!(
            positive > 0,
            "{name}: a COT of zero everywhere compares nothing"
        );
        let (lo, hi) = values
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(
            hi - lo > 1e-3,
            "{name}: a constant COT ({lo}) compares only the bias"
        );
    }
    assert_ne!(
        ran.outputs[0].2, ran.outputs[1].2,
        "the modes' channels are one"
    );
}

#[test]
fn a_network_lighting_its_input_by_the_local_mean_exports_the_lighting_in_its_graph() {
    use cotnav_export::networks::Exportable;
    use cotnav_model::InputLight;
    let device = Device::default();
    device.seed(6);
    // The lighting and the network as one graph, compared on the logits (a fresh network's COT,
    // their ReLU, is zero everywhere).
    let lit = cot_forward(|m: &cotnav_model::UNetResNet, r, d| {
        m.logits(Tensor::cat(vec![InputLight::LocalMean.apply(r), d], 1))
    });
    let unet = UNetResNetConfig::tiny().init(&device);
    check(
        "unet tiny, local-mean light",
        &unet,
        &rgbd_spec(2, 64, 96, true),
        &lit,
    );
    let rgb = Tensor::<4>::random([1, 3, 64, 96], Distribution::Normal(0.0, 1.0), &device);
    let depth = Tensor::<4>::random([1, 1, 64, 96], Distribution::Uniform(0.0, 1.0), &device);
    let apart = (lit(&unet, vec![rgb.clone(), depth.clone()])[0].clone()
        - unet.logits(Tensor::cat(vec![rgb, depth], 1)))
    .abs()
    .max()
    .into_scalar::<f32>();
    // A fresh network's logits vary by about a hundredth over an image, and the lighting moves
    // them by a tenth of that (1.2e-3 at this seed, 0.8e-3 at others): what matters is that
    // the comparison above would see a graph without it, i.e. well above its tolerance.
    let tolerance = cotnav_export::networks::TOLERANCE;
    assert!(
        apart > 3.0 * tolerance,
        "lit and recorded logits differ by {apart}, the comparison's tolerance {tolerance}"
    );
    // `cotnav export` of a run trained with it: the lighting is in the graph and the metadata.
    let network = cotnav_model::Network::new(
        cotnav_model::ModelKind::UNetResNet,
        cotnav_model::ModelSize::Small,
        1,
        &device,
    )
    .unwrap();
    let plan = small_plan(Vec::new());
    let model = Exportable::Network(Box::new(network), InputLight::LocalMean);
    let spec = model.spec(&plan);
    let exported = model.export(&spec).unwrap();
    assert!(
        tensorrt::unsupported(&exported.op_types).is_empty(),
        "{:?}",
        exported.op_types
    );
    assert!(
        exported.op_types.iter().any(|op| op == "AveragePool"),
        "{:?}",
        exported.op_types
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lit.onnx");
    std::fs::write(&path, &exported.bytes).unwrap();
    let ran = run(&path, &random_feeds(&spec)).unwrap();
    assert!(ran.view.metadata["input_normalisation"].contains("local-mean"));
}

/// The export plan of a fresh `unet-resnet small` at 64x96, batch 1, with `modes`.
fn small_plan(modes: Vec<cotnav_data::mode::Mode>) -> cotnav_export::networks::ExportPlan {
    cotnav_export::networks::ExportPlan {
        name: "unet-resnet small".into(),
        weights: "fresh".into(),
        batch: 1,
        height: 64,
        width: 96,
        dynamic_batch: false,
        max_depth_m: 10.0,
        modes,
    }
}

/// One random feed per input of `spec`.
fn random_feeds(spec: &ExportSpec) -> Vec<Feed> {
    cotnav_export::networks::random_inputs(spec, 1, 3)
}
