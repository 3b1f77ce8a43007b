//! Scaled dot-product attention, `softmax(q kᵀ · scale) v`, as a backend-extension operation:
//! LibTorch runs ATen's fused `scaled_dot_product_attention` (on the CPU a flash-attention
//! kernel that never holds the whole score matrix; the official AsymFormer calls the same
//! function), flex burn's matmuls around cotnav's eight-lane softmax (`activation`), every
//! other backend burn's own matmul, softmax and matmul. Training
//! (autodiff) and the ONNX exporter's capture backend keep the three operations, so gradients
//! come from burn's autodiff and the exported graph is MatMul, Mul, Softmax, MatMul.

use crate::activation::ActivationKernels;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Capture, Flex};
use burn::tensor::Tensor;

/// The attention kernel of one backend. The default body is burn's matmuls around the
/// backend's softmax kernel (`ActivationKernels::softmax_last`).
#[backend_extension(Autodiff, Flex, LibTorch: cfg(feature = "tch"), Capture)]
pub trait AttentionKernels: ActivationKernels {
    /// `softmax(query keyᵀ · scale) value` over the last axis of the scores, for `query [b, h,
    /// n, d]`, `key [b, h, m, d]` and `value [b, h, m, e]`; `[b, h, n, e]`.
    fn scaled_dot_product_attention(
        query: FloatTensor<Self>,
        key: FloatTensor<Self>,
        value: FloatTensor<Self>,
        scale: f64,
    ) -> FloatTensor<Self> {
        let scores = Self::float_matmul(query, Self::float_swap_dims(key, 2, 3));
        Self::float_matmul(Self::softmax_last(scores, scale), value)
    }
}

impl AttentionKernels for Capture {}

impl AttentionKernels for Flex {}

impl<B: AttentionKernels, C: CheckpointStrategy> AttentionKernels for Autodiff<B, C> {}

/// Scaled dot-product attention of `query [b, h, n, d]`, `key [b, h, m, d]` and `value [b, h,
/// m, e]` through the backend's [`AttentionKernels`]: `softmax(query keyᵀ · scale) value`,
/// `[b, h, n, e]`.
pub fn attention(query: Tensor<4>, key: Tensor<4>, value: Tensor<4>, scale: f64) -> Tensor<4> {
    Tensor::from_dispatch(
        <burn::backend::Dispatch as AttentionKernels>::scaled_dot_product_attention(
            query.into_dispatch(),
            key.into_dispatch(),
            value.into_dispatch(),
            scale,
        ),
    )
}
