//! ONNX export of cotnav models for TensorRT, and its verification against an independent
//! runtime (ONNX Runtime).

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
