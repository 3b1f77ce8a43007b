//! SegFormer's all-MLP decoder as AsymFormer uses it: each stage's features projected (1x1) to
//! one width, upsampled (bilinear) to the first stage's size, concatenated deepest first, fused
//! by 1x1 conv-BN-ReLU and predicted by a 1x1 convolution.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::resize_bilinear;
use cotnav_kernels::BatchNorm;
use cotnav_kernels::Conv2d;

/// Config of an [`MlpDecoder`].
#[derive(Config, Debug)]
pub struct MlpDecoderConfig {
    /// Channels of the four stages, shallowest first.
    pub in_channels: Vec<usize>,
    /// Common embedding width.
    #[config(default = 256)]
    pub embed_dim: usize,
    /// Output channels.
    #[config(default = 1)]
    pub out_channels: usize,
}

/// The decoder.
#[derive(Module, Debug)]
pub struct MlpDecoder {
    /// Per-stage 1x1 projections, shallowest first.
    pub linear: Vec<Conv2d>,
    /// Fusion convolution.
    pub linear_fuse: Conv2d,
    /// Fusion batch norm.
    pub fuse_bn: BatchNorm,
    /// Prediction.
    pub linear_pred: Conv2d,
}

impl MlpDecoderConfig {
    /// Builds the decoder.
    pub fn init(&self, device: &Device) -> MlpDecoder {
        let e = self.embed_dim;
        MlpDecoder {
            linear: self
                .in_channels
                .iter()
                .map(|&c| Conv2dConfig::new([c, e], [1, 1]).init(device).into())
                .collect(),
            linear_fuse: Conv2dConfig::new([e * self.in_channels.len(), e], [1, 1])
                .init(device)
                .into(),
            fuse_bn: BatchNormConfig::new(e).init(device).into(),
            linear_pred: Conv2dConfig::new([e, self.out_channels], [1, 1])
                .init(device)
                .into(),
        }
    }
}

/// Each projected stage resized to `size`, deepest first: the decoder's concatenation order.
fn deepest_first_at(projected: Vec<Tensor<4>>, size: [usize; 2]) -> Tensor<4> {
    let mut resized: Vec<Tensor<4>> = projected
        .into_iter()
        .map(|p| {
            if p.dims()[2..] == size {
                p
            } else {
                resize_bilinear(p, size)
            }
        })
        .collect();
    resized.reverse();
    Tensor::cat(resized, 1)
}

impl MlpDecoder {
    /// Decodes the four stage features (shallowest first) at the first stage's resolution.
    pub fn forward(&self, features: Vec<Tensor<4>>) -> Tensor<4> {
        let [_, _, h, w] = features[0].dims();
        let projected = features
            .into_iter()
            .zip(&self.linear)
            .map(|(f, l)| l.forward(f))
            .collect();
        fuse_and_predict(
            [&self.linear_fuse, &self.linear_pred],
            &self.fuse_bn,
            projected,
            [h, w],
        )
    }
}

/// The decoders' common end: the projected stages at `size`, deepest first, fused by a 1x1
/// convolution with batch norm and ReLU, then the 1x1 prediction (`[fuse, predict]`).
fn fuse_and_predict(
    [fuse, predict]: [&Conv2d; 2],
    norm: &BatchNorm,
    projected: Vec<Tensor<4>>,
    size: [usize; 2],
) -> Tensor<4> {
    let fused = relu(norm.forward(fuse.forward(deepest_first_at(projected, size))));
    predict.forward(fused)
}

/// The same decoder with per-token linear projections and the head norm's epsilon of
/// [`crate::decoders::DECODER_BN_EPS`]: CMX's `DecoderHead` layout.
#[derive(Module, Debug)]
pub struct TokenMlpDecoder {
    /// Per-stage projections of each pixel's channels, shallowest first.
    pub linear: Vec<Linear>,
    /// Fusion convolution.
    pub linear_fuse: Conv2d,
    /// Fusion batch norm.
    pub fuse_bn: BatchNorm,
    /// Prediction.
    pub linear_pred: Conv2d,
}

impl MlpDecoderConfig {
    /// Builds the token-projection layout of the decoder.
    pub fn init_token(&self, device: &Device) -> TokenMlpDecoder {
        let e = self.embed_dim;
        TokenMlpDecoder {
            linear: self
                .in_channels
                .iter()
                .map(|&c| LinearConfig::new(c, e).init(device))
                .collect(),
            linear_fuse: Conv2dConfig::new([e * self.in_channels.len(), e], [1, 1])
                .init(device)
                .into(),
            fuse_bn: BatchNormConfig::new(e)
                .with_epsilon(crate::decoders::DECODER_BN_EPS)
                .init(device)
                .into(),
            linear_pred: Conv2dConfig::new([e, self.out_channels], [1, 1])
                .init(device)
                .into(),
        }
    }
}

impl TokenMlpDecoder {
    /// Decodes the four stage features (shallowest first) at the first stage's resolution.
    pub fn forward(&self, features: Vec<Tensor<4>>) -> Tensor<4> {
        let [_, _, h, w] = features[0].dims();
        let projected = features
            .into_iter()
            .zip(&self.linear)
            .map(|(f, l)| l.forward(f.permute([0, 2, 3, 1])).permute([0, 3, 1, 2]))
            .collect();
        fuse_and_predict(
            [&self.linear_fuse, &self.linear_pred],
            &self.fuse_bn,
            projected,
            [h, w],
        )
    }
}
