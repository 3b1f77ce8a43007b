//! Decoders: turn an encoder's feature maps into a full-resolution feature map.

pub mod ham;
pub mod mlp;
pub mod transposed;
pub mod unet;

/// Batch-norm epsilon of the DFormer and CMX heads: their official builders set every head norm
/// to the config's `bn_eps` (1e-3).
pub const DECODER_BN_EPS: f64 = 1e-3;
