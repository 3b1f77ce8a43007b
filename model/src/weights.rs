//! Weight import from PyTorch (burn-store's PyTorch reader): segmentation_models_pytorch `Unet`
//! state dicts by name, and torchvision ImageNet ResNet state dicts into an encoder, with the
//! first convolution widened from 3 to `in_channels` inputs the way segmentation_models_pytorch
//! does it (input channel i takes RGB channel i mod 3, all scaled by 3 / in_channels).

use crate::autoencoder::NestedAutoencoder;
use crate::encoders::resnet::{ResNetDepth, ResNetEncoder, ResNetEncoderConfig};
use crate::error::ModelError;
use crate::unet_resnet::UNetResNet;
use burn::module::Param;
use burn::store::{ModuleSnapshot, PytorchStore};
use burn::tensor::{Device, Tensor};
use std::path::Path;

/// Renames of segmentation_models_pytorch's `nn.Sequential` indices to cotnav's field names.
const SMP_RENAMES: [(&str, &str); 5] = [
    (r"\.downsample\.0\.", ".downsample.conv."),
    (r"\.downsample\.1\.", ".downsample.bn."),
    (r"(blocks\.\d+\.conv[12])\.0\.", "$1.conv."),
    (r"(blocks\.\d+\.conv[12])\.1\.", "$1.bn."),
    (r"^segmentation_head\.0\.", "segmentation_head.conv."),
];

fn store(path: &Path, renames: &[(&str, &str)]) -> PytorchStore {
    renames.iter().fold(
        PytorchStore::from_file(path)
            .map_indices_contiguous(false)
            .allow_partial(true),
        |s, (from, to)| s.with_key_remapping(*from, *to),
    )
}

fn apply<M: ModuleSnapshot>(
    module: &mut M,
    mut store: PytorchStore,
    path: &Path,
    ignored: &[&str],
) -> Result<(), ModelError> {
    let weights = |message: String| ModelError::Weights {
        path: path.to_path_buf(),
        message,
    };
    let result = module
        .load_from(&mut store)
        .map_err(|e| weights(format!("expected a PyTorch state dict: {e}")))?;
    if !result.errors.is_empty() {
        return Err(weights(format!(
            "tensors that do not fit: {:?}",
            result.errors
        )));
    }
    if !result.missing.is_empty() {
        let names: Vec<&str> = result
            .missing
            .iter()
            .take(4)
            .map(|(p, _)| p.as_str())
            .collect();
        return Err(weights(format!(
            "{} tensors of the model are missing from the file, e.g. {}",
            result.missing.len(),
            names.join(", ")
        )));
    }
    let unused: Vec<&String> = result
        .unused
        .iter()
        .filter(|u| {
            !u.ends_with("num_batches_tracked") && !ignored.iter().any(|i| u.starts_with(i))
        })
        .collect();
    if !unused.is_empty() {
        return Err(weights(format!(
            "tensors the model does not have: {unused:?}"
        )));
    }
    Ok(())
}

/// Loads a segmentation_models_pytorch `Unet(resnet*, in_channels, classes=1)` state dict
/// (`torch.save(model.state_dict(), path)`) into `model`; every tensor must match by name and shape.
pub fn load_smp_unet(mut model: UNetResNet, path: &Path) -> Result<UNetResNet, ModelError> {
    apply(&mut model, store(path, &SMP_RENAMES), path, &[])?;
    Ok(model)
}

/// A ResNet encoder of `depth` on `in_channels` inputs from a torchvision ImageNet state dict
/// (`torchvision.models.resnet*().state_dict()`, 3-channel `conv1`; the classifier `fc` is
/// ignored), widening `conv1` as segmentation_models_pytorch does.
pub fn load_torchvision_resnet(
    depth: ResNetDepth,
    in_channels: usize,
    path: &Path,
    device: &Device,
) -> Result<ResNetEncoder, ModelError> {
    let mut encoder = ResNetEncoderConfig::new(depth)
        .with_in_channels(3)
        .init(device);
    apply(&mut encoder, store(path, &SMP_RENAMES[..2]), path, &["fc."])?;
    if in_channels != 3 {
        let rgb: Tensor<4> = encoder.conv1.weight.val();
        let channels: Vec<Tensor<4>> = (0..in_channels)
            .map(|i| rgb.clone().narrow(1, i % 3, 1))
            .collect();
        let widened = Tensor::cat(channels, 1) * (3.0 / in_channels as f64);
        encoder.conv1.weight = Param::from_tensor(widened);
    }
    Ok(encoder)
}

/// The nested autoencoder with its ResNet-18 encoder from a torchvision ImageNet state dict.
pub fn load_torchvision_into_autoencoder(
    mut model: NestedAutoencoder,
    path: &Path,
    device: &Device,
) -> Result<NestedAutoencoder, ModelError> {
    let in_channels = model.encoder.conv1.weight.dims()[1];
    model.encoder = load_torchvision_resnet(ResNetDepth::R18, in_channels, path, device)?;
    Ok(model)
}

/// Renames of the official AsymFormer implementation's state-dict keys (Fourier7754/AsymFormer,
/// `B0_T`) to cotnav's [`crate::asymformer::AsymFormer`] fields.
fn official_asymformer_renames() -> Vec<(String, String)> {
    let mut renames = Vec::new();
    for k in 1..=4 {
        let i = k - 1;
        let p = format!("^down_sample_{k}\\.");
        renames.push((format!("{p}rgb_layer\\."), format!("rgb.{i}.blocks.")));
        renames.push((
            format!("{p}depth_layer\\.(\\d+)\\.mlp\\.dwconv\\.dwconv\\."),
            format!("depth.{i}.blocks.$1.mlp.dwconv."),
        ));
        renames.push((format!("{p}depth_layer\\."), format!("depth.{i}.blocks.")));
        renames.push((
            format!("{p}depth_stem\\."),
            format!("depth.{i}.patch_embed."),
        ));
        renames.push((format!("{p}depth_norm\\."), format!("depth.{i}.norm.")));
        let (first, second) = if k == 1 {
            ("downsample.conv.", "downsample.norm_after.norm.")
        } else {
            ("downsample.norm_before.norm.", "downsample.conv.")
        };
        renames.push((format!("{p}rgb_stem\\.0\\."), format!("rgb.{i}.{first}")));
        renames.push((format!("{p}rgb_stem\\.1\\."), format!("rgb.{i}.{second}")));
        if k >= 2 {
            let j = k - 2;
            let scc = format!("{p}SCC\\.");
            for (from, to) in [
                ("fus_atten\\.fc_spatial\\.0\\.", "spatial1."),
                ("fus_atten\\.fc_spatial\\.2\\.", "spatial2."),
                ("fus_atten\\.fc_channel\\.0\\.", "channel1."),
                ("fus_atten\\.fc_channel\\.2\\.", "channel2."),
                ("conv_bn\\.0\\.", "conv."),
                ("conv_bn\\.1\\.", "bn."),
            ] {
                renames.push((format!("{scc}{from}"), format!("lafs.{j}.{to}")));
            }
            renames.push((format!("{scc}cross_atten\\."), format!("cma.{j}.")));
        }
        renames.push((
            format!("^Decoder\\.linear_c{k}\\.proj\\."),
            format!("decoder.linear.{i}."),
        ));
    }
    renames.push((
        "^Decoder\\.linear_fuse\\.0\\.".into(),
        "decoder.linear_fuse.".into(),
    ));
    renames.push((
        "^Decoder\\.linear_fuse\\.1\\.".into(),
        "decoder.fuse_bn.".into(),
    ));
    renames.push((
        "^Decoder\\.linear_pred\\.".into(),
        "decoder.linear_pred.".into(),
    ));
    renames
}

/// Loads a state dict of the official AsymFormer `B0_T(num_classes=1)`
/// (`torch.save(model.state_dict(), path)`) into `model` (built with [`AsymFormerConfig::b0_t`]).
///
/// [`AsymFormerConfig::b0_t`]: crate::asymformer::AsymFormerConfig::b0_t
pub fn load_official_asymformer(
    mut model: crate::asymformer::AsymFormer,
    path: &Path,
) -> Result<crate::asymformer::AsymFormer, ModelError> {
    let renames = official_asymformer_renames();
    let store = renames.iter().fold(
        PytorchStore::from_file(path)
            .map_indices_contiguous(false)
            .allow_partial(true),
        |s, (from, to)| s.with_key_remapping(from, to.clone()),
    );
    apply(&mut model, store, path, &[])?;
    Ok(model)
}
