//! The network a run trains, chosen by the config's `model.kind` and `model.size`.

use crate::config::ModelConfig;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cotnav_model::asymformer::{AsymFormer, AsymFormerConfig};
use cotnav_model::{CotNetwork, UNetResNet, UNetResNetConfig};

/// One of cotnav's COT networks.
#[derive(Module, Debug)]
pub enum Network {
    /// U-Net-ResNet baseline.
    UNet(UNetResNet),
    /// AsymFormer-like network.
    AsymFormer(AsymFormer),
}

impl Network {
    /// A freshly initialised network of `config` (the config is checked beforehand).
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let paper = config.size == "paper";
        match config.kind.as_str() {
            "asymformer" => Network::AsymFormer(
                if paper {
                    AsymFormerConfig::b0_t()
                } else {
                    AsymFormerConfig::tiny()
                }
                .init(device),
            ),
            _ => Network::UNet(
                match config.size.as_str() {
                    "paper" => UNetResNetConfig::paper(),
                    "small" => UNetResNetConfig::small(),
                    _ => UNetResNetConfig::tiny(),
                }
                .init(device),
            ),
        }
    }
}

impl CotNetwork for Network {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        match self {
            Network::UNet(m) => m.cot(rgb, depth),
            Network::AsymFormer(m) => m.cot(rgb, depth),
        }
    }
}
