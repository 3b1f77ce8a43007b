//! The nested autoencoder of the confidence extension (paper §III-D, eq. 4-6): a ResNet-18
//! encoder on RGB-D whose first stage gives the latent L1 (64 channels at 1/4), deeper stages down
//! to a bottleneck at 1/32, and a transposed-convolution decoder back to the latent L2 (64
//! channels at 1/4) and on to the 4-channel input. The auxiliary loss compares L1 and L2 per
//! mask; the main loss is the reconstruction error.
//!
//! ```
//! use burn::tensor::{Device, Distribution, Tensor};
//! use cotnav_model::autoencoder::NestedAutoencoderConfig;
//! let device = Device::default();
//! let model = NestedAutoencoderConfig::tiny().init(&device);
//! let rgbd = Tensor::<4>::random([1, 4, 64, 96], Distribution::Normal(0.0, 1.0), &device);
//! let out = model.forward(rgbd);
//! assert_eq!(out.reconstruction.dims(), [1, 4, 64, 96]);
//! assert_eq!(out.l1.dims(), [1, 64, 16, 24]);
//! assert_eq!(out.l2.dims(), [1, 64, 16, 24]);
//! ```

use crate::decoders::transposed::{TransposedDecoder, TransposedDecoderConfig};
use crate::encoders::resnet::{ResNetDepth, ResNetEncoder, ResNetEncoderConfig};
use crate::unet_resnet::input_error;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// Config of a [`NestedAutoencoder`].
#[derive(Config, Debug)]
pub struct NestedAutoencoderConfig {
    /// Input channels (RGB-D).
    #[config(default = 4)]
    pub in_channels: usize,
    /// Decoder channels from the bottleneck (512 at 1/32) to L2 (64 at 1/4).
    #[config(default = "vec![512, 256, 128, 64]")]
    pub bottleneck_to_l2: Vec<usize>,
    /// Decoder channels from L2 to the reconstruction (the last must be `in_channels`).
    #[config(default = "vec![64, 32, 4]")]
    pub l2_to_output: Vec<usize>,
}

impl NestedAutoencoderConfig {
    /// The CPU test config (same layout, narrower decoder).
    pub fn tiny() -> Self {
        Self::new()
            .with_bottleneck_to_l2(vec![512, 128, 64, 64])
            .with_l2_to_output(vec![64, 16, 4])
    }

    /// The paper's config (c1 = 64, c2 = 128 in the decoder).
    pub fn paper() -> Self {
        Self::new()
    }

    /// The config of `size`: [`Self::paper`] for the paper size, [`Self::tiny`] otherwise.
    pub fn of_size(size: crate::ModelSize) -> Self {
        if size == crate::ModelSize::Paper {
            Self::paper()
        } else {
            Self::tiny()
        }
    }

    /// Builds the network.
    pub fn init(&self, device: &Device) -> NestedAutoencoder {
        NestedAutoencoder {
            encoder: ResNetEncoderConfig::new(ResNetDepth::R18)
                .with_in_channels(self.in_channels)
                .init(device),
            to_l2: TransposedDecoderConfig::new(self.bottleneck_to_l2.clone()).init(device),
            to_output: TransposedDecoderConfig::new(self.l2_to_output.clone())
                .with_relu_last(false)
                .init(device),
        }
    }
}

/// What the autoencoder returns.
#[derive(Debug, Clone)]
pub struct Reconstruction {
    /// Reconstructed input `[B, 4, H, W]`.
    pub reconstruction: Tensor<4>,
    /// First latent: the encoder's stage-1 features `[B, 64, H/4, W/4]`.
    pub l1: Tensor<4>,
    /// Second latent: the decoder's features at 1/4 `[B, 64, H/4, W/4]`.
    pub l2: Tensor<4>,
}

/// The nested autoencoder.
#[derive(Module, Debug)]
pub struct NestedAutoencoder {
    /// ResNet-18 encoder (loadable from torchvision weights).
    pub encoder: ResNetEncoder,
    /// Bottleneck to L2.
    pub to_l2: TransposedDecoder,
    /// L2 to the reconstruction.
    pub to_output: TransposedDecoder,
}

impl NestedAutoencoder {
    /// Reconstructs `rgbd [B, 4, H, W]` (H, W multiples of 32) and returns both latents.
    pub fn forward(&self, rgbd: Tensor<4>) -> Reconstruction {
        let [_, _, h, w] = rgbd.dims();
        if let Some(e) = input_error(h, w) {
            panic!("{e}");
        }
        let mut features = self.encoder.forward(rgbd);
        let bottleneck = features.pop().expect("six feature maps");
        let l1 = features.swap_remove(2);
        let l2 = self.to_l2.forward(bottleneck);
        let reconstruction = self.to_output.forward(l2.clone());
        Reconstruction {
            reconstruction,
            l1,
            l2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn both_configs_reconstruct_the_input_shape_with_latents_at_a_quarter() {
        let device = Device::default();
        for config in [
            NestedAutoencoderConfig::tiny(),
            NestedAutoencoderConfig::paper(),
        ] {
            let model = config.init(&device);
            for (h, w) in [(64, 96), (128, 64)] {
                let out = model.forward(Tensor::random(
                    [2, 4, h, w],
                    Distribution::Normal(0.0, 1.0),
                    &device,
                ));
                assert_eq!(out.reconstruction.dims(), [2, 4, h, w]);
                assert_eq!(out.l1.dims(), [2, 64, h / 4, w / 4]);
                assert_eq!(out.l2.dims(), [2, 64, h / 4, w / 4]);
            }
        }
    }

    #[test]
    #[should_panic(expected = "input of 100x100 (height x width)")]
    fn a_bad_size_is_refused() {
        let device = Device::default();
        NestedAutoencoderConfig::tiny()
            .init(&device)
            .forward(Tensor::random(
                [1, 4, 100, 100],
                Distribution::Normal(0.0, 1.0),
                &device,
            ));
    }
}
