//! The U-Net-ResNet baseline (paper §III-E "Baseline Model"): a ResNet encoder on the 4-channel
//! RGB-D stack, the U-Net decoder (256, 128, 64, 32, 16) and a ReLU regression head, with the
//! module names of segmentation_models_pytorch's `Unet(encoder, in_channels=4, classes=1)` so its
//! state dicts load by name ([`crate::weights`]).
//!
//! ```
//! use burn::tensor::{Device, Distribution, Tensor};
//! use cotnav_model::UNetResNetConfig;
//! let device = Device::default();
//! let model = UNetResNetConfig::tiny().init(&device);
//! let rgb = Tensor::<4>::random([1, 3, 64, 96], Distribution::Normal(0.0, 1.0), &device);
//! let depth = Tensor::<4>::random([1, 1, 64, 96], Distribution::Uniform(0.0, 1.0), &device);
//! let cot = model.forward(rgb, depth);
//! assert_eq!(cot.dims(), [1, 1, 64, 96]);
//! ```

use crate::decoders::unet::{UNetDecoder, UNetDecoderConfig};
use crate::encoders::resnet::{ResNetDepth, ResNetEncoder, ResNetEncoderConfig};
use crate::error::ModelError;
use crate::heads::{CotHead, CotHeadConfig};
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

/// The encoder's output stride: inputs must be multiples of it.
pub const OUTPUT_STRIDE: usize = 32;

/// Config of a [`UNetResNet`].
#[derive(Config, Debug)]
pub struct UNetResNetConfig {
    /// Encoder depth.
    pub depth: ResNetDepth,
    /// Input channels: RGB + depth.
    #[config(default = 4)]
    pub in_channels: usize,
    /// Decoder block channels, deepest first.
    #[config(default = "vec![256, 128, 64, 32, 16]")]
    pub decoder_channels: Vec<usize>,
    /// Encoder stem channels (torchvision's ResNets: 64).
    #[config(default = 64)]
    pub encoder_width: usize,
    /// COT output channels: one per locomotion mode.
    #[config(default = 1)]
    pub modes: usize,
}

impl UNetResNetConfig {
    /// ResNet-18 encoder: the CPU test config (14.3 M parameters).
    pub fn tiny() -> Self {
        Self::new(ResNetDepth::R18)
    }

    /// A ResNet-18 of a quarter of the width (stem 16 channels, stages 16-128) and decoder
    /// (64, 32, 16, 16, 16): 0.9 M parameters, a network the ~120 training keyframes of one
    /// CPU demo drive can fit in minutes. Not loadable from torchvision weights.
    pub fn small() -> Self {
        Self::new(ResNetDepth::R18)
            .with_encoder_width(16)
            .with_decoder_channels(vec![64, 32, 16, 16, 16])
    }

    /// ResNet-50 encoder: the paper's baseline.
    pub fn paper() -> Self {
        Self::new(ResNetDepth::R50)
    }

    /// Builds the network with freshly initialised weights.
    pub fn init(&self, device: &Device) -> UNetResNet {
        let encoder = ResNetEncoderConfig::new(self.depth)
            .with_in_channels(self.in_channels)
            .with_width(self.encoder_width)
            .init(device);
        let encoder_channels = self
            .depth
            .out_channels_of_width(self.in_channels, self.encoder_width);
        let decoder = UNetDecoderConfig::new(encoder_channels.to_vec())
            .with_decoder_channels(self.decoder_channels.clone())
            .init(device);
        let head = CotHeadConfig::new(*self.decoder_channels.last().unwrap_or(&16))
            .with_out_channels(self.modes)
            .init(device);
        UNetResNet {
            encoder,
            decoder,
            segmentation_head: head,
        }
    }
}

/// The U-Net-ResNet COT network.
#[derive(Module, Debug)]
pub struct UNetResNet {
    /// ResNet encoder.
    pub encoder: ResNetEncoder,
    /// U-Net decoder.
    pub decoder: UNetDecoder,
    /// Regression head.
    pub segmentation_head: CotHead,
}

/// Why an input of `height` x `width` cannot be taken, if it cannot.
pub fn input_error(height: usize, width: usize) -> Option<ModelError> {
    (!height.is_multiple_of(OUTPUT_STRIDE) || !width.is_multiple_of(OUTPUT_STRIDE) || height == 0 || width == 0).then(|| ModelError::InputSize {
        height,
        width,
        expected: format!(
            "expected both sides to be positive multiples of the encoder's output stride {OUTPUT_STRIDE}; the nearest above is {}x{}",
            height.div_ceil(OUTPUT_STRIDE).max(1) * OUTPUT_STRIDE,
            width.div_ceil(OUTPUT_STRIDE).max(1) * OUTPUT_STRIDE
        ),
    })
}

impl UNetResNet {
    /// COT before the final ReLU, from the stacked input `[B, 4, H, W]`.
    pub fn logits(&self, rgbd: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = rgbd.dims();
        if let Some(e) = input_error(h, w) {
            panic!("{e}");
        }
        let features = self.encoder.forward(rgbd);
        self.segmentation_head
            .logits(self.decoder.forward(features))
    }

    /// COT `[B, 1, H, W]` from `rgb [B, 3, H, W]` and `depth [B, 1, H, W]`; panics with
    /// [`input_error`]'s message on sizes that are not multiples of 32 (check first).
    pub fn forward(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        cotnav_kernels::relu(self.logits(Tensor::cat(vec![rgb, depth], 1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn input(h: usize, w: usize, device: &Device) -> (Tensor<4>, Tensor<4>) {
        (
            Tensor::random([2, 3, h, w], Distribution::Normal(0.0, 1.0), device),
            Tensor::random([2, 1, h, w], Distribution::Uniform(0.0, 1.0), device),
        )
    }

    #[test]
    fn every_config_gives_one_non_negative_cot_channel_at_two_sizes() {
        let device = Device::default();
        for config in [
            UNetResNetConfig::small(),
            UNetResNetConfig::tiny(),
            UNetResNetConfig::new(ResNetDepth::R34),
            UNetResNetConfig::paper(),
        ] {
            let model = config.init(&device);
            for (h, w) in [(64, 96), (96, 64)] {
                let (rgb, depth) = input(h, w, &device);
                let cot = model.forward(rgb, depth);
                assert_eq!(cot.dims(), [2, 1, h, w], "{:?}", config.depth);
                assert!(cot.min().into_scalar::<f32>() >= 0.0, "final ReLU");
            }
        }
    }

    #[test]
    fn sizes_that_are_not_multiples_of_32_are_refused_clearly() {
        let message = input_error(60, 80).unwrap().to_string();
        assert_eq!(
            message,
            "input of 60x80 (height x width): expected both sides to be positive multiples of the encoder's output stride 32; the nearest above is 64x96"
        );
        assert!(input_error(480, 640).is_none());
    }

    #[test]
    #[should_panic(
        expected = "input of 60x80 (height x width): expected both sides to be positive multiples"
    )]
    fn forward_on_a_bad_size_panics_with_the_message() {
        let device = Device::default();
        let (rgb, depth) = input(60, 80, &device);
        UNetResNetConfig::tiny().init(&device).forward(rgb, depth);
    }
}
