//! CMX's feature fusion module (FFM, Zhang et al. 2023): a cross path in which each modality's
//! tokens read the other's global context (efficient cross attention: the queries of one
//! against the key-value context `Kᵀ V` of the other), then a channel embedding (1x1, 3x3
//! depthwise, 1x1 with batch norm, beside a 1x1 residual) merges both into one feature map.

use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::nn::{BatchNormConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::{BatchNorm, Conv2d};

/// One modality's side of the cross path.
#[derive(Module, Debug)]
pub struct CrossSide {
    /// Projection to the kept half and the attended half (dim → 2 dim).
    pub channel_proj: Linear,
    /// Keys and values of the attended half (no bias).
    pub kv: Linear,
    /// Projection back to dim.
    pub end_proj: Linear,
    /// Output norm.
    pub norm: LayerNorm,
}

impl CrossSide {
    fn new(dim: usize, device: &Device) -> Self {
        CrossSide {
            channel_proj: LinearConfig::new(dim, 2 * dim).init(device),
            kv: LinearConfig::new(dim, 2 * dim)
                .with_bias(false)
                .init(device),
            end_proj: LinearConfig::new(2 * dim, dim).init(device),
            norm: LayerNormConfig::new(dim).init(device),
        }
    }

    /// The kept half `[B, N, C]`, the queries `[B, heads, N, C/heads]` and the softmaxed
    /// context `Kᵀ V` `[B, heads, C/heads, C/heads]` of tokens `x [B, N, C]`.
    fn split(&self, x: Tensor<3>, heads: usize) -> (Tensor<3>, Tensor<4>, Tensor<4>) {
        let [b, n, c] = x.dims();
        let hd = c / heads;
        let y = relu(self.channel_proj.forward(x));
        let (kept, u) = (y.clone().narrow(2, 0, c), y.narrow(2, c, c));
        let q = u.clone().reshape([b, n, heads, hd]).swap_dims(1, 2);
        let kv = self
            .kv
            .forward(u)
            .reshape([b, n, 2, heads, hd])
            .permute([2, 0, 3, 1, 4]);
        let k = kv.clone().narrow(0, 0, 1).reshape([b, heads, n, hd]);
        let v = kv.narrow(0, 1, 1).reshape([b, heads, n, hd]);
        let context = softmax(k.swap_dims(2, 3).matmul(v) * (hd as f64).powf(-0.5), 2);
        (kept, q, context)
    }

    /// The side's output from its tokens, kept half, queries and the other side's context.
    fn join(&self, x: Tensor<3>, kept: Tensor<3>, q: Tensor<4>, other: Tensor<4>) -> Tensor<3> {
        let [b, n, c] = x.dims();
        let attended = q.matmul(other).swap_dims(1, 2).reshape([b, n, c]);
        let y = Tensor::cat(vec![kept, attended], 2);
        self.norm.forward(x + self.end_proj.forward(y))
    }
}

/// FFM of one stage.
#[derive(Module, Debug)]
pub struct Ffm {
    /// RGB side of the cross path.
    pub rgb: CrossSide,
    /// Depth side.
    pub x: CrossSide,
    /// 1x1 residual of the channel embedding (2 dim → dim, no bias).
    pub residual: Conv2d,
    /// Channel embedding: 1x1 (2 dim → dim).
    pub embed_in: Conv2d,
    /// Channel embedding: 3x3 depthwise.
    pub embed_dw: Conv2d,
    /// Channel embedding: 1x1 (dim → dim).
    pub embed_out: Conv2d,
    /// Channel embedding's batch norm.
    pub embed_bn: BatchNorm,
    /// Norm of the merged map.
    pub norm: BatchNorm,
    /// Heads of the cross attention.
    pub heads: usize,
}

impl Ffm {
    /// An FFM of reduction 1 with `heads` heads, as CMX builds every stage's.
    pub fn new(dim: usize, heads: usize, device: &Device) -> Self {
        let conv = |i: usize, o: usize, bias: bool| {
            Conv2dConfig::new([i, o], [1, 1])
                .with_bias(bias)
                .init(device)
                .into()
        };
        Ffm {
            rgb: CrossSide::new(dim, device),
            x: CrossSide::new(dim, device),
            residual: conv(2 * dim, dim, false),
            embed_in: conv(2 * dim, dim, true),
            embed_dw: Conv2dConfig::new([dim, dim], [3, 3])
                .with_groups(dim)
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
                .into(),
            embed_out: conv(dim, dim, true),
            embed_bn: BatchNormConfig::new(dim).init(device).into(),
            norm: BatchNormConfig::new(dim).init(device).into(),
            heads,
        }
    }

    /// The fused map `[B, C, H, W]` of RGB and depth maps of that shape.
    pub fn forward(&self, rgb: Tensor<4>, x: Tensor<4>) -> Tensor<4> {
        let [b, c, h, w] = rgb.dims();
        let tokens = |t: Tensor<4>| t.reshape([b, c, h * w]).swap_dims(1, 2);
        let (t_rgb, t_x) = (tokens(rgb), tokens(x));
        let (kept_rgb, q_rgb, ctx_rgb) = self.rgb.split(t_rgb.clone(), self.heads);
        let (kept_x, q_x, ctx_x) = self.x.split(t_x.clone(), self.heads);
        let out_rgb = self.rgb.join(t_rgb, kept_rgb, q_rgb, ctx_x);
        let out_x = self.x.join(t_x, kept_x, q_x, ctx_rgb);
        let merged = Tensor::cat(vec![out_rgb, out_x], 2)
            .swap_dims(1, 2)
            .reshape([b, 2 * c, h, w]);
        let embedded = self.embed_bn.forward(self.embed_out.forward(relu(
            self.embed_dw.forward(self.embed_in.forward(merged.clone())),
        )));
        self.norm.forward(self.residual.forward(merged) + embedded)
    }
}
