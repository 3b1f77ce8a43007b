//! ONNX export of cotnav models for TensorRT, and its verification against an independent
//! runtime (ONNX Runtime).
//!
//! # Example
//!
//! A 1x1 convolution exported as an ONNX graph with a symbolic batch axis:
//! ```
//! use burn::nn::conv::Conv2dConfig;
//! use burn::tensor::Device;
//! use cotnav_export::{export, ExportSpec};
//! let conv = Conv2dConfig::new([4, 1], [1, 1]).init(&Device::default());
//! let spec = ExportSpec {
//!     inputs: vec![("rgbd".into(), [1, 4, 8, 8])],
//!     outputs: vec!["cot".into()],
//!     dynamic_batch: true,
//!     metadata: vec![("model_kind".into(), "example".into())],
//! };
//! let model = export(&conv, &spec, &|m, x| vec![m.forward(x[0].clone())]).unwrap();
//! assert!(model.op_types.iter().any(|op| op == "Conv"), "{:?}", model.op_types);
//! assert_eq!(model.output_shapes, vec![vec![2, 1, 8, 8]]);
//! ```

pub mod capture;
pub mod error;
pub mod exporter;
pub mod lowering;
pub mod networks;
pub mod proto;
pub mod tensorrt;
pub mod verify;

pub use error::ExportError;
pub use exporter::{export, ExportSpec, OnnxModel};
