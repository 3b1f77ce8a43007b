//! ResNet-18/34/50 encoders (He et al. 2016, torchvision's layout, ResNet v1.5 strides) on a
//! stack of `in_channels` inputs (4 for RGB-D), returning the six feature maps
//! segmentation_models_pytorch's `ResNetEncoder` gives: the input and strides 2, 4, 8, 16, 32.

use crate::blocks::conv;
use burn::config::Config;
use burn::module::Module;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNormConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::BatchNorm;

/// Depth of a ResNet.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum ResNetDepth {
    /// ResNet-18: basic blocks [2, 2, 2, 2].
    R18,
    /// ResNet-34: basic blocks [3, 4, 6, 3].
    R34,
    /// ResNet-50: bottleneck blocks [3, 4, 6, 3].
    R50,
}

impl ResNetDepth {
    fn layers(self) -> [usize; 4] {
        match self {
            ResNetDepth::R18 => [2, 2, 2, 2],
            ResNetDepth::R34 | ResNetDepth::R50 => [3, 4, 6, 3],
        }
    }

    fn expansion(self) -> usize {
        if self == ResNetDepth::R50 {
            4
        } else {
            1
        }
    }

    /// Channels of the six feature maps of torchvision's widths (64 stem channels), the first
    /// being the input's.
    pub fn out_channels(self, in_channels: usize) -> [usize; 6] {
        self.out_channels_of_width(in_channels, 64)
    }

    /// Channels of the six feature maps of an encoder whose stem has `width` channels (its
    /// stages `width` x 1, 2, 4, 8, times the bottleneck expansion).
    pub fn out_channels_of_width(self, in_channels: usize, width: usize) -> [usize; 6] {
        let e = self.expansion();
        [
            in_channels,
            width,
            width * e,
            2 * width * e,
            4 * width * e,
            8 * width * e,
        ]
    }
}

/// Config of a [`ResNetEncoder`].
#[derive(Config, Debug)]
pub struct ResNetEncoderConfig {
    /// Depth.
    pub depth: ResNetDepth,
    /// Input channels (4 for RGB-D).
    #[config(default = 4)]
    pub in_channels: usize,
    /// Stem channels; the stages have 1, 2, 4 and 8 times as many (torchvision: 64).
    #[config(default = 64)]
    pub width: usize,
}

/// The shortcut projection of a residual block: 1x1 convolution and batch norm
/// (torchvision's `downsample`).
#[derive(Module, Debug)]
pub struct Downsample {
    /// 1x1 strided convolution.
    pub conv: cotnav_kernels::Conv2d,
    /// Batch norm.
    pub bn: BatchNorm,
}

/// A residual block in torchvision's layout: the basic block of ResNet-18/34 (two 3x3
/// convolutions, stride on the first) or, with `conv3`, the bottleneck of ResNet-50 (1x1, 3x3
/// carrying the stride, 1x1 expansion).
#[derive(Module, Debug)]
pub struct ResidualBlock {
    /// First convolution: 3x3 (basic) or 1x1 reduction (bottleneck).
    pub conv1: cotnav_kernels::Conv2d,
    /// Its batch norm.
    pub bn1: BatchNorm,
    /// Second convolution, 3x3.
    pub conv2: cotnav_kernels::Conv2d,
    /// Its batch norm.
    pub bn2: BatchNorm,
    /// Bottleneck only: the 1x1 expansion.
    pub conv3: Option<cotnav_kernels::Conv2d>,
    /// Bottleneck only: its batch norm.
    pub bn3: Option<BatchNorm>,
    /// Shortcut projection where the shape changes.
    pub downsample: Option<Downsample>,
}

impl ResidualBlock {
    fn new(
        depth: ResNetDepth,
        in_channels: usize,
        width: usize,
        stride: usize,
        device: &Device,
    ) -> Self {
        let out = width * depth.expansion();
        let downsample = (stride != 1 || in_channels != out).then(|| Downsample {
            conv: conv(in_channels, out, 1, stride, device),
            bn: BatchNormConfig::new(out).init(device).into(),
        });
        let bottleneck = depth == ResNetDepth::R50;
        let (k1, s1, s2) = if bottleneck {
            (1, 1, stride)
        } else {
            (3, stride, 1)
        };
        ResidualBlock {
            conv1: conv(in_channels, width, k1, s1, device),
            bn1: BatchNormConfig::new(width).init(device).into(),
            conv2: conv(width, width, 3, s2, device),
            bn2: BatchNormConfig::new(width).init(device).into(),
            conv3: bottleneck.then(|| conv(width, out, 1, 1, device)),
            bn3: bottleneck.then(|| BatchNormConfig::new(out).init(device).into()),
            downsample,
        }
    }

    /// Applies the block: residual path plus (projected) shortcut, then ReLU.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = relu(self.bn1.forward(self.conv1.forward(x.clone())));
        let y = self.bn2.forward(self.conv2.forward(y));
        let residual = match (&self.conv3, &self.bn3) {
            (Some(conv3), Some(bn3)) => bn3.forward(conv3.forward(relu(y))),
            _ => y,
        };
        let shortcut = match &self.downsample {
            Some(d) => d.bn.forward(d.conv.forward(x)),
            None => x,
        };
        relu(residual + shortcut)
    }
}

/// A ResNet without its classifier, as segmentation_models_pytorch's encoder.
#[derive(Module, Debug)]
pub struct ResNetEncoder {
    /// 7x7 stride-2 stem convolution.
    pub conv1: cotnav_kernels::Conv2d,
    /// Stem batch norm.
    pub bn1: BatchNorm,
    /// 3x3 stride-2 max pooling.
    pub maxpool: MaxPool2d,
    /// Stage 1 (stride 4).
    pub layer1: Vec<ResidualBlock>,
    /// Stage 2 (stride 8).
    pub layer2: Vec<ResidualBlock>,
    /// Stage 3 (stride 16).
    pub layer3: Vec<ResidualBlock>,
    /// Stage 4 (stride 32).
    pub layer4: Vec<ResidualBlock>,
}

impl ResNetEncoderConfig {
    /// Builds the encoder with PyTorch's default initialisation scheme (Kaiming uniform).
    pub fn init(&self, device: &Device) -> ResNetEncoder {
        let depth = self.depth;
        let base = self.width;
        let mut channels = base;
        let mut stage = |blocks: usize, width: usize, stride: usize| -> Vec<ResidualBlock> {
            (0..blocks)
                .map(|i| {
                    let block = ResidualBlock::new(
                        depth,
                        channels,
                        width,
                        if i == 0 { stride } else { 1 },
                        device,
                    );
                    channels = width * depth.expansion();
                    block
                })
                .collect()
        };
        let [l1, l2, l3, l4] = depth.layers();
        let (layer1, layer2, layer3, layer4) = (
            stage(l1, base, 1),
            stage(l2, 2 * base, 2),
            stage(l3, 4 * base, 2),
            stage(l4, 8 * base, 2),
        );
        ResNetEncoder {
            conv1: conv(self.in_channels, base, 7, 2, device),
            bn1: BatchNormConfig::new(base).init(device).into(),
            maxpool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            layer1,
            layer2,
            layer3,
            layer4,
        }
    }
}

impl ResNetEncoder {
    /// The six feature maps: input, stem (1/2), layer1 (1/4), layer2 (1/8), layer3 (1/16),
    /// layer4 (1/32).
    pub fn forward(&self, x: Tensor<4>) -> Vec<Tensor<4>> {
        let stem = relu(self.bn1.forward(self.conv1.forward(x.clone())));
        let run = |x: Tensor<4>, layer: &[ResidualBlock]| layer.iter().fold(x, |x, b| b.forward(x));
        let f2 = run(self.maxpool.forward(stem.clone()), &self.layer1);
        let f3 = run(f2.clone(), &self.layer2);
        let f4 = run(f3.clone(), &self.layer3);
        let f5 = run(f4.clone(), &self.layer4);
        vec![x, stem, f2, f3, f4, f5]
    }
}
