//! `cotnav models`: the networks cotnav builds, with their learnable parameter counts.

use anyhow::Result;
use burn::tensor::Device;
use cotnav_model::autoencoder::NestedAutoencoderConfig;
use cotnav_model::encoders::resnet::ResNetDepth;
use cotnav_model::params::learnable_parameters;
use cotnav_model::{ModelKind, ModelSize, Network, UNetResNetConfig};

/// Learnable parameters of a freshly initialised module.
fn count<M: burn::module::Module>(module: M) -> usize {
    learnable_parameters(&module)
}

/// Every model and config: (name, config, learnable parameters).
pub fn catalogue(device: &Device) -> Vec<(ModelKind, &'static str, usize)> {
    let mut rows = Vec::new();
    for kind in ModelKind::ALL {
        for &size in kind.sizes() {
            if (kind, size) == (ModelKind::UNetResNet, ModelSize::Paper) {
                // Not a `model.size`, but its torchvision weights import (`cotnav_model::weights`).
                let r34 = UNetResNetConfig::new(ResNetDepth::R34).init(device);
                rows.push((kind, "ResNet-34", count(r34)));
            }
            let params = match Network::new(kind, size, 1, device) {
                Some(network) => count(network),
                None => count(NestedAutoencoderConfig::of_size(size).init(device)),
            };
            rows.push((kind, kind.config_name(size), params));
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
