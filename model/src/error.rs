//! Errors of model construction, inputs and weight import.

use std::path::PathBuf;

/// What went wrong building, running or loading a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// An input whose size the network cannot take.
    #[error("input of {height}x{width} (height x width): {expected}")]
    InputSize {
        /// Input height.
        height: usize,
        /// Input width.
        width: usize,
        /// What the network needs.
        expected: String,
    },
    /// A weight file that cannot be read or does not fit the model.
    #[error("{}: {message}", path.display())]
    Weights {
        /// The weight file.
        path: PathBuf,
        /// What did not fit.
        message: String,
    },
}
