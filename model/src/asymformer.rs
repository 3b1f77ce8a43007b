//! The AsymFormer-like network (Du et al. 2024; paper §III-E, the authors' choice): an
//! asymmetric backbone with a ConvNeXt RGB branch and a Mix-Transformer depth branch, fused at
//! stages 2-4 by LAFS then CMA into the depth branch, decoded by SegFormer's MLP decoder, upsampled
//! to the input and passed through a ReLU for COT. `b0_t` has the official B0_T sizes.
//!
//! ```
//! use burn::tensor::{Device, Distribution, Tensor};
//! use cotnav_model::asymformer::AsymFormerConfig;
//! let device = Device::default();
//! let model = AsymFormerConfig::tiny().init(&device);
//! let rgb = Tensor::<4>::random([1, 3, 64, 96], Distribution::Normal(0.0, 1.0), &device);
//! let depth = Tensor::<4>::random([1, 1, 64, 96], Distribution::Uniform(0.0, 1.0), &device);
//! assert_eq!(model.forward(rgb, depth).dims(), [1, 1, 64, 96]);
//! ```

use crate::decoders::mlp::{MlpDecoder, MlpDecoderConfig};
use crate::encoders::convnext::{ConvNextConfig, ConvNextStage};
use crate::encoders::mit::{MitConfig, MitStage};
use crate::fusion::cma::Cma;
use crate::fusion::lafs::Lafs;
use crate::unet_resnet::input_error;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::resize_bilinear;

/// Config of an [`AsymFormer`].
#[derive(Config, Debug)]
pub struct AsymFormerConfig {
    /// RGB branch.
    pub rgb: ConvNextConfig,
    /// Depth branch.
    pub depth: MitConfig,
    /// Decoder embedding width.
    #[config(default = 256)]
    pub embed_dim: usize,
    /// COT output channels: one per locomotion mode.
    #[config(default = 1)]
    pub modes: usize,
}

impl AsymFormerConfig {
    /// The official B0_T sizes: ConvNeXt-T (96/192/384/768, depths 3/3/9/3) and MiT-B0
    /// (32/64/160/256, heads 1/2/5/8, sr 8/4/2/1), decoder width 256.
    pub fn b0_t() -> Self {
        Self::new(ConvNextConfig::new(), MitConfig::new())
    }

    /// The paper's model: B0_T.
    pub fn paper() -> Self {
        Self::b0_t()
    }

    /// A small CPU test config with the same layout.
    pub fn tiny() -> Self {
        Self::new(
            ConvNextConfig::new()
                .with_dims(vec![16, 32, 64, 128])
                .with_depths(vec![1, 1, 1, 1]),
            MitConfig::new()
                .with_dims(vec![16, 32, 64, 128])
                .with_heads(vec![1, 1, 2, 4])
                .with_depths(vec![1, 1, 1, 1]),
        )
        .with_embed_dim(64)
    }

    /// Builds the network.
    pub fn init(&self, device: &Device) -> AsymFormer {
        let (rgb_dims, depth_dims) = (&self.rgb.dims, &self.depth.dims);
        AsymFormer {
            rgb: self.rgb.init(device),
            depth: self.depth.init(device),
            lafs: (1..depth_dims.len())
                .map(|i| Lafs::new(depth_dims[i], rgb_dims[i], device))
                .collect(),
            cma: (1..depth_dims.len())
                .map(|i| Cma::new(depth_dims[i], rgb_dims[i], device))
                .collect(),
            decoder: MlpDecoderConfig::new(depth_dims.clone())
                .with_embed_dim(self.embed_dim)
                .with_out_channels(self.modes)
                .init(device),
        }
    }
}

/// The AsymFormer-like COT network.
#[derive(Module, Debug)]
pub struct AsymFormer {
    /// ConvNeXt stages.
    pub rgb: Vec<ConvNextStage>,
    /// MiT stages.
    pub depth: Vec<MitStage>,
    /// LAFS at stages 2-4.
    pub lafs: Vec<Lafs>,
    /// CMA at stages 2-4.
    pub cma: Vec<Cma>,
    /// MLP decoder.
    pub decoder: MlpDecoder,
}

impl AsymFormer {
    /// COT before the final ReLU, at the input's resolution.
    pub fn logits(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = rgb.dims();
        if let Some(e) = input_error(h, w) {
            panic!("{e}");
        }
        let (mut r, mut d) = (rgb, depth);
        let mut features = Vec::with_capacity(self.rgb.len());
        for i in 0..self.rgb.len() {
            r = self.rgb[i].forward(r);
            d = self.depth[i].forward(d);
            if i > 0 {
                let selected = self.lafs[i - 1].forward(d.clone(), r.clone());
                d = self.cma[i - 1].forward(selected, d, r.clone());
            }
            features.push(d.clone());
        }
        resize_bilinear(self.decoder.forward(features), [h, w])
    }

    /// COT `[B, 1, H, W]` from `rgb [B, 3, H, W]` and `depth [B, 1, H, W]` (multiples of 32).
    pub fn forward(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        relu(self.logits(rgb, depth))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::learnable_parameters;
    use burn::tensor::Distribution;

    #[test]
    fn both_configs_give_one_non_negative_cot_channel_at_two_sizes() {
        let device = Device::default();
        for config in [AsymFormerConfig::tiny(), AsymFormerConfig::b0_t()] {
            let model = config.init(&device);
            for (h, w) in [(64, 96), (96, 64)] {
                let rgb = Tensor::random([2, 3, h, w], Distribution::Normal(0.0, 1.0), &device);
                let depth = Tensor::random([2, 1, h, w], Distribution::Uniform(0.0, 1.0), &device);
                let cot = model.forward(rgb, depth);
                assert_eq!(cot.dims(), [2, 1, h, w]);
                assert!(cot.min().into_scalar::<f32>() >= 0.0);
            }
        }
    }

    #[test]
    fn b0_t_has_the_official_parameter_count() {
        // The official AsymFormer B0_T (Fourier7754/AsymFormer, src/AsymFormer.py at its current
        // head) instantiated in PyTorch with num_classes=1 has 33,049,553 parameters.
        let count = learnable_parameters(&AsymFormerConfig::b0_t().init(&Device::default()));
        assert_eq!(count, 33_049_553);
    }

    #[test]
    #[should_panic(expected = "input of 100x120 (height x width)")]
    fn a_bad_size_is_refused() {
        let device = Device::default();
        let rgb = Tensor::random([1, 3, 100, 120], Distribution::Normal(0.0, 1.0), &device);
        let depth = Tensor::random([1, 1, 100, 120], Distribution::Normal(0.0, 1.0), &device);
        AsymFormerConfig::tiny().init(&device).forward(rgb, depth);
    }
}
