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

impl CotNetwork for crate::dformer::DFormer {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        self.forward(rgb, depth)
    }
}

impl CotNetwork for crate::cmx::Cmx {
    fn cot(&self, rgb: Tensor<4>, depth: Tensor<4>) -> Tensor<4> {
        self.forward(rgb, depth)
    }
}

/// ImageNet mean of R, G, B: the networks' RGB input is `(value / 255 - mean) / std`.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation of R, G, B.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// One of cotnav's COT networks, chosen by kind and size (a run's `model.kind`, `model.size`).
///
/// A run holds one network and moves it a handful of times, so the variants stay unboxed (burn's
/// `Module` derive has no `Box`), however large DFormer's inline stems make its variant.
#[allow(clippy::large_enum_variant)]
#[derive(burn::module::Module, Debug)]
pub enum Network {
    /// U-Net-ResNet baseline.
    UNet(crate::UNetResNet),
    /// AsymFormer-like network.
    AsymFormer(crate::asymformer::AsymFormer),
    /// DFormer.
    DFormer(crate::dformer::DFormer),
    /// CMX.
    Cmx(crate::cmx::Cmx),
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
        use crate::cmx::CmxConfig;
        use crate::dformer::DFormerConfig;
        use crate::{ModelKind, ModelSize, UNetResNetConfig};
        kind.check_size(size).ok()?;
        let asymformer =
            |c: AsymFormerConfig| Network::AsymFormer(c.with_modes(modes).init(device));
        let unet = |c: UNetResNetConfig| Network::UNet(c.with_modes(modes).init(device));
        let dformer = |c: DFormerConfig| Network::DFormer(c.with_modes(modes).init(device));
        let cmx = |c: CmxConfig| Network::Cmx(c.with_modes(modes).init(device));
        Some(match (kind, size) {
            (ModelKind::AsymFormer, ModelSize::Paper) => asymformer(AsymFormerConfig::b0_t()),
            (ModelKind::AsymFormer, _) => asymformer(AsymFormerConfig::tiny()),
            (ModelKind::DFormer, ModelSize::Paper) => dformer(DFormerConfig::large()),
            (ModelKind::DFormer, _) => dformer(DFormerConfig::tiny()),
            (ModelKind::Cmx, ModelSize::Paper) => cmx(CmxConfig::b2()),
            (ModelKind::Cmx, _) => cmx(CmxConfig::tiny()),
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
            Network::DFormer(m) => m.cot(rgb, depth),
            Network::Cmx(m) => m.cot(rgb, depth),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ModelKind, ModelSize};
    use burn::tensor::{Device, Distribution};

    #[test]
    fn every_tiny_cot_network_gives_non_negative_cot_per_mode_at_two_sizes() {
        let device = Device::default();
        for kind in ModelKind::COT_NETWORKS {
            let model = Network::new(kind, ModelSize::Tiny, 2, &device).unwrap();
            for (h, w) in [(64, 96), (96, 64)] {
                let rgb = Tensor::random([2, 3, h, w], Distribution::Normal(0.0, 1.0), &device);
                let depth = Tensor::random([2, 1, h, w], Distribution::Uniform(0.0, 1.0), &device);
                let cot = model.cot(rgb, depth);
                assert_eq!(cot.dims(), [2, 2, h, w], "{kind:?}");
                assert!(cot.min().into_scalar::<f32>() >= 0.0, "{kind:?}");
            }
        }
    }
}
