//! The light Hamburger head (Geng et al. 2021, "Is attention better than matrix
//! decomposition?") that DFormer's authors decode with: stages 2-4 resized to stage 2,
//! concatenated and squeezed (1x1 conv-BN-ReLU), a "hamburger" whose middle is a non-negative
//! matrix factorisation of the features into `R` bases by multiplicative updates, then a 1x1
//! conv-BN-ReLU and the prediction.
//!
//! The official head draws the NMF's initial bases at random in every forward pass; cotnav
//! draws them once, when the network is built (the official `RAND_INIT = False` option), and
//! keeps them with the weights, so that a network is a function of its input (the same image
//! gives the same COT on every run, in burn, ONNX Runtime and TensorRT alike).

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::conv::Conv2dConfig;
use burn::nn::BatchNormConfig;
use burn::tensor::{Device, Distribution, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::{softmax_last, BatchNorm, Conv2d};

use cotnav_kernels::resize_bilinear;

/// Multiplicative-update steps of the NMF while training (the official `TRAIN_STEPS`).
pub const TRAIN_STEPS: usize = 6;
/// Steps in inference (`EVAL_STEPS`).
pub const EVAL_STEPS: usize = 7;
/// Guard of the updates' denominators, as in the official code.
const NMF_EPS: f64 = 1e-6;

/// A 1x1 convolution with an optional batch norm: mmcv's `ConvModule` as the head uses it
/// (bias only without norm).
#[derive(Module, Debug)]
pub struct ConvModule {
    /// The convolution.
    pub conv: Conv2d,
    /// Its batch norm.
    pub bn: Option<BatchNorm>,
}

impl ConvModule {
    fn new(input: usize, output: usize, norm: bool, device: &Device) -> Self {
        ConvModule {
            conv: Conv2dConfig::new([input, output], [1, 1])
                .with_bias(!norm)
                .init(device)
                .into(),
            bn: norm.then(|| {
                BatchNormConfig::new(output)
                    .with_epsilon(crate::decoders::DECODER_BN_EPS)
                    .init(device)
                    .into()
            }),
        }
    }

    /// Convolution, then the norm when there is one.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = self.conv.forward(x);
        match &self.bn {
            Some(bn) => bn.forward(y),
            None => y,
        }
    }
}

/// The hamburger: 1x1 in, ReLU, NMF reconstruction, 1x1 conv-BN out, added to the input, ReLU.
#[derive(Module, Debug)]
pub struct Hamburger {
    /// Convolution into the factorisation (with bias, no norm).
    pub ham_in: ConvModule,
    /// Convolution out of it (batch norm, no activation).
    pub ham_out: ConvModule,
    /// Initial NMF bases `[C, R]`, non-negative with unit columns; not trained.
    pub bases: Param<Tensor<2>>,
}

impl Hamburger {
    /// NMF of `x [B, C, H, W]` (non-negative) into the bases; the reconstruction, same shape.
    pub fn factorise(&self, x: Tensor<4>) -> Tensor<4> {
        let [b, c, h, w] = x.dims();
        let steps = if x.device().is_autodiff() {
            TRAIN_STEPS
        } else {
            EVAL_STEPS
        };
        let x = x.reshape([b, c, h * w]);
        let xt = x.clone().swap_dims(1, 2);
        let r = self.bases.dims()[1];
        let mut bases: Tensor<3> = self.bases.val().unsqueeze::<3>().expand([b, c, r]);
        let mut coef = softmax_last(xt.clone().matmul(bases.clone()), 1.0);
        let update_coef = |coef: Tensor<3>, bases: &Tensor<3>| {
            let numerator = xt.clone().matmul(bases.clone());
            let denominator = coef
                .clone()
                .matmul(bases.clone().swap_dims(1, 2).matmul(bases.clone()));
            coef * numerator / (denominator + NMF_EPS)
        };
        for _ in 0..steps {
            coef = update_coef(coef, &bases);
            let numerator = x.clone().matmul(coef.clone());
            let denominator = bases
                .clone()
                .matmul(coef.clone().swap_dims(1, 2).matmul(coef.clone()));
            bases = bases * numerator / (denominator + NMF_EPS);
        }
        // HamNet's one-step gradient, as the official head does (its iterations run under
        // `no_grad`): the gradient reaches `x` through the last coefficient update and the
        // reconstruction only.
        let (bases, coef) = (bases.detach(), coef.detach());
        let coef = update_coef(coef, &bases);
        bases.matmul(coef.swap_dims(1, 2)).reshape([b, c, h, w])
    }

    /// Applies the hamburger.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let enjoy = self.factorise(relu(self.ham_in.forward(x.clone())));
        relu(x + self.ham_out.forward(enjoy))
    }
}

/// Config of a [`HamDecoder`].
#[derive(Config, Debug)]
pub struct HamDecoderConfig {
    /// Channels of the stages it reads (stages 2-4 of the encoder).
    pub in_channels: Vec<usize>,
    /// Width of the hamburger (the official `ham_channels`).
    #[config(default = 512)]
    pub ham_channels: usize,
    /// Width before the prediction (the authors' `decoder_embed_dim`).
    #[config(default = 512)]
    pub channels: usize,
    /// Rank of the factorisation (the official `MD_R`).
    #[config(default = 64)]
    pub rank: usize,
    /// Output channels.
    #[config(default = 1)]
    pub out_channels: usize,
}

impl HamDecoderConfig {
    /// Builds the head; the NMF bases are drawn on `device` from its seeded generator.
    pub fn init(&self, device: &Device) -> HamDecoder {
        let c = self.ham_channels;
        let raw: Tensor<2> =
            Tensor::random([c, self.rank], Distribution::Uniform(0.0, 1.0), device);
        let norms = raw
            .clone()
            .powi_scalar(2)
            .sum_dim(0)
            .sqrt()
            .clamp_min(1e-12);
        HamDecoder {
            squeeze: ConvModule::new(self.in_channels.iter().sum(), c, true, device),
            hamburger: Hamburger {
                ham_in: ConvModule::new(c, c, false, device),
                ham_out: ConvModule::new(c, c, true, device),
                bases: Param::from_tensor(raw / norms).set_require_grad(false),
            },
            align: ConvModule::new(c, self.channels, true, device),
            conv_seg: Conv2dConfig::new([self.channels, self.out_channels], [1, 1])
                .init(device)
                .into(),
        }
    }
}

/// The light Hamburger head.
#[derive(Module, Debug)]
pub struct HamDecoder {
    /// Squeeze of the concatenated stages (conv-BN-ReLU).
    pub squeeze: ConvModule,
    /// The hamburger.
    pub hamburger: Hamburger,
    /// Alignment (conv-BN-ReLU).
    pub align: ConvModule,
    /// Prediction.
    pub conv_seg: Conv2d,
}

impl HamDecoder {
    /// Decodes the stages it reads (shallowest first) at the first one's resolution.
    pub fn forward(&self, features: Vec<Tensor<4>>) -> Tensor<4> {
        let [_, _, h, w] = features[0].dims();
        let resized = features
            .into_iter()
            .map(|f| {
                if f.dims()[2..] == [h, w] {
                    f
                } else {
                    resize_bilinear(f, [h, w])
                }
            })
            .collect();
        let x = relu(self.squeeze.forward(Tensor::cat(resized, 1)));
        let x = relu(self.align.forward(self.hamburger.forward(x)));
        self.conv_seg.forward(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nmf_bases_take_no_gradient_while_the_convolutions_around_them_do() {
        let device = Device::default().autodiff();
        let head = HamDecoderConfig::new(vec![4, 4, 4])
            .with_ham_channels(8)
            .with_channels(8)
            .with_rank(2)
            .init(&device);
        let features = [8, 4, 2]
            .map(|s| Tensor::random([2, 4, s, s], Distribution::Normal(0.0, 1.0), &device));
        let out = head.forward(features.to_vec());
        assert_eq!(out.dims(), [2, 1, 8, 8]);
        let grads = out.sum().backward();
        assert!(head.hamburger.bases.val().grad(&grads).is_none());
        for (name, weight) in [
            ("ham_in", &head.hamburger.ham_in.conv.weight),
            ("ham_out", &head.hamburger.ham_out.conv.weight),
            ("squeeze", &head.squeeze.conv.weight),
        ] {
            let grad = weight.val().grad(&grads).expect(name);
            assert!(grad.abs().max().into_scalar::<f32>() > 0.0, "{name}");
        }
    }
}
