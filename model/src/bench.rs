//! The figure of `cotnav bench model`: inference ms per frame of every network of the paper's
//! Table I that cotnav builds, the paper configurations at 480x640 and the tiny ones at 128x160.

use crate::autoencoder::NestedAutoencoderConfig;
use crate::{CotNetwork, ModelKind, ModelSize, Network};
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
    /// Its size.
    pub size: ModelSize,
    /// Seconds per frame of each timed run (`cotnav_data::timing::Timing::of` gives their
    /// median, min and max).
    pub per_frame_s: Vec<f64>,
}

/// One timed configuration: what it is and one inference of a batch, read back to the host.
struct Timed {
    kind: ModelKind,
    config: &'static str,
    model_size: ModelSize,
    size: [usize; 2],
    forward: Box<dyn Fn()>,
}

/// Times `runs` inferences of `batch` random frames (after one warm-up run) of each network of
/// `sizes` (tiny and paper; small has no entry) on `device`, in the order U-Net-ResNet,
/// AsymFormer, DFormer, CMX, nested autoencoder, each in the order of `sizes`.
pub fn time_inference(
    device: &Device,
    batch: usize,
    runs: usize,
    sizes: &[ModelSize],
) -> Vec<InferenceTime> {
    timed(device, batch, sizes)
        .into_iter()
        .map(|t| {
            (t.forward)();
            let per_frame_s = (0..runs.max(1))
                .map(|_| {
                    let started = Instant::now();
                    (t.forward)();
                    started.elapsed().as_secs_f64() / batch as f64
                })
                .collect();
            InferenceTime {
                kind: t.kind,
                config: t.config,
                height: t.size[0],
                width: t.size[1],
                size: t.model_size,
                per_frame_s,
            }
        })
        .collect()
}

/// The input of each size: tiny networks at 128x160, the paper's at 480x640.
fn input_size(size: ModelSize) -> [usize; 2] {
    match size {
        ModelSize::Paper => [480, 640],
        ModelSize::Small | ModelSize::Tiny => [128, 160],
    }
}

/// The timed configurations of `sizes` (the networks made only for those), each with its input
/// drawn once.
fn timed(device: &Device, batch: usize, sizes: &[ModelSize]) -> Vec<Timed> {
    let input = move |[h, w]: [usize; 2], c: usize| {
        Tensor::<4>::random([batch, c, h, w], Distribution::Normal(0.0, 1.0), device)
    };
    let network = |kind, model: Box<dyn CotNetwork>, config, model_size| {
        let size = input_size(model_size);
        let (rgb, depth) = (input(size, 3), input(size, 1));
        Timed {
            kind,
            config,
            model_size,
            size,
            forward: Box::new(move || {
                let _ = model.cot(rgb.clone(), depth.clone()).into_data();
            }),
        }
    };
    let autoencoder = |config: NestedAutoencoderConfig, name, model_size| {
        let model = config.init(device);
        let size = input_size(model_size);
        let rgbd = input(size, 4);
        Timed {
            kind: ModelKind::NestedAutoencoder,
            config: name,
            model_size,
            size,
            forward: Box::new(move || {
                let _ = model.forward(rgbd.clone()).reconstruction.into_data();
            }),
        }
    };
    let mut all = Vec::new();
    for kind in ModelKind::ALL {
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
