//! Training kernels of cotnav (docs/design-changes.md, issue 15): the operations that dominate a training step
//! of the paper's networks (§III-E) — 2-D convolution with its input and weight gradients, batch
//! normalisation in training and evaluation, and the AdamW update — as burn backend extensions,
//! so each backend runs its fastest kernel: flex an im2col + GEMM convolution, LibTorch ATen's
//! native kernels, every other backend (the ONNX exporter's capture backend among them) burn's
//! own operations.

// burn deprecates burn-tch in favour of CubeCL, but LibTorch is cotnav's GPU and fast CPU path
// (CubeCL's backends cannot build offline); every extension trait names it.
#![cfg_attr(feature = "tch", allow(deprecated))]

pub mod adamw;
pub mod batch_norm;
pub mod conv;
pub mod flex;
#[cfg(feature = "tch")]
pub mod libtorch;
pub mod modules;

pub use adamw::{AdamWKernels, FusedAdamW};
pub use batch_norm::{batch_norm_eval, batch_norm_train, BatchNormKernels};
pub use conv::{conv2d, ConvKernels};
pub use modules::{BatchNorm, Conv2d};
