//! CMX (Zhang et al. 2023; paper §III-F, Table I): two Mix-Transformer branches, one for RGB
//! and one for the other modality (depth, given to it as three equal channels as CMX's data
//! loader does), rectified against each other after every stage (FRM) and fused per stage
//! (FFM) into the features SegFormer's MLP decoder reads; upsampled to the input and passed
//! through a ReLU for COT. `b2` is CMX's default backbone (`config.py`: `mit_b2`, MLP decoder of
//! width 512).
//!
//! ```
//! use burn::tensor::{Device, Distribution, Tensor};
//! use cotnav_model::cmx::CmxConfig;
//! let device = Device::default();
//! let model = CmxConfig::tiny().init(&device);
//! let rgb = Tensor::<4>::random([1, 3, 64, 96], Distribution::Normal(0.0, 1.0), &device);
//! let depth = Tensor::<4>::random([1, 1, 64, 96], Distribution::Uniform(0.0, 1.0), &device);
//! assert_eq!(model.forward(rgb, depth).dims(), [1, 1, 64, 96]);
//! ```

use crate::decoders::mlp::{MlpDecoderConfig, TokenMlpDecoder};
use crate::encoders::mit::{MitConfig, MitStage};
use crate::fusion::ffm::Ffm;
use crate::fusion::frm::Frm;
use crate::unet_resnet::input_error;
use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cotnav_kernels::relu;
use cotnav_kernels::resize_bilinear;

/// Config of a [`Cmx`].
#[derive(Config, Debug)]
pub struct CmxConfig {
    /// Each branch's Mix-Transformer (three input channels).
    pub mit: MitConfig,
    /// Decoder embedding width.
    #[config(default = 512)]
    pub embed_dim: usize,
    /// COT output channels: one per locomotion mode.
    #[config(default = 1)]
    pub modes: usize,
}

impl CmxConfig {
    /// CMX with two MiT-B2 branches (64/128/320/512, heads 1/2/5/8, depths 3/4/6/3) and the
    /// MLP decoder of width 512: the official code's default.
    pub fn b2() -> Self {
        Self::new(
            MitConfig::new()
                .with_in_channels(3)
                .with_dims(vec![64, 128, 320, 512])
                .with_depths(vec![3, 4, 6, 3]),
        )
    }

    /// The paper's model: CMX-B2.
    pub fn paper() -> Self {
        Self::b2()
    }

    /// A small CPU test config with the same layout.
    pub fn tiny() -> Self {
        Self::new(
            MitConfig::new()
                .with_in_channels(3)
                .with_dims(vec![16, 32, 64, 128])
                .with_heads(vec![1, 1, 2, 4])
                .with_depths(vec![1, 1, 1, 1]),
        )
        .with_embed_dim(64)
    }

    /// Builds the network.
    pub fn init(&self, device: &Device) -> Cmx {
        let dims = &self.mit.dims;
        Cmx {
            rgb: self.mit.init(device),
            x: self.mit.init(device),
            frm: dims.iter().map(|&d| Frm::new(d, device)).collect(),
            ffm: dims
                .iter()
                .zip(&self.mit.heads)
                .map(|(&d, &h)| Ffm::new(d, h, device))
                .collect(),
            decoder: MlpDecoderConfig::new(dims.clone())
                .with_embed_dim(self.embed_dim)
                .with_out_channels(self.modes)
                .init_token(device),
        }
    }
}

/// The CMX COT network.
#[derive(Module, Debug)]
pub struct Cmx {
    /// RGB branch stages.
    pub rgb: Vec<MitStage>,
    /// Depth branch stages.
    pub x: Vec<MitStage>,
    /// Rectification after each stage.
    pub frm: Vec<Frm>,
    /// Fusion of each stage.
    pub ffm: Vec<Ffm>,
    /// MLP decoder.
    pub decoder: TokenMlpDecoder,
}

impl Cmx {
    /// COT before the final ReLU, at the input's resolution.
    pub fn logits(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        let [_, _, h, w] = rgb.dims();
        if let Some(e) = input_error(h, w) {
            panic!("{e}");
        }
        let (mut r, mut x) = (
            rgb,
            Tensor::cat(vec![depth.clone(), depth.clone(), depth], 1),
        );
        let mut features = Vec::with_capacity(self.rgb.len());
        for i in 0..self.rgb.len() {
            (r, x) = self.frm[i].forward(self.rgb[i].forward(r), self.x[i].forward(x));
            features.push(self.ffm[i].forward(r.clone(), x.clone()));
        }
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
    fn b2_has_the_official_parameter_count() {
        // The official CMX (huaaaliu/RGBX_Semantic_Segmentation, models/builder.py with
        // backbone mit_b2, MLPDecoder of width 512, num_classes=1), counted in PyTorch by
        // scripts/reference/official_dformer_cmx.py: 66,561,417 learnable parameters.
        let count = learnable_parameters(&CmxConfig::b2().init(&Device::default()));
        assert_eq!(count, 66_561_417);
    }
}
