//! The Mix-Transformer depth branch of AsymFormer (SegFormer's MiT, Xie et al. 2021; B0 dims
//! 32/64/160/256, heads 1/2/5/8, spatial reduction 8/4/2/1, depths 2/2/2/2): overlapping patch
//! embeddings, efficient self-attention with a spatially reduced key/value, and Mix-FFN with a
//! 3x3 depthwise convolution.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor};
use cotnav_kernels::{attention, gelu, Conv2d};

/// Overlapping patch embedding: a strided convolution and LayerNorm, giving tokens [B, N, C].
#[derive(Module, Debug)]
pub struct OverlapPatchEmbed {
    /// The convolution (kernel 7 stride 4, or 3 stride 2).
    pub proj: Conv2d,
    /// Token norm.
    pub norm: LayerNorm,
}

impl OverlapPatchEmbed {
    /// An embedding from `in_channels` to `dim` with `kernel` and `stride`.
    pub fn new(
        in_channels: usize,
        dim: usize,
        kernel: usize,
        stride: usize,
        device: &Device,
    ) -> Self {
        let p = kernel / 2;
        OverlapPatchEmbed {
            proj: Conv2dConfig::new([in_channels, dim], [kernel, kernel])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                .init(device)
                .into(),
            norm: LayerNormConfig::new(dim).init(device),
        }
    }

    /// Tokens and the token grid (H, W).
    pub fn forward(&self, x: Tensor<4>) -> (Tensor<3>, usize, usize) {
        let x = self.proj.forward(x);
        let [b, c, h, w] = x.dims();
        let tokens = x.reshape([b, c, h * w]).swap_dims(1, 2);
        (self.norm.forward(tokens), h, w)
    }
}

/// Efficient self-attention with spatial reduction of keys and values.
#[derive(Module, Debug)]
pub struct EfficientAttention {
    /// Query projection.
    pub q: Linear,
    /// Key and value projection.
    pub kv: Linear,
    /// Output projection.
    pub proj: Linear,
    /// Spatial reduction convolution (sr > 1).
    pub sr: Option<Conv2d>,
    /// Norm after the reduction.
    pub norm: Option<LayerNorm>,
    /// Number of heads.
    pub heads: usize,
}

impl EfficientAttention {
    fn new(dim: usize, heads: usize, sr: usize, device: &Device) -> Self {
        EfficientAttention {
            q: LinearConfig::new(dim, dim).init(device),
            kv: LinearConfig::new(dim, 2 * dim).init(device),
            proj: LinearConfig::new(dim, dim).init(device),
            sr: (sr > 1).then(|| {
                Conv2dConfig::new([dim, dim], [sr, sr])
                    .with_stride([sr, sr])
                    .init(device)
                    .into()
            }),
            norm: (sr > 1).then(|| LayerNormConfig::new(dim).init(device)),
            heads,
        }
    }

    /// Attends tokens `x [B, N, C]` on an `h` x `w` grid.
    pub fn forward(&self, x: Tensor<3>, h: usize, w: usize) -> Tensor<3> {
        let [b, n, c] = x.dims();
        let hd = c / self.heads;
        let q = self
            .q
            .forward(x.clone())
            .reshape([b, n, self.heads, hd])
            .swap_dims(1, 2);
        let source = match (&self.sr, &self.norm) {
            (Some(sr), Some(norm)) => {
                let map = x.swap_dims(1, 2).reshape([b, c, h, w]);
                let reduced = sr.forward(map);
                let [_, _, rh, rw] = reduced.dims();
                norm.forward(reduced.reshape([b, c, rh * rw]).swap_dims(1, 2))
            }
            _ => x,
        };
        let m = source.dims()[1];
        let kv = self
            .kv
            .forward(source)
            .reshape([b, m, 2, self.heads, hd])
            .permute([2, 0, 3, 1, 4]);
        let k = kv.clone().narrow(0, 0, 1).reshape([b, self.heads, m, hd]);
        let v = kv.narrow(0, 1, 1).reshape([b, self.heads, m, hd]);
        let out = attention(q, k, v, (hd as f64).powf(-0.5))
            .swap_dims(1, 2)
            .reshape([b, n, c]);
        self.proj.forward(out)
    }
}

/// Mix-FFN: linear, 3x3 depthwise convolution, GELU, linear.
#[derive(Module, Debug)]
pub struct MixFfn {
    /// Expansion.
    pub fc1: Linear,
    /// Depthwise convolution on the token grid.
    pub dwconv: Conv2d,
    /// Projection back.
    pub fc2: Linear,
}

impl MixFfn {
    fn new(dim: usize, hidden: usize, device: &Device) -> Self {
        MixFfn {
            fc1: LinearConfig::new(dim, hidden).init(device),
            dwconv: Conv2dConfig::new([hidden, hidden], [3, 3])
                .with_groups(hidden)
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
                .into(),
            fc2: LinearConfig::new(hidden, dim).init(device),
        }
    }

    /// Applies the FFN to tokens on an `h` x `w` grid.
    pub fn forward(&self, x: Tensor<3>, h: usize, w: usize) -> Tensor<3> {
        let y = self.fc1.forward(x);
        let [b, n, c] = y.dims();
        let y = self.dwconv.forward(y.swap_dims(1, 2).reshape([b, c, h, w]));
        let y = gelu(y.reshape([b, c, n]).swap_dims(1, 2));
        self.fc2.forward(y)
    }
}

/// A transformer block: pre-norm attention and Mix-FFN, each residual.
#[derive(Module, Debug)]
pub struct MitBlock {
    /// Norm before attention.
    pub norm1: LayerNorm,
    /// Attention.
    pub attn: EfficientAttention,
    /// Norm before the FFN.
    pub norm2: LayerNorm,
    /// FFN.
    pub mlp: MixFfn,
}

impl MitBlock {
    /// Applies the block.
    pub fn forward(&self, x: Tensor<3>, h: usize, w: usize) -> Tensor<3> {
        let x = x.clone() + self.attn.forward(self.norm1.forward(x), h, w);
        x.clone() + self.mlp.forward(self.norm2.forward(x), h, w)
    }
}

/// One stage of the depth branch: patch embedding, blocks, norm; NCHW in and out.
#[derive(Module, Debug)]
pub struct MitStage {
    /// Patch embedding into the stage.
    pub patch_embed: OverlapPatchEmbed,
    /// Blocks.
    pub blocks: Vec<MitBlock>,
    /// Final norm.
    pub norm: LayerNorm,
}

impl MitStage {
    /// Applies the stage.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let (tokens, h, w) = self.patch_embed.forward(x);
        let tokens = self
            .norm
            .forward(self.blocks.iter().fold(tokens, |t, b| b.forward(t, h, w)));
        let [b, _, c] = tokens.dims();
        tokens.swap_dims(1, 2).reshape([b, c, h, w])
    }
}

/// Config of the MiT stages.
#[derive(Config, Debug)]
pub struct MitConfig {
    /// Input channels of the first stage (1: depth).
    #[config(default = 1)]
    pub in_channels: usize,
    /// Channels per stage.
    #[config(default = "vec![32, 64, 160, 256]")]
    pub dims: Vec<usize>,
    /// Heads per stage.
    #[config(default = "vec![1, 2, 5, 8]")]
    pub heads: Vec<usize>,
    /// Spatial reduction per stage.
    #[config(default = "vec![8, 4, 2, 1]")]
    pub sr_ratios: Vec<usize>,
    /// Blocks per stage.
    #[config(default = "vec![2, 2, 2, 2]")]
    pub depths: Vec<usize>,
}

impl MitConfig {
    /// The four stages (the first embeds with kernel 7 stride 4, the others kernel 3 stride 2).
    pub fn init(&self, device: &Device) -> Vec<MitStage> {
        (0..self.dims.len())
            .map(|i| {
                let dim = self.dims[i];
                let (input, kernel, stride) = if i == 0 {
                    (self.in_channels, 7, 4)
                } else {
                    (self.dims[i - 1], 3, 2)
                };
                let norm = || LayerNormConfig::new(dim).with_epsilon(1e-6).init(device);
                MitStage {
                    patch_embed: OverlapPatchEmbed::new(input, dim, kernel, stride, device),
                    blocks: (0..self.depths[i])
                        .map(|_| MitBlock {
                            norm1: norm(),
                            attn: EfficientAttention::new(
                                dim,
                                self.heads[i],
                                self.sr_ratios[i],
                                device,
                            ),
                            norm2: norm(),
                            mlp: MixFfn::new(dim, 4 * dim, device),
                        })
                        .collect(),
                    norm: norm(),
                }
            })
            .collect()
    }
}
