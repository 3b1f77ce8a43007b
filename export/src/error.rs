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
}
