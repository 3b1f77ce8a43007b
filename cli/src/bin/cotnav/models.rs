//! `cotnav models`: the networks cotnav builds, with their learnable parameter counts.

use anyhow::Result;
use burn::tensor::Device;
use cotnav_model::asymformer::AsymFormerConfig;
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::cmx::CmxConfig;
use cotnav_model::dformer::DFormerConfig;
use cotnav_model::encoders::resnet::ResNetDepth;
use cotnav_model::params::learnable_parameters;
use cotnav_model::{ModelKind, ModelSize, UNetResNetConfig};

/// Learnable parameters of a freshly initialised module.
fn count<M: burn::module::Module>(module: M) -> usize {
    learnable_parameters(&module)
}

/// Every model and config: (name, config, learnable parameters).
pub fn catalogue(device: &Device) -> Vec<(ModelKind, &'static str, usize)> {
    use ModelKind::{
        AsymFormer as Asym, Cmx, DFormer, NestedAutoencoder as Nested, UNetResNet as UNet,
    };
    use ModelSize::{Paper, Small, Tiny};
    let mut rows = Vec::new();
    for kind in ModelKind::ALL {
        for &size in kind.sizes() {
            if (kind, size) == (UNet, Paper) {
                // Not a `model.size`, but its torchvision weights import (`cotnav_model::weights`).
                let r34 = UNetResNetConfig::new(ResNetDepth::R34).init(device);
                rows.push((kind, "ResNet-34", count(r34)));
            }
            let (config, params) = match (kind, size) {
                (UNet, Small) => (
                    "small (ResNet-18, quarter width)",
                    count(UNetResNetConfig::small().init(device)),
                ),
                (UNet, Tiny) => (
                    "tiny (ResNet-18)",
                    count(UNetResNetConfig::tiny().init(device)),
                ),
                (UNet, Paper) => (
                    "paper (ResNet-50)",
                    count(UNetResNetConfig::paper().init(device)),
                ),
                (Asym, Paper) => ("paper (B0_T)", count(AsymFormerConfig::b0_t().init(device))),
                (Asym, _) => ("tiny", count(AsymFormerConfig::tiny().init(device))),
                (DFormer, Paper) => (
                    "paper (DFormer-Large)",
                    count(DFormerConfig::large().init(device)),
                ),
                (DFormer, _) => ("tiny", count(DFormerConfig::tiny().init(device))),
                (Cmx, Paper) => ("paper (MiT-B2)", count(CmxConfig::b2().init(device))),
                (Cmx, _) => ("tiny", count(CmxConfig::tiny().init(device))),
                (Nested, Paper) => (
                    "paper",
                    count(NestedAutoencoderConfig::paper().init(device)),
                ),
                (Nested, _) => ("tiny", count(NestedAutoencoderConfig::tiny().init(device))),
            };
            rows.push((kind, config, params));
        }
    }
    rows
}

/// Runs `cotnav models`.
pub fn run() -> Result<()> {
    let device = Device::default();
    println!("| model | config | parameters |");
    println!("|---|---|---:|");
    for (model, config, params) in catalogue(&device) {
        println!("| {model} | {config} | {params} |");
    }
    Ok(())
}
