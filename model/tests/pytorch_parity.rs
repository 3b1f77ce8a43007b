//! Numeric parity with the PyTorch references of `scripts/reference/pytorch_models.py`
//! (segmentation_models_pytorch `Unet`, torchvision ResNet), run through the Python environment
//! `scripts/setup-python.sh` makes.

use burn::tensor::{Device, Tensor, TensorData};
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::encoders::resnet::ResNetDepth;
use cotnav_model::weights::{
    load_smp_unet, load_torchvision_into_autoencoder, load_torchvision_resnet,
};
use cotnav_model::UNetResNetConfig;
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> PathBuf {
    if let Ok(python) = std::env::var("COTNAV_PYTHON") {
        return PathBuf::from(python);
    }
    let venv = std::env::var("COTNAV_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(std::env::var("HOME").expect("HOME is set")).join(".cache/cotnav-venv")
        });
    venv.join("bin/python")
}

/// Runs the reference script with `args` and returns its stdout.
fn reference(args: &[&str]) -> String {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/pytorch_models.py");
    let output = Command::new(python())
        .arg(script)
        .args(args)
        .output()
        .expect("the reference Python runs: run scripts/setup-python.sh or set COTNAV_PYTHON");
    assert!(
        output.status.success(),
        "reference script failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn npy(path: &Path, device: &Device) -> Tensor<4> {
    let bytes = std::fs::read(path).unwrap();
    let file = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape: Vec<usize> = file.shape().iter().map(|&d| d as usize).collect();
    let data: Vec<f32> = file.into_vec().unwrap();
    Tensor::from_data(TensorData::new(data, shape), device)
}

fn max_abs_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
    assert_eq!(a.dims(), b.dims());
    (a - b).abs().max().into_scalar::<f32>()
}

fn smp_parity(encoder: &str, depth: ResNetDepth) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    reference(&["smp-unet", "--encoder", encoder, "--out", out]);
    let device = Device::default();
    let model = load_smp_unet(
        UNetResNetConfig::new(depth).init(&device),
        &dir.path().join("state_dict.pt"),
    )
    .unwrap();
    let input = npy(&dir.path().join("input.npy"), &device);
    let expected = npy(&dir.path().join("output.npy"), &device);
    let diff = max_abs_diff(model.logits(input.clone()), expected.clone());
    eprintln!("{encoder}: max |burn - PyTorch| = {diff:e}");
    assert!(diff <= 1e-4, "{encoder}: max abs diff {diff}");
    let rgb = input.clone().narrow(1, 0, 3);
    let depth_channel = input.narrow(1, 3, 1);
    let cot = model.forward(rgb, depth_channel);
    assert!(max_abs_diff(cot, burn::tensor::activation::relu(expected)) <= 1e-4);
}

#[test]
fn smp_unet_resnet18_matches_pytorch() {
    smp_parity("resnet18", ResNetDepth::R18);
}

#[test]
fn smp_unet_resnet50_matches_pytorch() {
    smp_parity("resnet50", ResNetDepth::R50);
}

#[test]
fn a_torchvision_resnet18_loads_into_an_rgbd_encoder_as_smp_widens_it() {
    let dir = tempfile::tempdir().unwrap();
    reference(&[
        "torchvision-resnet",
        "--arch",
        "resnet18",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let device = Device::default();
    let encoder = load_torchvision_resnet(
        ResNetDepth::R18,
        4,
        &dir.path().join("state_dict.pt"),
        &device,
    )
    .unwrap();
    let input = npy(&dir.path().join("input.npy"), &device);
    let expected = npy(&dir.path().join("features.npy"), &device);
    let features = encoder.forward(input.clone()).pop().unwrap();
    let diff = max_abs_diff(features, expected.clone());
    eprintln!("torchvision resnet18: max |burn - PyTorch| = {diff:e}");
    assert!(diff <= 1e-4, "max abs diff {diff}");
    let autoencoder = load_torchvision_into_autoencoder(
        NestedAutoencoderConfig::paper().init(&device),
        &dir.path().join("state_dict.pt"),
        &device,
    )
    .unwrap();
    let diff = max_abs_diff(autoencoder.encoder.forward(input).pop().unwrap(), expected);
    assert!(diff <= 1e-4, "autoencoder encoder: max abs diff {diff}");
}

#[test]
fn parameter_counts_equal_the_pytorch_references() {
    let counts: serde_json::Value = serde_json::from_str(reference(&["count"]).trim()).unwrap();
    let device = Device::default();
    for (name, depth) in [
        ("resnet18", ResNetDepth::R18),
        ("resnet34", ResNetDepth::R34),
        ("resnet50", ResNetDepth::R50),
    ] {
        let ours =
            cotnav_model::params::learnable_parameters(&UNetResNetConfig::new(depth).init(&device));
        let theirs = counts[format!("smp_unet_{name}")].as_u64().unwrap() as usize;
        assert_eq!(ours, theirs, "{name}");
    }
    for (name, config) in [
        ("tiny", NestedAutoencoderConfig::tiny()),
        ("paper", NestedAutoencoderConfig::paper()),
    ] {
        let ours = cotnav_model::params::learnable_parameters(&config.init(&device));
        assert_eq!(
            ours as u64,
            counts[format!("autoencoder_{name}")].as_u64().unwrap(),
            "autoencoder {name}"
        );
    }
}

#[test]
fn a_wrong_state_dict_names_what_does_not_fit() {
    let dir = tempfile::tempdir().unwrap();
    reference(&[
        "torchvision-resnet",
        "--arch",
        "resnet18",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let device = Device::default();
    let path = dir.path().join("state_dict.pt");
    let err = load_smp_unet(UNetResNetConfig::tiny().init(&device), &path)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("state_dict.pt: ")
            && err.contains(
                " tensors of the model are missing from the file, e.g. decoder.blocks.0."
            ),
        "{err}"
    );
}

/// Parity with the official AsymFormer B0_T, whose code cannot ship with cotnav: run
/// `scripts/reference/official_asymformer.py --src CHECKOUT --out DIR` with a checkout of
/// Fourier7754/AsymFormer, then `COTNAV_ASYMFORMER_REFERENCE=DIR cargo test --release -p
/// cotnav-model -- --ignored official_asymformer`.
#[test]
#[ignore = "needs a reference made from the official AsymFormer checkout (see the doc comment)"]
fn official_asymformer_b0_t_matches_pytorch() {
    let dir = PathBuf::from(
        std::env::var("COTNAV_ASYMFORMER_REFERENCE")
            .expect("COTNAV_ASYMFORMER_REFERENCE names the reference folder"),
    );
    let device = Device::default();
    let model = cotnav_model::weights::load_official_asymformer(
        cotnav_model::asymformer::AsymFormerConfig::b0_t().init(&device),
        &dir.join("state_dict.pt"),
    )
    .unwrap();
    let (rgb, depth) = (
        npy(&dir.join("rgb.npy"), &device),
        npy(&dir.join("depth.npy"), &device),
    );
    let diff = max_abs_diff(
        model.logits(rgb, depth),
        npy(&dir.join("output.npy"), &device),
    );
    eprintln!("AsymFormer B0_T: max |burn - PyTorch| = {diff:e}");
    assert!(diff <= 1e-4, "max abs diff {diff}");
}
