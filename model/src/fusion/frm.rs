//! CMX's feature rectification module (FRM, Zhang et al. 2023): each modality's features are
//! corrected by the other's, weighted per channel (an MLP on the average- and max-pooled
//! concatenation) and per pixel (a 1x1 MLP on the concatenation), each correction with weight ½.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::Conv2d;

/// Weight of the channel and of the spatial correction (the official `lambda_c`, `lambda_s`).
const LAMBDA: f64 = 0.5;

/// FRM of one stage, for two modalities of `dim` channels each.
#[derive(Module, Debug)]
pub struct Frm {
    /// Channel-weight MLP, first layer (4 dim → 4 dim).
    pub channel1: Linear,
    /// Channel-weight MLP, second layer (→ 2 dim, one weight per channel of each modality).
    pub channel2: Linear,
    /// Spatial-weight MLP, first 1x1 convolution (2 dim → dim).
    pub spatial1: Conv2d,
    /// Spatial-weight MLP, second 1x1 convolution (→ 2 maps, one per modality).
    pub spatial2: Conv2d,
}

impl Frm {
    /// An FRM of reduction 1, as CMX builds every stage's.
    pub fn new(dim: usize, device: &Device) -> Self {
        let conv = |i: usize, o: usize| Conv2dConfig::new([i, o], [1, 1]).init(device).into();
        Frm {
            channel1: LinearConfig::new(4 * dim, 4 * dim).init(device),
            channel2: LinearConfig::new(4 * dim, 2 * dim).init(device),
            spatial1: conv(2 * dim, dim),
            spatial2: conv(dim, 2),
        }
    }

    /// The rectified RGB and depth features, same shapes as `rgb` and `x` `[B, C, H, W]`.
    pub fn forward(&self, rgb: Tensor<4>, x: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let [b, c, h, w] = rgb.dims();
        let both = Tensor::cat(vec![rgb.clone(), x.clone()], 1);
        let flat = both.clone().reshape([b, 2 * c, h * w]);
        let pooled = Tensor::cat(
            vec![
                flat.clone().mean_dim(2).reshape([b, 2 * c]),
                flat.max_dim(2).reshape([b, 2 * c]),
            ],
            1,
        );
        let channel = sigmoid(self.channel2.forward(relu(self.channel1.forward(pooled))))
            .reshape([b, 2 * c, 1, 1]);
        let spatial = sigmoid(self.spatial2.forward(relu(self.spatial1.forward(both))));
        let weight = |i: usize| {
            (
                channel.clone().narrow(1, i * c, c),
                spatial.clone().narrow(1, i, 1),
            )
        };
        let ((c_rgb, s_rgb), (c_x, s_x)) = (weight(0), weight(1));
        let rgb_out = rgb.clone() + x.clone() * ((c_x + s_x) * LAMBDA);
        let x_out = x + rgb * ((c_rgb + s_rgb) * LAMBDA);
        (rgb_out, x_out)
    }
}
