//! The ConvNeXt RGB branch of AsymFormer (Liu et al. 2022, ConvNeXt-T dims 96/192/384/768,
//! depths 3/3/9/3): a patchify stem and per-stage downsampling, then blocks of 7x7 depthwise
//! convolution, LayerNorm, an inverted MLP with GELU and layer scale, added to the input.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::conv::Conv2dConfig;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::{gelu, Conv2d};

/// LayerNorm over the channels of an NCHW map (ConvNeXt's "channels_first" LayerNorm).
#[derive(Module, Debug)]
pub struct ChannelNorm {
    /// The norm, applied in NHWC.
    pub norm: LayerNorm,
}

impl ChannelNorm {
    /// A channel norm of `channels` with ConvNeXt's epsilon 1e-6.
    pub fn new(channels: usize, device: &Device) -> Self {
        ChannelNorm {
            norm: LayerNormConfig::new(channels)
                .with_epsilon(1e-6)
                .init(device),
        }
    }

    /// Normalises each pixel's channels.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.norm
            .forward(x.permute([0, 2, 3, 1]))
            .permute([0, 3, 1, 2])
    }
}

/// One ConvNeXt block.
#[derive(Module, Debug)]
pub struct ConvNextBlock {
    /// 7x7 depthwise convolution.
    pub dwconv: Conv2d,
    /// LayerNorm (channels last).
    pub norm: LayerNorm,
    /// Expansion to 4x channels.
    pub pwconv1: Linear,
    /// Projection back.
    pub pwconv2: Linear,
    /// Layer scale.
    pub gamma: Param<Tensor<1>>,
}

impl ConvNextBlock {
    fn new(dim: usize, device: &Device) -> Self {
        ConvNextBlock {
            dwconv: Conv2dConfig::new([dim, dim], [7, 7])
                .with_groups(dim)
                .with_padding(PaddingConfig2d::Explicit(3, 3, 3, 3))
                .init(device)
                .into(),
            norm: LayerNormConfig::new(dim).with_epsilon(1e-6).init(device),
            pwconv1: LinearConfig::new(dim, 4 * dim).init(device),
            pwconv2: LinearConfig::new(4 * dim, dim).init(device),
            gamma: Param::from_tensor(Tensor::ones([dim], device) * 1e-6),
        }
    }

    /// Applies the block (NCHW in and out).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = self.dwconv.forward(x.clone()).permute([0, 2, 3, 1]);
        let y = self
            .pwconv2
            .forward(gelu(self.pwconv1.forward(self.norm.forward(y))));
        let dim = self.gamma.dims()[0];
        let y = y * self.gamma.val().reshape([1, 1, 1, dim]);
        x + y.permute([0, 3, 1, 2])
    }
}

/// A stage's downsampling: the stem (4x4 stride-4 conv, norm) or norm then 2x2 stride-2 conv.
#[derive(Module, Debug)]
pub struct ConvNextDownsample {
    /// Norm before the convolution (stages 2-4).
    pub norm_before: Option<ChannelNorm>,
    /// The strided convolution.
    pub conv: Conv2d,
    /// Norm after the convolution (the stem).
    pub norm_after: Option<ChannelNorm>,
}

impl ConvNextDownsample {
    /// Applies the downsampling.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = match &self.norm_before {
            Some(n) => n.forward(x),
            None => x,
        };
        let x = self.conv.forward(x);
        match &self.norm_after {
            Some(n) => n.forward(x),
            None => x,
        }
    }
}

/// One stage of the RGB branch: downsampling then blocks.
#[derive(Module, Debug)]
pub struct ConvNextStage {
    /// Downsampling into the stage.
    pub downsample: ConvNextDownsample,
    /// The stage's blocks.
    pub blocks: Vec<ConvNextBlock>,
}

impl ConvNextStage {
    /// Applies the stage.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.blocks
            .iter()
            .fold(self.downsample.forward(x), |x, b| b.forward(x))
    }
}

/// Config of the ConvNeXt stages.
#[derive(Config, Debug)]
pub struct ConvNextConfig {
    /// Input channels.
    #[config(default = 3)]
    pub in_channels: usize,
    /// Channels per stage.
    #[config(default = "vec![96, 192, 384, 768]")]
    pub dims: Vec<usize>,
    /// Blocks per stage.
    #[config(default = "vec![3, 3, 9, 3]")]
    pub depths: Vec<usize>,
}

impl ConvNextConfig {
    /// The four stages.
    pub fn init(&self, device: &Device) -> Vec<ConvNextStage> {
        (0..self.dims.len())
            .map(|i| {
                let dim = self.dims[i];
                let downsample = if i == 0 {
                    ConvNextDownsample {
                        norm_before: None,
                        conv: Conv2dConfig::new([self.in_channels, dim], [4, 4])
                            .with_stride([4, 4])
                            .init(device)
                            .into(),
                        norm_after: Some(ChannelNorm::new(dim, device)),
                    }
                } else {
                    ConvNextDownsample {
                        norm_before: Some(ChannelNorm::new(self.dims[i - 1], device)),
                        conv: Conv2dConfig::new([self.dims[i - 1], dim], [2, 2])
                            .with_stride([2, 2])
                            .init(device)
                            .into(),
                        norm_after: None,
                    }
                };
                ConvNextStage {
                    downsample,
                    blocks: (0..self.depths[i])
                        .map(|_| ConvNextBlock::new(dim, device))
                        .collect(),
                }
            })
            .collect()
    }
}
