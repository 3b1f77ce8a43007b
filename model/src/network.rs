//! What every COT network offers the training loop: COT from RGB and depth.

use burn::tensor::Tensor;

/// A network predicting COT `[B, M, H, W]` (a channel per locomotion mode) from `rgb [B, 3, H, W]` (ImageNet-normalised) and
/// `depth [B, 1, H, W]` (metres / max depth).
pub trait CotNetwork {
    /// Predicted COT, non-negative.
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4>;
}

impl CotNetwork for crate::UNetResNet {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        self.forward(rgb, depth)
    }
}

impl CotNetwork for crate::asymformer::AsymFormer {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        self.forward(rgb, depth)
    }
}

/// ImageNet mean of R, G, B: the networks' RGB input is `(value / 255 - mean) / std`.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation of R, G, B.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// One of cotnav's COT networks, chosen by kind and size (a run's `model.kind`, `model.size`).
#[derive(burn::module::Module, Debug)]
pub enum Network {
    /// U-Net-ResNet baseline.
    UNet(crate::UNetResNet),
    /// AsymFormer-like network.
    AsymFormer(crate::asymformer::AsymFormer),
}

impl Network {
    /// A freshly initialised network of `kind` and `size` with one COT channel per mode of
    /// `modes`; `None` for the autoencoder (not a COT network) and for a size the kind does not
    /// have.
    pub fn new(
        kind: crate::ModelKind,
        size: crate::ModelSize,
        modes: usize,
        device: &burn::tensor::Device,
    ) -> Option<Self> {
        use crate::asymformer::AsymFormerConfig;
        use crate::{ModelKind, ModelSize, UNetResNetConfig};
        kind.check_size(size).ok()?;
        let asymformer =
            |c: AsymFormerConfig| Network::AsymFormer(c.with_modes(modes).init(device));
        let unet = |c: UNetResNetConfig| Network::UNet(c.with_modes(modes).init(device));
        Some(match (kind, size) {
            (ModelKind::AsymFormer, ModelSize::Paper) => asymformer(AsymFormerConfig::b0_t()),
            (ModelKind::AsymFormer, _) => asymformer(AsymFormerConfig::tiny()),
            (ModelKind::NestedAutoencoder, _) => return None,
            (_, ModelSize::Paper) => unet(UNetResNetConfig::paper()),
            (_, ModelSize::Small) => unet(UNetResNetConfig::small()),
            (_, ModelSize::Tiny) => unet(UNetResNetConfig::tiny()),
        })
    }
}

impl CotNetwork for Network {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        match self {
            Network::UNet(m) => m.cot(rgb, depth),
            Network::AsymFormer(m) => m.cot(rgb, depth),
        }
    }
}
