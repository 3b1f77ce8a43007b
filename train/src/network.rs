//! The network a run trains, chosen by the config's `model.kind` and `model.size`, and the
//! seeded drawing of initial weights.

use crate::config::ModelConfig;
use burn::tensor::Device;
pub use cotnav_model::Network;

/// The network of a run's `model` section, freshly initialised (the section is checked
/// beforehand: `ModelConfig::check` refuses the autoencoder and sizes a kind does not have).
pub fn network(config: &ModelConfig, device: &Device) -> Network {
    Network::new(config.kind, config.size, config.modes.len().max(1), device)
        .expect("a checked model config")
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
