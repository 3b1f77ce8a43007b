//! The figure of `cotnav bench model`: inference ms per frame of every network of the paper's
//! Table I that cotnav builds, the paper configurations at 480x640 and the tiny ones at 128x160.

use crate::asymformer::AsymFormerConfig;
use crate::autoencoder::NestedAutoencoderConfig;
use crate::{CotNetwork, ModelKind, UNetResNetConfig};
use burn::tensor::{Device, Distribution, Tensor};
use std::time::Instant;

/// Inference time of one network configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceTime {
    /// The network.
    pub kind: ModelKind,
    /// Its configuration, as the paper names it where it does.
    pub config: &'static str,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width: usize,
    /// Mean milliseconds per frame over the timed runs.
    pub ms_per_frame: f64,
}

/// One timed configuration: what it is and one inference of a batch, read back to the host.
struct Timed {
    kind: ModelKind,
    config: &'static str,
    size: [usize; 2],
    forward: Box<dyn Fn()>,
}

/// Times `runs` inferences of `batch` random frames (after one warm-up run) of each network on
/// `device`, in the order U-Net-ResNet, AsymFormer, nested autoencoder, tiny before paper.
pub fn time_inference(device: &Device, batch: usize, runs: usize) -> Vec<InferenceTime> {
    timed(device, batch)
        .into_iter()
        .map(|t| {
            (t.forward)();
            let started = Instant::now();
            for _ in 0..runs {
                (t.forward)();
            }
            InferenceTime {
                kind: t.kind,
                config: t.config,
                height: t.size[0],
                width: t.size[1],
                ms_per_frame: started.elapsed().as_secs_f64() * 1000.0 / (runs * batch) as f64,
            }
        })
        .collect()
}

/// The timed configurations, each with its input drawn once.
fn timed(device: &Device, batch: usize) -> Vec<Timed> {
    let input = move |[h, w]: [usize; 2], c: usize| {
        Tensor::<4>::random([batch, c, h, w], Distribution::Normal(0.0, 1.0), device)
    };
    let network = |kind, model: Box<dyn CotNetwork>, config, size| {
        let (rgb, depth) = (input(size, 3), input(size, 1));
        Timed {
            kind,
            config,
            size,
            forward: Box::new(move || {
                let _ = model.cot(rgb.clone(), depth.clone()).into_data();
            }),
        }
    };
    let unet = |config: UNetResNetConfig, name, size| {
        network(
            ModelKind::UNetResNet,
            Box::new(config.init(device)),
            name,
            size,
        )
    };
    let asymformer = |config: AsymFormerConfig, name, size| {
        network(
            ModelKind::AsymFormer,
            Box::new(config.init(device)),
            name,
            size,
        )
    };
    let autoencoder = |config: NestedAutoencoderConfig, name, size| {
        let model = config.init(device);
        let rgbd = input(size, 4);
        Timed {
            kind: ModelKind::NestedAutoencoder,
            config: name,
            size,
            forward: Box::new(move || {
                let _ = model.forward(rgbd.clone()).reconstruction.into_data();
            }),
        }
    };
    let (tiny, paper) = ([128, 160], [480, 640]);
    vec![
        unet(UNetResNetConfig::tiny(), "tiny (ResNet-18)", tiny),
        unet(UNetResNetConfig::paper(), "paper (ResNet-50)", paper),
        asymformer(AsymFormerConfig::tiny(), "tiny", tiny),
        asymformer(AsymFormerConfig::b0_t(), "paper (B0_T)", paper),
        autoencoder(NestedAutoencoderConfig::tiny(), "tiny", tiny),
        autoencoder(NestedAutoencoderConfig::paper(), "paper", paper),
    ]
}
