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

/// cotnav-model's folder, from the `CARGO_MANIFEST_DIR` that cargo sets when it runs the tests
/// (the build's own value otherwise), so a binary from a cache built in another checkout reads
/// this checkout's files.
fn manifest_dir() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR").map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
}

/// Runs the reference script with `args` and returns its stdout.
fn reference(args: &[&str]) -> String {
    let script = manifest_dir().join("../scripts/reference/pytorch_models.py");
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

/// The committed fixtures of the official DFormer and CMX (`model/tests/fixtures/<arch>-micro`),
/// made with `scripts/reference/official_dformer_cmx.py --arch <arch> --src CHECKOUT --out
/// model/tests/fixtures/<arch>-micro` from the official classes at micro sizes (dims 8/16/24/32;
/// the official code cannot ship with cotnav, so its output is kept instead), with cotnav's
/// config of the same network in `config.json`.
fn fixture(arch: &str) -> PathBuf {
    manifest_dir().join(format!("tests/fixtures/{arch}-micro"))
}

fn dformer_micro() -> cotnav_model::dformer::DFormerConfig {
    burn::config::Config::load(fixture("dformer").join("config.json")).unwrap()
}

/// Max abs difference of `logits` on the reference's inputs from its output, which must not be
/// near zero.
fn reference_diff(dir: &Path, logits: impl Fn(Tensor<4>, Tensor<4>) -> Tensor<4>) -> f32 {
    let device = Device::default();
    let (rgb, depth) = (
        npy(&dir.join("rgb.npy"), &device),
        npy(&dir.join("depth.npy"), &device),
    );
    let expected = npy(&dir.join("output.npy"), &device);
    let spread = expected.clone().abs().max().into_scalar::<f32>();
    assert!(
        spread > 0.5,
        "a reference of near-zero outputs tests nothing"
    );
    max_abs_diff(logits(rgb, depth), expected)
}

#[test]
fn dformer_matches_the_official_code() {
    let dir = fixture("dformer");
    let model = cotnav_model::weights::load_official_dformer(
        dformer_micro().init(&Device::default()),
        &dir.join("state_dict.pt"),
    )
    .unwrap();
    let diff = reference_diff(&dir, |r, d| model.logits(r, d));
    eprintln!("DFormer micro: max |burn - official| = {diff:e}");
    assert!(diff <= 1e-4, "max abs diff {diff}");
}

#[test]
fn cmx_matches_the_official_code() {
    let dir = fixture("cmx");
    let config: cotnav_model::cmx::CmxConfig =
        burn::config::Config::load(dir.join("config.json")).unwrap();
    let model = cotnav_model::weights::load_official_cmx(
        config.init(&Device::default()),
        &dir.join("state_dict.pt"),
    )
    .unwrap();
    let diff = reference_diff(&dir, |r, d| model.logits(r, d));
    eprintln!("CMX micro: max |burn - official| = {diff:e}");
    assert!(diff <= 1e-4, "max abs diff {diff}");
}

#[test]
fn a_dformer_file_without_nmf_bases_keeps_the_drawn_ones_and_other_gaps_are_named() {
    let device = Device::default();
    let dir = tempfile::tempdir().unwrap();
    let script = r#"
import sys, torch
s = torch.load(sys.argv[1])
del s["decode_head.hamburger.bases"]
torch.save(s, sys.argv[2])
del s["decode_head.conv_seg.weight"]
torch.save(s, sys.argv[3])
"#;
    let (without_bases, without_head) = (dir.path().join("a.pt"), dir.path().join("b.pt"));
    let status = Command::new(python())
        .args(["-c", script])
        .arg(fixture("dformer").join("state_dict.pt"))
        .args([&without_bases, &without_head])
        .status()
        .unwrap();
    assert!(status.success());
    let fresh = dformer_micro().init(&device);
    let drawn = fresh.decoder.hamburger.bases.val();
    let loaded = cotnav_model::weights::load_official_dformer(fresh, &without_bases).unwrap();
    let kept = (loaded.decoder.hamburger.bases.val() - drawn)
        .abs()
        .max()
        .into_scalar::<f32>();
    assert_eq!(kept, 0.0);
    let err =
        cotnav_model::weights::load_official_dformer(dformer_micro().init(&device), &without_head)
            .unwrap_err()
            .to_string();
    assert!(
        err.contains("b.pt: ") && err.contains("decoder.conv_seg.weight"),
        "{err}"
    );
}

/// Parity of the paper sizes (DFormer-Large, CMX-B2), whose state dicts are too large to commit:
/// run `scripts/reference/official_dformer_cmx.py --arch <arch> --size paper --src CHECKOUT
/// --out DIR`, then `COTNAV_DFORMER_REFERENCE=DIR` (or `COTNAV_CMX_REFERENCE=DIR`) `cargo test
/// --release -p cotnav-model -- --ignored paper_size`.
#[test]
#[ignore = "needs a reference made from an official checkout (see the doc comment)"]
fn paper_size_dformer_and_cmx_match_the_official_code() {
    let device = Device::default();
    let references: Vec<(&str, PathBuf)> = [
        ("COTNAV_DFORMER_REFERENCE", "dformer"),
        ("COTNAV_CMX_REFERENCE", "cmx"),
    ]
    .into_iter()
    .filter_map(|(var, arch)| std::env::var(var).ok().map(|d| (arch, PathBuf::from(d))))
    .collect();
    assert!(
        !references.is_empty(),
        "set COTNAV_DFORMER_REFERENCE and/or COTNAV_CMX_REFERENCE (see the doc comment)"
    );
    for (arch, dir) in references {
        let path = dir.join("state_dict.pt");
        let diff = if arch == "dformer" {
            let config = cotnav_model::dformer::DFormerConfig::large();
            let model =
                cotnav_model::weights::load_official_dformer(config.init(&device), &path).unwrap();
            reference_diff(&dir, |r, d| model.logits(r, d))
        } else {
            let config = cotnav_model::cmx::CmxConfig::b2();
            let model =
                cotnav_model::weights::load_official_cmx(config.init(&device), &path).unwrap();
            reference_diff(&dir, |r, d| model.logits(r, d))
        };
        eprintln!("{arch} paper: max |burn - official| = {diff:e}");
        assert!(diff <= 1e-4, "{arch}: max abs diff {diff}");
    }
}
