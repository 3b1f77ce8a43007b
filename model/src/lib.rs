//! Neural networks of cotnav (paper §III-E/F): the U-Net-ResNet baseline with
//! segmentation_models_pytorch's layer layout, and its parts. Models take `rgb [B,3,H,W]`
//! (ImageNet-normalised) and `depth [B,1,H,W]` (metres / max depth) and return `cot [B,1,H,W]`
//! through a final ReLU (COT is unbounded above and never negative).
//!
//! # Example
//!
//! A network by its typed kind and size, as configs and the command line name it:
//! ```
//! use burn::tensor::{Device, Tensor};
//! use cotnav_model::{CotNetwork, ModelKind, ModelSize, Network};
//! let device = Device::default();
//! let kind: ModelKind = "unet-resnet".parse().unwrap();
//! let network = Network::new(kind, ModelSize::Small, 1, &device).unwrap();
//! let rgb = Tensor::<4>::zeros([1, 3, 32, 64], &device);
//! let depth = Tensor::<4>::zeros([1, 1, 32, 64], &device);
//! let cot = network.cot(rgb, depth);
//! assert_eq!(cot.dims(), [1, 1, 32, 64]);
//! assert!(cot.min().into_scalar::<f32>() >= 0.0);
//! ```

pub mod asymformer;
pub mod autoencoder;
pub mod bench;
pub mod blocks;
pub mod cmx;
pub mod decoders;
pub mod dformer;
pub mod encoders;
pub mod error;
pub mod fusion;
pub mod heads;
pub mod kind;
pub mod light;
pub mod network;
pub mod params;
pub mod unet_resnet;
pub mod weights;

pub use error::ModelError;
pub use kind::{ModelKind, ModelSize};
pub use light::InputLight;
pub use network::{CotNetwork, Network, IMAGENET_MEAN, IMAGENET_STD};
pub use unet_resnet::{UNetResNet, UNetResNetConfig};
