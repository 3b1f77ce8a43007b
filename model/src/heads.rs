//! Regression heads: the segmentation head of segmentation_models_pytorch with the softmax
//! replaced by a ReLU, as the paper does for COT (§III-E: COT is unbounded above).

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::Conv2d;

/// Config of a [`CotHead`].
#[derive(Config, Debug)]
pub struct CotHeadConfig {
    /// Input channels.
    pub in_channels: usize,
    /// COT channels out: one per locomotion mode.
    #[config(default = 1)]
    pub out_channels: usize,
    /// Kernel size (3 as SMP's default).
    #[config(default = 3)]
    pub kernel_size: usize,
}

/// A convolution to one COT channel per locomotion mode followed by a ReLU.
#[derive(Module, Debug)]
pub struct CotHead {
    /// The convolution (with bias).
    pub conv: Conv2d,
}

impl CotHeadConfig {
    /// Builds the head.
    pub fn init(&self, device: &Device) -> CotHead {
        let p = self.kernel_size / 2;
        CotHead {
            conv: Conv2dConfig::new(
                [self.in_channels, self.out_channels],
                [self.kernel_size, self.kernel_size],
            )
            .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
            .init(device)
            .into(),
        }
    }
}

impl CotHead {
    /// COT before the ReLU (the regression output SMP's `Unet` returns with no activation).
    pub fn logits(&self, x: Tensor<4>) -> Tensor<4> {
        self.conv.forward(x)
    }

    /// COT, never negative.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.logits(x))
    }
}
