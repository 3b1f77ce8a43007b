//! Decoders: turn an encoder's feature maps into a full-resolution feature map.

pub mod mlp;
pub mod transposed;
pub mod unet;
