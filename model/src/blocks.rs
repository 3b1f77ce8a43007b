//! Small building blocks shared by the networks.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNormConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::BatchNorm;
use cotnav_kernels::Conv2d;

/// Convolution without bias, batch norm, ReLU: segmentation_models_pytorch's `Conv2dReLU`.
#[derive(Module, Debug)]
pub struct ConvBnRelu {
    /// The convolution.
    pub conv: Conv2d,
    /// Its batch norm.
    pub bn: BatchNorm,
}

impl ConvBnRelu {
    /// A 3x3 block from `in_channels` to `out_channels`, padding 1.
    pub fn new3x3(in_channels: usize, out_channels: usize, device: &Device) -> Self {
        ConvBnRelu {
            conv: conv(in_channels, out_channels, 3, 1, device),
            bn: BatchNormConfig::new(out_channels).init(device).into(),
        }
    }

    /// Applies the block.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.bn.forward(self.conv.forward(x)))
    }
}

/// A bias-free square convolution with `same`-style padding k / 2 and the given stride.
pub fn conv(
    in_channels: usize,
    out_channels: usize,
    kernel: usize,
    stride: usize,
    device: &Device,
) -> Conv2d {
    let p = kernel / 2;
    Conv2dConfig::new([in_channels, out_channels], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .with_bias(false)
        .init(device)
        .into()
}
