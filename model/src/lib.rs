//! Neural networks of cotnav (paper §III-E/F): the U-Net-ResNet baseline with
//! segmentation_models_pytorch's layer layout, and its parts. Models take `rgb [B,3,H,W]`
//! (ImageNet-normalised) and `depth [B,1,H,W]` (metres / max depth) and return `cot [B,1,H,W]`
//! through a final ReLU (COT is unbounded above and never negative).

pub mod asymformer;
pub mod autoencoder;
pub mod bench;
pub mod blocks;
pub mod decoders;
pub mod encoders;
pub mod error;
pub mod fusion;
pub mod heads;
pub mod kind;
pub mod network;
pub mod params;
pub mod unet_resnet;
pub mod weights;

pub use error::ModelError;
pub use kind::{ModelKind, ModelSize};
pub use network::{CotNetwork, Network, IMAGENET_MEAN, IMAGENET_STD};
pub use unet_resnet::{UNetResNet, UNetResNetConfig};
