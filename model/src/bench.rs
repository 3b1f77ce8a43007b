//! The figure of `cotnav bench model`: inference ms per frame of every network of the paper's
//! Table I that cotnav builds, the paper configurations at 480x640 and the tiny ones at 128x160.

use crate::autoencoder::NestedAutoencoderConfig;
use crate::{CotNetwork, ModelKind, ModelSize, Network};
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;

/// One network configuration of the benchmark, untrained, with a random input drawn once.
pub struct TimedNetwork {
    /// The network.
    pub kind: ModelKind,
    /// Its configuration, as the paper names it where it does.
    pub config: &'static str,
    /// Its size.
    pub size: ModelSize,
    /// Input height and width.
    pub input: [usize; 2],
    batch: usize,
    forward: Box<dyn Fn()>,
}

impl TimedNetwork {
    /// Seconds per frame of each of `runs` (at least one) inferences of the input batch, each
    /// read back to the host. The first call of a network is its warm-up.
    pub fn time(&self, runs: usize) -> Vec<f64> {
        (0..runs.max(1))
            .map(|_| {
                let started = Instant::now();
                (self.forward)();
                started.elapsed().as_secs_f64() / self.batch as f64
            })
            .collect()
    }
}

/// The input of each size: tiny networks at 128x160, the paper's at 480x640.
fn input_size(size: ModelSize) -> [usize; 2] {
    match size {
        ModelSize::Paper => [480, 640],
        ModelSize::Small | ModelSize::Tiny => [128, 160],
    }
}

/// The networks of `sizes` (tiny and paper; small has none) on `device` for batches of `batch`
/// frames, in the order U-Net-ResNet, AsymFormer, DFormer, CMX, nested autoencoder (only `only`
/// where given), each in the order of `sizes`; the tiny ones at 128x160, the paper ones at
/// 480x640.
pub fn networks(
    device: &Device,
    batch: usize,
    sizes: &[ModelSize],
    only: Option<ModelKind>,
) -> Vec<TimedNetwork> {
    let input = move |[h, w]: [usize; 2], c: usize| {
        Tensor::<4>::random([batch, c, h, w], Distribution::Normal(0.0, 1.0), device)
    };
    let network = |kind, model: Box<dyn CotNetwork>, config, model_size| {
        let size = input_size(model_size);
        let (rgb, depth) = (input(size, 3), input(size, 1));
        TimedNetwork {
            kind,
            config,
            size: model_size,
            input: size,
            batch,
            forward: Box::new(move || {
                let _ = model.cot(rgb.clone(), depth.clone()).into_data();
            }),
        }
    };
    let autoencoder = |config: NestedAutoencoderConfig, name, model_size| {
        let model = config.init(device);
        let size = input_size(model_size);
        let rgbd = input(size, 4);
        TimedNetwork {
            kind: ModelKind::NestedAutoencoder,
            config: name,
            size: model_size,
            input: size,
            batch,
            forward: Box::new(move || {
                let _ = model.forward(rgbd.clone()).reconstruction.into_data();
            }),
        }
    };
    let mut all = Vec::new();
    for kind in ModelKind::ALL
        .into_iter()
        .filter(|k| only.is_none_or(|o| o == *k))
    {
        for &size in sizes.iter().filter(|&&s| s != ModelSize::Small) {
            let name = kind.config_name(size);
            all.push(match Network::new(kind, size, 1, device) {
                Some(model) => network(kind, Box::new(model), name, size),
                None => autoencoder(NestedAutoencoderConfig::of_size(size), name, size),
            });
        }
    }
    all
}
