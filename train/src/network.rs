//! The network a run trains, chosen by the config's `model.kind` and `model.size`.

use crate::config::ModelConfig;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cotnav_model::asymformer::{AsymFormer, AsymFormerConfig};
use cotnav_model::{CotNetwork, ModelKind, ModelSize, UNetResNet, UNetResNetConfig};

/// One of cotnav's COT networks.
#[derive(Module, Debug)]
pub enum Network {
    /// U-Net-ResNet baseline.
    UNet(UNetResNet),
    /// AsymFormer-like network.
    AsymFormer(AsymFormer),
}

impl Network {
    /// A freshly initialised network of `config` (checked beforehand: `ModelConfig::check`
    /// refuses the autoencoder and sizes a kind does not have).
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        match (config.kind, config.size) {
            (ModelKind::AsymFormer, ModelSize::Paper) => {
                Network::AsymFormer(AsymFormerConfig::b0_t().init(device))
            }
            (ModelKind::AsymFormer, _) => {
                Network::AsymFormer(AsymFormerConfig::tiny().init(device))
            }
            (_, ModelSize::Paper) => Network::UNet(UNetResNetConfig::paper().init(device)),
            (_, ModelSize::Small) => Network::UNet(UNetResNetConfig::small().init(device)),
            (_, ModelSize::Tiny) => Network::UNet(UNetResNetConfig::tiny().init(device)),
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

/// Serialises seeding and drawing: burn's random source is global, and parameters are
/// initialised lazily, so two runs initialising at once would draw each other's numbers.
static INITIALISATION: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Seeds `device` and runs `draw` while no other caller of this function draws random numbers;
/// `draw` must materialise whatever it initialises (e.g. with a forward pass).
pub fn seeded<T>(device: &Device, seed: u64, draw: impl FnOnce() -> T) -> T {
    let _guard = INITIALISATION.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    draw()
}
