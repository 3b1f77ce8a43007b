//! `cotnav models`: the networks cotnav builds, with their learnable parameter counts.

use anyhow::Result;
use burn::tensor::Device;
use cotnav_model::asymformer::AsymFormerConfig;
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::encoders::resnet::ResNetDepth;
use cotnav_model::params::learnable_parameters;
use cotnav_model::{ModelKind, UNetResNetConfig};

/// Every model and config: (name, config, learnable parameters).
pub fn catalogue(device: &Device) -> Vec<(ModelKind, &'static str, usize)> {
    vec![
        (
            ModelKind::UNetResNet,
            "small (ResNet-18, quarter width)",
            learnable_parameters(&UNetResNetConfig::small().init(device)),
        ),
        (
            ModelKind::UNetResNet,
            "tiny (ResNet-18)",
            learnable_parameters(&UNetResNetConfig::tiny().init(device)),
        ),
        (
            ModelKind::UNetResNet,
            "ResNet-34",
            learnable_parameters(&UNetResNetConfig::new(ResNetDepth::R34).init(device)),
        ),
        (
            ModelKind::UNetResNet,
            "paper (ResNet-50)",
            learnable_parameters(&UNetResNetConfig::paper().init(device)),
        ),
        (
            ModelKind::AsymFormer,
            "tiny",
            learnable_parameters(&AsymFormerConfig::tiny().init(device)),
        ),
        (
            ModelKind::AsymFormer,
            "paper (B0_T)",
            learnable_parameters(&AsymFormerConfig::b0_t().init(device)),
        ),
        (
            ModelKind::NestedAutoencoder,
            "tiny",
            learnable_parameters(&NestedAutoencoderConfig::tiny().init(device)),
        ),
        (
            ModelKind::NestedAutoencoder,
            "paper",
            learnable_parameters(&NestedAutoencoderConfig::paper().init(device)),
        ),
    ]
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
