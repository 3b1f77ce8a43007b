//! Why an export failed.

/// An export failure, naming what could not be done and where.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The forward pass could not be recorded.
    #[error("capture failed: {0}")]
    Capture(String),
    /// An operation has no ONNX lowering.
    #[error("operation {index} ({op}) cannot be lowered to ONNX: {reason}")]
    Unsupported {
        /// Position in the captured graph.
        index: usize,
        /// burn's name of the operation.
        op: String,
        /// What is missing.
        reason: String,
    },
    /// The model could not be serialised.
    #[error("ONNX serialisation failed: {0}")]
    Serialization(String),
    /// The ONNX checker or ONNX Runtime could not run the file.
    #[error("{0}")]
    Runtime(String),
    /// ONNX Runtime's outputs do not match burn's.
    #[error("{0}")]
    Mismatch(String),
}
