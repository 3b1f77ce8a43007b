//! Training kernels of cotnav (docs/design-changes.md, issue 15): the operations that dominate a training step
//! of the paper's networks (§III-E) — 2-D convolution with its input and weight gradients, batch
//! normalisation in training and evaluation, and the AdamW update — and the scaled dot-product
//! attention, GELU and softmax of the transformer encoders, the ReLU, and the bilinear resampling of their
//! decoders, as burn backend extensions,
//! so each backend runs its fastest kernel: flex an im2col + GEMM convolution, LibTorch ATen's
//! native kernels, every other backend (the ONNX exporter's capture backend among them) burn's
//! own operations.
//!
//! # Example
//!
//! The kernels' convolution gives burn's result on any backend:
//! ```
//! use burn::tensor::module::conv2d as burn_conv2d;
//! use burn::tensor::ops::ConvOptions;
//! use burn::tensor::{Device, Distribution, Tensor};
//! let device = Device::default();
//! let x = Tensor::<4>::random([2, 3, 9, 11], Distribution::Normal(0.0, 1.0), &device);
//! let w = Tensor::<4>::random([4, 3, 3, 3], Distribution::Normal(0.0, 1.0), &device);
//! let options = ConvOptions::new([2, 1], [1, 1], [1, 1], 1);
//! let ours = cotnav_kernels::conv2d(x.clone(), w.clone(), None, options.clone());
//! let burns = burn_conv2d(x, w, None, options);
//! assert_eq!(ours.dims(), [2, 4, 5, 11]);
//! let diff = (ours - burns).abs().max().into_scalar::<f32>();
//! assert!(diff < 1e-4, "{diff}");
//! ```

// burn deprecates burn-tch in favour of CubeCL, but LibTorch is cotnav's GPU and fast CPU path
// (CubeCL's backends cannot build offline); every extension trait names it.
#![cfg_attr(feature = "tch", allow(deprecated))]

pub mod activation;
pub mod adamw;
pub mod attention;
pub mod batch_norm;
pub mod conv;
pub mod flex;
#[cfg(feature = "tch")]
pub mod libtorch;
pub mod modules;
pub mod resize;

pub use activation::{gelu, relu, softmax_last, ActivationKernels};
pub use adamw::{AdamWKernels, FusedAdamW};
pub use attention::{attention, AttentionKernels};
pub use batch_norm::{batch_norm_eval, batch_norm_train, BatchNormKernels};
pub use conv::{conv2d, ConvKernels};
pub use modules::{BatchNorm, Conv2d};
pub use resize::{resize_bilinear, ResizeKernels};
