//! Local Attention-Guided Feature Selection (AsymFormer's LAFS): from the pooled concatenation
//! of depth and RGB features, a learned spatial map and channel gates select features, then a
//! 1x1 convolution and batch norm reduce them to the depth branch's width.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNormConfig, Linear, LinearConfig};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::BatchNorm;
use cotnav_kernels::Conv2d;

/// LAFS on `depth` + `rgb` channels, out to `depth` channels.
#[derive(Module, Debug)]
pub struct Lafs {
    /// Spatial-weight MLP, first layer (reduction 16, no bias).
    pub spatial1: Linear,
    /// Spatial-weight MLP, second layer.
    pub spatial2: Linear,
    /// Channel-gate MLP, first layer (reduction 8, no bias).
    pub channel1: Linear,
    /// Channel-gate MLP, second layer.
    pub channel2: Linear,
    /// 1x1 reduction to the depth width (no bias).
    pub conv: Conv2d,
    /// Its batch norm.
    pub bn: BatchNorm,
}

impl Lafs {
    /// LAFS for `depth_channels` + `rgb_channels` inputs.
    pub fn new(depth_channels: usize, rgb_channels: usize, device: &Device) -> Self {
        let c = depth_channels + rgb_channels;
        let linear = |a: usize, b: usize| LinearConfig::new(a, b).with_bias(false).init(device);
        Lafs {
            spatial1: linear(c, c / 16),
            spatial2: linear(c / 16, c),
            channel1: linear(c, c / 8),
            channel2: linear(c / 8, c),
            conv: Conv2dConfig::new([c, depth_channels], [1, 1])
                .with_bias(false)
                .init(device)
                .into(),
            bn: BatchNormConfig::new(depth_channels).init(device).into(),
        }
    }

    /// Selected features `[B, depth_channels, H, W]`.
    pub fn forward(&self, depth: Tensor<4>, rgb: Tensor<4>) -> Tensor<4> {
        let x = Tensor::cat(vec![depth, rgb], 1);
        let [b, c, h, w] = x.dims();
        let pooled = x.clone().reshape([b, c, h * w]).mean_dim(2).reshape([b, c]);
        let spatial = self
            .spatial2
            .forward(relu(self.spatial1.forward(pooled.clone())))
            .reshape([b, c, 1, 1]);
        let gate = sigmoid(self.channel2.forward(relu(self.channel1.forward(pooled))))
            .reshape([b, c, 1, 1]);
        let map = sigmoid((x.clone() * spatial).sum_dim(1) * (1.0 / (c * c) as f64));
        self.bn.forward(self.conv.forward(map * x * gate))
    }
}
