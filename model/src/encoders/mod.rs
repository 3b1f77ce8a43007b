//! Encoders: backbones that report their output channels so any decoder fits them.

pub mod resnet;
