//! Errors of model construction, inputs and weight import.

use crate::{ModelKind, ModelSize};
use std::path::PathBuf;

/// What went wrong building, running or loading a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A name that is not a network or a size.
    #[error("unknown {what} `{given}`; expected {expected}")]
    UnknownName {
        /// `model` or `size`.
        what: &'static str,
        /// The name given.
        given: String,
        /// The names there are.
        expected: &'static str,
    },
    /// A size the network does not come in.
    #[error("`{size}`; expected {} for {kind}", kind.sizes().iter().map(|s| s.name()).collect::<Vec<_>>().join(", "))]
    Size {
        /// The network.
        kind: ModelKind,
        /// The size asked for.
        size: ModelSize,
    },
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
