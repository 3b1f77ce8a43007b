//! The U-Net decoder (Ronneberger et al. 2015) in segmentation_models_pytorch's layout: from the
//! deepest feature map, each block upsamples (nearest) to the next skip's size, concatenates the
//! skip, and applies two 3x3 conv-BN-ReLU.

use crate::blocks::ConvBnRelu;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};

/// Config of a [`UNetDecoder`].
#[derive(Config, Debug)]
pub struct UNetDecoderConfig {
    /// Channels of the encoder's feature maps, input first (as `ResNetDepth::out_channels`).
    pub encoder_channels: Vec<usize>,
    /// Output channels of the decoder blocks, deepest first.
    #[config(default = "vec![256, 128, 64, 32, 16]")]
    pub decoder_channels: Vec<usize>,
}

/// One decoder block.
#[derive(Module, Debug)]
pub struct UNetDecoderBlock {
    /// First conv-BN-ReLU, on the upsampled map and the skip.
    pub conv1: ConvBnRelu,
    /// Second conv-BN-ReLU.
    pub conv2: ConvBnRelu,
}

/// The decoder.
#[derive(Module, Debug)]
pub struct UNetDecoder {
    /// Blocks, deepest first.
    pub blocks: Vec<UNetDecoderBlock>,
}

impl UNetDecoderConfig {
    /// Builds the decoder.
    pub fn init(&self, device: &Device) -> UNetDecoder {
        let encoder: Vec<usize> = self.encoder_channels[1..].iter().rev().copied().collect();
        let mut in_channels = vec![encoder[0]];
        in_channels.extend(&self.decoder_channels[..self.decoder_channels.len() - 1]);
        let mut skip_channels: Vec<usize> = encoder[1..].to_vec();
        skip_channels.push(0);
        let blocks = in_channels
            .iter()
            .zip(&skip_channels)
            .zip(&self.decoder_channels)
            .map(|((&i, &s), &o)| UNetDecoderBlock {
                conv1: ConvBnRelu::new3x3(i + s, o, device),
                conv2: ConvBnRelu::new3x3(o, o, device),
            })
            .collect();
        UNetDecoder { blocks }
    }
}

impl UNetDecoder {
    /// Decodes the encoder's feature maps (input first) to a map at the input's resolution.
    pub fn forward(&self, features: Vec<Tensor<4>>) -> Tensor<4> {
        let sizes: Vec<[usize; 2]> = features
            .iter()
            .rev()
            .map(|f| {
                let [_, _, h, w] = f.dims();
                [h, w]
            })
            .collect();
        let mut maps: Vec<Tensor<4>> = features.into_iter().skip(1).rev().collect();
        let mut x = maps.remove(0);
        for (i, block) in self.blocks.iter().enumerate() {
            let target = sizes[i + 1];
            x = interpolate(
                x,
                InterpolateOptions::new(InterpolateMode::Nearest).with_output_size(target),
            );
            if i < maps.len() {
                x = Tensor::cat(vec![x, maps[i].clone()], 1);
            }
            x = block.conv2.forward(block.conv1.forward(x));
        }
        x
    }
}
