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

/// The state dict at `path` with its keys renamed by the `(pattern, replacement)` pairs.
fn store<F: AsRef<str>, T: AsRef<str>>(path: &Path, renames: &[(F, T)]) -> PytorchStore {
    renames.iter().fold(
        PytorchStore::from_file(path)
            .map_indices_contiguous(false)
            .allow_partial(true),
        |s, (from, to)| s.with_key_remapping(from, to.as_ref()),
    )
}

fn apply<M: ModuleSnapshot>(
    module: &mut M,
    store: PytorchStore,
    path: &Path,
    ignored: &[&str],
) -> Result<(), ModelError> {
    apply_keeping(module, store, path, ignored, &[])
}

/// [`apply`], leaving the model's own tensors under `kept` where the file has none.
fn apply_keeping<M: ModuleSnapshot>(
    module: &mut M,
    mut store: PytorchStore,
    path: &Path,
    ignored: &[&str],
    kept: &[&str],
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
    let missing: Vec<&str> = result
        .missing
        .iter()
        .map(|(p, _)| p.as_str())
        .filter(|p| !kept.iter().any(|k| p.starts_with(k)))
        .collect();
    if !missing.is_empty() {
        return Err(weights(format!(
            "{} tensors of the model are missing from the file, e.g. {}",
            missing.len(),
            missing[..missing.len().min(4)].join(", ")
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
    let store = store(path, &official_asymformer_renames());
    apply(&mut model, store, path, &[])?;
    Ok(model)
}

/// Renames of the official DFormer encoder-decoder's state-dict keys (VCIP-RGBD/DFormer,
/// `models/builder.py` `EncoderDecoder` with the `ham` decoder) to [`crate::dformer::DFormer`]'s.
fn official_dformer_renames() -> Vec<(String, String)> {
    let mut renames = Vec::new();
    for (branch, ours) in [("", ""), ("_e", "_e")] {
        let p = format!("^backbone\\.downsample_layers{branch}\\.");
        for (index, field) in [("0", "conv1"), ("1", "bn1"), ("3", "conv2"), ("4", "bn2")] {
            renames.push((
                format!("{p}0\\.{index}\\."),
                format!("encoder.stem{ours}.{field}."),
            ));
        }
        for k in 1..=3 {
            for (index, field) in [("0", "norm"), ("1", "conv")] {
                renames.push((
                    format!("{p}{k}\\.{index}\\."),
                    format!("encoder.downsample{ours}.{}.{field}.", k - 1),
                ));
            }
        }
    }
    renames.push(("^backbone\\.stages\\.".into(), "encoder.stages.".into()));
    renames.push(("^decode_head\\.".into(), "decoder.".into()));
    renames
}

/// Loads a state dict of the official DFormer encoder-decoder with the Hamburger head
/// (`torch.save(model.state_dict(), path)`, num_classes = 1) into `model` (built with
/// [`DFormerConfig::large`] for the authors' DFormer-Large). The head's NMF bases, which the
/// official head does not store, are read when the file has them
/// (`decode_head.hamburger.bases`) and kept as drawn otherwise.
///
/// [`DFormerConfig::large`]: crate::dformer::DFormerConfig::large
pub fn load_official_dformer(
    mut model: crate::dformer::DFormer,
    path: &Path,
) -> Result<crate::dformer::DFormer, ModelError> {
    let store = store(path, &official_dformer_renames());
    apply_keeping(&mut model, store, path, &[], &["decoder.hamburger.bases"])?;
    Ok(model)
}

/// Renames of the official CMX encoder-decoder's state-dict keys
/// (huaaaliu/RGBX_Semantic_Segmentation, `models/builder.py` `EncoderDecoder` with a
/// `dual_segformer` backbone and the MLP decoder) to [`crate::cmx::Cmx`]'s.
fn official_cmx_renames() -> Vec<(String, String)> {
    let mut renames = Vec::new();
    for k in 1..=4 {
        let i = k - 1;
        for (prefix, ours) in [("", "rgb"), ("extra_", "x")] {
            let p = format!("^backbone\\.{prefix}");
            renames.push((
                format!("{p}patch_embed{k}\\."),
                format!("{ours}.{i}.patch_embed."),
            ));
            renames.push((
                format!("{p}block{k}\\.(\\d+)\\.mlp\\.dwconv\\.dwconv\\."),
                format!("{ours}.{i}.blocks.$1.mlp.dwconv."),
            ));
            renames.push((
                format!("{p}block{k}\\.(\\d+)\\.(norm1|attn|norm2|mlp\\.fc1|mlp\\.fc2)\\."),
                format!("{ours}.{i}.blocks.$1.$2."),
            ));
            renames.push((format!("{p}norm{k}\\."), format!("{ours}.{i}.norm.")));
        }
        renames.push((
            format!("^decode_head\\.linear_c{k}\\.proj\\."),
            format!("decoder.linear.{i}."),
        ));
    }
    for (from, to) in [
        ("channel_weights\\.mlp\\.0", "channel1"),
        ("channel_weights\\.mlp\\.2", "channel2"),
        ("spatial_weights\\.mlp\\.0", "spatial1"),
        ("spatial_weights\\.mlp\\.2", "spatial2"),
    ] {
        renames.push((
            format!("^backbone\\.FRMs\\.(\\d)\\.{from}\\."),
            format!("frm.$1.{to}."),
        ));
    }
    for (from, to) in [
        ("cross\\.channel_proj1", "rgb.channel_proj"),
        ("cross\\.channel_proj2", "x.channel_proj"),
        ("cross\\.cross_attn\\.kv1", "rgb.kv"),
        ("cross\\.cross_attn\\.kv2", "x.kv"),
        ("cross\\.end_proj1", "rgb.end_proj"),
        ("cross\\.end_proj2", "x.end_proj"),
        ("cross\\.norm1", "rgb.norm"),
        ("cross\\.norm2", "x.norm"),
        ("channel_emb\\.residual", "residual"),
        ("channel_emb\\.channel_embed\\.0", "embed_in"),
        ("channel_emb\\.channel_embed\\.1", "embed_dw"),
        ("channel_emb\\.channel_embed\\.3", "embed_out"),
        ("channel_emb\\.channel_embed\\.4", "embed_bn"),
        ("channel_emb\\.norm", "norm"),
    ] {
        renames.push((
            format!("^backbone\\.FFMs\\.(\\d)\\.{from}\\."),
            format!("ffm.$1.{to}."),
        ));
    }
    renames.push((
        "^decode_head\\.linear_fuse\\.0\\.".into(),
        "decoder.linear_fuse.".into(),
    ));
    renames.push((
        "^decode_head\\.linear_fuse\\.1\\.".into(),
        "decoder.fuse_bn.".into(),
    ));
    renames.push((
        "^decode_head\\.linear_pred\\.".into(),
        "decoder.linear_pred.".into(),
    ));
    renames
}

/// Loads a state dict of the official CMX encoder-decoder (`torch.save(model.state_dict(),
/// path)`, num_classes = 1) into `model` (built with [`CmxConfig::b2`] for the default MiT-B2
/// branches).
///
/// [`CmxConfig::b2`]: crate::cmx::CmxConfig::b2
pub fn load_official_cmx(
    mut model: crate::cmx::Cmx,
    path: &Path,
) -> Result<crate::cmx::Cmx, ModelError> {
    apply(&mut model, store(path, &official_cmx_renames()), path, &[])?;
    Ok(model)
}
