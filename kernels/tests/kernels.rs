//! The kernels' tests, one module per kernel or reference, in one test binary (each test binary
//! links burn: one instead of seven saves that much disk and link time, twice over with the
//! LibTorch build of scripts/test-tch.sh).

mod common;

mod activation;
mod adamw;
mod attention;
mod batch_norm_grad;
mod conv_grad;
mod libtorch_cuda;
mod pytorch_reference;
mod resize;
