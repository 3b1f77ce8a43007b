//! DFormer (Yin et al. 2024; paper §III-F, Table I): the RGB-D encoder of
//! [`crate::encoders::dformer`] and the light Hamburger head of [`crate::decoders::ham`] on its
//! stages 2-4, upsampled to the input and passed through a ReLU for COT. `large` is the
//! configuration the authors trained (`NYUDepthv2.DFormer_Large`: dims 96/192/288/576, depths
//! 3/3/12/2, head width 512).
//!
//! ```
//! use burn::tensor::{Device, Distribution, Tensor};
//! use cotnav_model::dformer::DFormerConfig;
//! let device = Device::default();
//! let model = DFormerConfig::tiny().init(&device);
//! let rgb = Tensor::<4>::random([1, 3, 64, 96], Distribution::Normal(0.0, 1.0), &device);
//! let depth = Tensor::<4>::random([1, 1, 64, 96], Distribution::Uniform(0.0, 1.0), &device);
//! assert_eq!(model.forward(rgb, depth).dims(), [1, 1, 64, 96]);
//! ```

use crate::decoders::ham::{HamDecoder, HamDecoderConfig};
use crate::encoders::dformer::{DFormerEncoder, DFormerEncoderConfig};
use crate::unet_resnet::input_error;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::resize_bilinear;

/// Config of a [`DFormer`].
#[derive(Config, Debug)]
pub struct DFormerConfig {
    /// The encoder.
    pub encoder: DFormerEncoderConfig,
    /// Width of the head's hamburger and of its output (the authors' `decoder_embed_dim`).
    #[config(default = 512)]
    pub head_channels: usize,
    /// Rank of the head's matrix factorisation.
    #[config(default = 64)]
    pub rank: usize,
    /// COT output channels: one per locomotion mode.
    #[config(default = 1)]
    pub modes: usize,
}

impl DFormerConfig {
    /// DFormer-Large with the Hamburger head of width 512, as the authors built it.
    pub fn large() -> Self {
        Self::new(DFormerEncoderConfig::large())
    }

    /// The paper's model: DFormer-Large.
    pub fn paper() -> Self {
        Self::large()
    }

    /// A small CPU test config with the same layout (a window-less first stage, the last
    /// block without a depth branch).
    pub fn tiny() -> Self {
        Self::new(
            DFormerEncoderConfig::new()
                .with_dims(vec![16, 32, 64, 128])
                .with_depths(vec![1, 1, 2, 1])
                .with_heads(vec![1, 1, 2, 4])
                .with_mlp_ratios(vec![4, 4, 4, 4]),
        )
        .with_head_channels(64)
        .with_rank(16)
    }

    /// Builds the network.
    pub fn init(&self, device: &Device) -> DFormer {
        let dims = &self.encoder.dims;
        DFormer {
            encoder: self.encoder.init(device),
            decoder: HamDecoderConfig::new(dims[1..].to_vec())
                .with_ham_channels(self.head_channels)
                .with_channels(self.head_channels)
                .with_rank(self.rank)
                .with_out_channels(self.modes)
                .init(device),
        }
    }
}

/// The DFormer COT network.
#[derive(Module, Debug)]
pub struct DFormer {
    /// The RGB-D encoder.
    pub encoder: DFormerEncoder,
    /// The Hamburger head.
    pub decoder: HamDecoder,
}

impl DFormer {
    /// COT before the final ReLU, at the input's resolution.
    pub fn logits(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = rgb.dims();
        if let Some(e) = input_error(h, w) {
            panic!("{e}");
        }
        let mut features = self.encoder.forward(rgb, depth);
        features.remove(0);
        resize_bilinear(self.decoder.forward(features), [h, w])
    }

    /// COT `[B, M, H, W]` from `rgb [B, 3, H, W]` and `depth [B, 1, H, W]` (multiples of 32).
    pub fn forward(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        relu(self.logits(rgb, depth))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::learnable_parameters;

    #[test]
    fn large_has_the_official_parameter_count() {
        // The official DFormer-Large encoder-decoder (VCIP-RGBD/DFormer, models/builder.py
        // with local_configs/NYUDepthv2/DFormer_Large, num_classes=1), counted in PyTorch by
        // scripts/reference/official_dformer_cmx.py: 39,010,385 learnable parameters.
        let count = learnable_parameters(&DFormerConfig::large().init(&Device::default()));
        assert_eq!(count, 39_010_385);
    }
}
