//! What every COT network offers the training loop: COT from RGB and depth.

use burn::tensor::Tensor;

/// A network predicting COT `[B, 1, H, W]` from `rgb [B, 3, H, W]` (ImageNet-normalised) and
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
