//! Encoders: backbones that report their output channels so any decoder fits them.

pub mod convnext;
pub mod dformer;
pub mod mit;
pub mod resnet;
