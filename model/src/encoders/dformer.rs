//! The DFormer RGB-D encoder (Yin et al. 2024, the official VCIP-RGBD/DFormer layout): an RGB
//! branch and a depth branch of half its width, encoded together in every block. Each block
//! mixes the RGB tokens with a 7x7 depthwise "local" attention (`q · conv(l(x))`), a "global"
//! attention whose 7x7 pooled RGB-D queries attend over all positions (stages with a window),
//! and the depth tokens' own depthwise features gating part of the RGB queries; both branches
//! then pass an MLP with a 3x3 depthwise positional convolution, each residual with layer scale.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::conv::Conv2dConfig;
use burn::nn::PaddingConfig2d;
use burn::nn::{BatchNormConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::module::adaptive_avg_pool2d;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::{attention, gelu, BatchNorm, Conv2d};

use cotnav_kernels::resize_bilinear;

/// Side of the pooled query grid of the global attention (the official `window`).
pub const WINDOW: usize = 7;

fn linear(input: usize, output: usize, device: &Device) -> Linear {
    LinearConfig::new(input, output).init(device)
}

fn depthwise(channels: usize, kernel: usize, device: &Device) -> Conv2d {
    let p = kernel / 2;
    Conv2dConfig::new([channels, channels], [kernel, kernel])
        .with_groups(channels)
        .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
        .init(device)
        .into()
}

fn strided3x3(input: usize, output: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([input, output], [3, 3])
        .with_stride([2, 2])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init(device)
        .into()
}

fn channel_last_norm(dim: usize, device: &Device) -> LayerNorm {
    LayerNormConfig::new(dim).with_epsilon(1e-6).init(device)
}

fn to_nchw(x: Tensor<4>) -> Tensor<4> {
    x.permute([0, 3, 1, 2])
}

fn to_nhwc(x: Tensor<4>) -> Tensor<4> {
    x.permute([0, 2, 3, 1])
}

/// The stem of a branch: two stride-2 3x3 convolutions with batch norm, GELU between them.
#[derive(Module, Debug)]
pub struct Stem {
    /// First convolution, to half the width.
    pub conv1: Conv2d,
    /// Its batch norm.
    pub bn1: BatchNorm,
    /// Second convolution.
    pub conv2: Conv2d,
    /// Its batch norm.
    pub bn2: BatchNorm,
}

impl Stem {
    fn new(input: usize, output: usize, device: &Device) -> Self {
        Stem {
            conv1: strided3x3(input, output / 2, device),
            bn1: BatchNormConfig::new(output / 2).init(device).into(),
            conv2: strided3x3(output / 2, output, device),
            bn2: BatchNormConfig::new(output).init(device).into(),
        }
    }

    /// NCHW at a quarter of the input's resolution.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = gelu(self.bn1.forward(self.conv1.forward(x)));
        self.bn2.forward(self.conv2.forward(x))
    }
}

/// Downsampling between stages: batch norm, then a stride-2 3x3 convolution.
#[derive(Module, Debug)]
pub struct Downsample {
    /// The norm.
    pub norm: BatchNorm,
    /// The convolution.
    pub conv: Conv2d,
}

impl Downsample {
    fn new(input: usize, output: usize, device: &Device) -> Self {
        Downsample {
            norm: BatchNormConfig::new(input).init(device).into(),
            conv: strided3x3(input, output, device),
        }
    }

    /// NCHW at half the resolution.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.conv.forward(self.norm.forward(x))
    }
}

/// The MLP of a branch (channels last): norm, expansion, 3x3 depthwise positional convolution
/// added to its input, GELU, projection.
#[derive(Module, Debug)]
pub struct PositionalMlp {
    /// Input norm.
    pub norm: LayerNorm,
    /// Expansion.
    pub fc1: Linear,
    /// Depthwise positional convolution.
    pub pos: Conv2d,
    /// Projection back.
    pub fc2: Linear,
}

impl PositionalMlp {
    fn new(dim: usize, ratio: usize, device: &Device) -> Self {
        PositionalMlp {
            norm: channel_last_norm(dim, device),
            fc1: linear(dim, dim * ratio, device),
            pos: depthwise(dim * ratio, 3, device),
            fc2: linear(dim * ratio, dim, device),
        }
    }

    /// Applies the MLP to `x [B, H, W, C]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let x = to_nchw(self.fc1.forward(self.norm.forward(x)));
        let x = self.pos.forward(x.clone()) + x;
        self.fc2.forward(gelu(to_nhwc(x)))
    }
}

/// DFormer's RGB-D attention of one block.
#[derive(Module, Debug)]
pub struct RgbdAttention {
    /// Query of the local attention.
    pub q: Linear,
    /// The part of the query that depth gates (half width).
    pub q_cut: Linear,
    /// Output of the local attention's depthwise convolution.
    pub a: Linear,
    /// Input of the local attention.
    pub l: Linear,
    /// 7x7 depthwise convolution of the local attention.
    pub conv: Conv2d,
    /// 7x7 depthwise convolution of the depth features.
    pub e_conv: Conv2d,
    /// Depth features in.
    pub e_fore: Linear,
    /// Depth features out.
    pub e_back: Linear,
    /// Projection of the concatenated features to the RGB width.
    pub proj: Linear,
    /// Projection to the depth width (absent in the network's last block).
    pub proj_e: Option<Linear>,
    /// Pooled RGB-D queries of the global attention (stages with a window).
    pub short_cut_linear: Option<Linear>,
    /// Keys and values of the global attention.
    pub kv: Option<Linear>,
    /// RGB norm.
    pub norm: LayerNorm,
    /// Depth norm.
    pub norm_e: LayerNorm,
    /// Heads of the global attention.
    pub heads: usize,
}

impl RgbdAttention {
    fn new(dim: usize, heads: usize, window: bool, last: bool, device: &Device) -> Self {
        let half = dim / 2;
        let concat = if window { 2 * dim } else { 3 * half };
        RgbdAttention {
            q: linear(dim, dim, device),
            q_cut: linear(dim, half, device),
            a: linear(dim, dim, device),
            l: linear(dim, dim, device),
            conv: depthwise(dim, 7, device),
            e_conv: depthwise(half, 7, device),
            e_fore: linear(half, half, device),
            e_back: linear(half, half, device),
            proj: linear(concat, dim, device),
            proj_e: (!last).then(|| linear(concat, half, device)),
            short_cut_linear: window.then(|| linear(3 * half, half, device)),
            kv: window.then(|| linear(dim, dim, device)),
            norm: channel_last_norm(dim, device),
            norm_e: channel_last_norm(half, device),
            heads,
        }
    }

    /// The attended RGB `[B, H, W, C]` and depth `[B, H, W, C/2]` features (the depth ones
    /// only where the block keeps a depth branch).
    pub fn forward(&self, x: Tensor<4>, x_e: Tensor<4>) -> (Tensor<4>, Option<Tensor<4>>) {
        let [b, h, w, c] = x.dims();
        let x = self.norm.forward(x);
        let x_e = self.norm_e.forward(x_e);
        let q = self.q.forward(x.clone());
        let cut = self.q_cut.forward(x.clone());
        let local_in = gelu(self.l.forward(x.clone()));
        let a = self
            .a
            .forward(to_nhwc(self.conv.forward(to_nchw(local_in.clone()))));
        let global = match (&self.short_cut_linear, &self.kv) {
            (Some(short_cut_linear), Some(kv)) => {
                let hd = c / self.heads / 2;
                let kv = kv
                    .forward(local_in)
                    .reshape([b, h * w, 2, self.heads, hd])
                    .permute([2, 0, 3, 1, 4]);
                let k = kv
                    .clone()
                    .narrow(0, 0, 1)
                    .reshape([b, self.heads, h * w, hd]);
                let v = kv.narrow(0, 1, 1).reshape([b, self.heads, h * w, hd]);
                let pooled = adaptive_avg_pool2d(
                    to_nchw(Tensor::cat(vec![x, x_e.clone()], 3)),
                    [WINDOW, WINDOW],
                );
                let queries = short_cut_linear
                    .forward(to_nhwc(pooled))
                    .reshape([b, WINDOW * WINDOW, self.heads, hd])
                    .swap_dims(1, 2);
                let attended = attention(queries, k, v, (hd as f64).powf(-0.5))
                    .reshape([b, self.heads, WINDOW, WINDOW, hd])
                    .permute([0, 1, 4, 2, 3])
                    .reshape([b, c / 2, WINDOW, WINDOW]);
                Some(to_nhwc(resize_bilinear(attended, [h, w])))
            }
            _ => None,
        };
        let e = self.e_fore.forward(x_e);
        let e = self
            .e_back
            .forward(to_nhwc(self.e_conv.forward(to_nchw(e))));
        let mut parts = vec![q * a];
        parts.extend(global);
        parts.push(cut * e);
        let mixed = Tensor::cat(parts, 3);
        let x_e = self.proj_e.as_ref().map(|p| p.forward(mixed.clone()));
        (self.proj.forward(mixed), x_e)
    }
}

/// One DFormer block: the RGB-D attention and each branch's MLP, residual with layer scale.
#[derive(Module, Debug)]
pub struct DFormerBlock {
    /// The attention.
    pub attn: RgbdAttention,
    /// RGB MLP.
    pub mlp: PositionalMlp,
    /// Layer scale of the RGB attention.
    pub layer_scale_1: Param<Tensor<1>>,
    /// Layer scale of the RGB MLP.
    pub layer_scale_2: Param<Tensor<1>>,
    /// Layer scale of the depth attention (absent in the last block).
    pub layer_scale_1_e: Option<Param<Tensor<1>>>,
    /// Layer scale of the depth MLP.
    pub layer_scale_2_e: Option<Param<Tensor<1>>>,
    /// Depth MLP.
    pub mlp_e2: Option<PositionalMlp>,
}

fn scale(x: Tensor<4>, s: &Param<Tensor<1>>) -> Tensor<4> {
    let dim = s.dims()[0];
    x * s.val().reshape([1, 1, 1, dim])
}

impl DFormerBlock {
    fn new(dim: usize, heads: usize, ratio: usize, window: bool, last: bool, d: &Device) -> Self {
        let layer_scale = |n: usize| Param::from_tensor(Tensor::ones([n], d) * 1e-6);
        DFormerBlock {
            attn: RgbdAttention::new(dim, heads, window, last, d),
            mlp: PositionalMlp::new(dim, ratio, d),
            layer_scale_1: layer_scale(dim),
            layer_scale_2: layer_scale(dim),
            layer_scale_1_e: (!last).then(|| layer_scale(dim / 2)),
            layer_scale_2_e: (!last).then(|| layer_scale(dim / 2)),
            mlp_e2: (!last).then(|| PositionalMlp::new(dim / 2, ratio, d)),
        }
    }

    /// Applies the block to RGB `[B, H, W, C]` and depth `[B, H, W, C/2]` tokens.
    pub fn forward(&self, x: Tensor<4>, x_e: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let (attended, attended_e) = self.attn.forward(x.clone(), x_e.clone());
        let x = x + scale(attended, &self.layer_scale_1);
        let x = x.clone() + scale(self.mlp.forward(x), &self.layer_scale_2);
        let x_e = match (
            attended_e,
            &self.layer_scale_1_e,
            &self.layer_scale_2_e,
            &self.mlp_e2,
        ) {
            (Some(e), Some(s1), Some(s2), Some(mlp)) => {
                let x_e = x_e + scale(e, s1);
                x_e.clone() + scale(mlp.forward(x_e), s2)
            }
            _ => x_e,
        };
        (x, x_e)
    }
}

/// Config of a [`DFormerEncoder`].
#[derive(Config, Debug)]
pub struct DFormerEncoderConfig {
    /// RGB channels per stage (the depth branch has half).
    #[config(default = "vec![96, 192, 288, 576]")]
    pub dims: Vec<usize>,
    /// Blocks per stage.
    #[config(default = "vec![3, 3, 12, 2]")]
    pub depths: Vec<usize>,
    /// Heads of the global attention per stage.
    #[config(default = "vec![1, 2, 4, 8]")]
    pub heads: Vec<usize>,
    /// MLP expansion per stage.
    #[config(default = "vec![8, 8, 4, 4]")]
    pub mlp_ratios: Vec<usize>,
    /// Whether each stage has the global (pooled-window) attention.
    #[config(default = "vec![false, true, true, true]")]
    pub windows: Vec<bool>,
}

impl DFormerEncoderConfig {
    /// DFormer-Large, the configuration the authors trained (`NYUDepthv2.DFormer_Large`).
    pub fn large() -> Self {
        Self::new()
    }

    /// Builds the encoder.
    pub fn init(&self, device: &Device) -> DFormerEncoder {
        let dims = &self.dims;
        let stages = dims.len();
        DFormerEncoder {
            stem: Stem::new(3, dims[0], device),
            stem_e: Stem::new(1, dims[0] / 2, device),
            downsample: (1..stages)
                .map(|i| Downsample::new(dims[i - 1], dims[i], device))
                .collect(),
            downsample_e: (1..stages)
                .map(|i| Downsample::new(dims[i - 1] / 2, dims[i] / 2, device))
                .collect(),
            stages: (0..stages)
                .map(|i| {
                    (0..self.depths[i])
                        .map(|j| {
                            let last = i == stages - 1 && j == self.depths[i] - 1;
                            DFormerBlock::new(
                                dims[i],
                                self.heads[i],
                                self.mlp_ratios[i],
                                self.windows[i],
                                last,
                                device,
                            )
                        })
                        .collect()
                })
                .collect(),
        }
    }
}

/// The DFormer encoder: RGB and depth stems, per-stage downsampling of both branches and the
/// stages' blocks; gives the RGB features of each stage (strides 4, 8, 16, 32).
#[derive(Module, Debug)]
pub struct DFormerEncoder {
    /// RGB stem.
    pub stem: Stem,
    /// Depth stem.
    pub stem_e: Stem,
    /// RGB downsampling into stages 2-4.
    pub downsample: Vec<Downsample>,
    /// Depth downsampling into stages 2-4.
    pub downsample_e: Vec<Downsample>,
    /// Blocks of each stage.
    pub stages: Vec<Vec<DFormerBlock>>,
}

impl DFormerEncoder {
    /// The RGB features `[B, C_i, H_i, W_i]` of each stage from `rgb [B, 3, H, W]` and
    /// `depth [B, 1, H, W]`.
    pub fn forward(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Vec<Tensor<4>> {
        let (mut x, mut x_e) = (self.stem.forward(rgb), self.stem_e.forward(depth));
        let mut features = Vec::with_capacity(self.stages.len());
        for (i, blocks) in self.stages.iter().enumerate() {
            if i > 0 {
                x = self.downsample[i - 1].forward(x);
                x_e = self.downsample_e[i - 1].forward(x_e);
            }
            let (mut t, mut t_e) = (to_nhwc(x), to_nhwc(x_e));
            for block in blocks {
                (t, t_e) = block.forward(t, t_e);
            }
            (x, x_e) = (to_nchw(t), to_nchw(t_e));
            features.push(x.clone());
        }
        features
    }
}
