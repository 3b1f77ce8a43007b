//! A decoder of stride-2 transposed convolutions with ReLU between them (paper §III-D: "custom
//! decoders composed of 2D transposed convolution and ReLU activation functions").

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{ConvTranspose2d, ConvTranspose2dConfig};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;

/// Config of a [`TransposedDecoder`].
#[derive(Config, Debug)]
pub struct TransposedDecoderConfig {
    /// Channels from input to output; each step doubles the resolution.
    pub channels: Vec<usize>,
    /// Whether the last step is followed by a ReLU too (false for a reconstruction output).
    #[config(default = true)]
    pub relu_last: bool,
}

/// Stride-2 transposed convolutions (kernel 4, padding 1: exactly twice the size).
#[derive(Module, Debug)]
pub struct TransposedDecoder {
    /// The upsampling steps.
    pub steps: Vec<ConvTranspose2d>,
    /// Whether the last step is followed by a ReLU.
    pub relu_last: bool,
}

impl TransposedDecoderConfig {
    /// Builds the decoder.
    pub fn init(&self, device: &Device) -> TransposedDecoder {
        let steps = self
            .channels
            .windows(2)
            .map(|c| {
                ConvTranspose2dConfig::new([c[0], c[1]], [4, 4])
                    .with_stride([2, 2])
                    .with_padding([1, 1])
                    .init(device)
            })
            .collect();
        TransposedDecoder {
            steps,
            relu_last: self.relu_last,
        }
    }
}

impl TransposedDecoder {
    /// Upsamples `x` by 2 per step.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let last = self.steps.len().saturating_sub(1);
        self.steps.iter().enumerate().fold(x, |x, (i, step)| {
            let y = step.forward(x);
            if i < last || self.relu_last {
                relu(y)
            } else {
                y
            }
        })
    }
}
