//! What can go wrong writing a label set.

use crate::LabelSet;
use cotnav_data::DataError;

/// An error of the labeller.
#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    /// A dataset file could not be read or written, or is not what dataset v1 expects.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The label set is not made from geometry and masks alone.
    #[error(
        "label set `{set}` comes from a trained autoencoder: run `cotnav confidence`, not `cotnav label`"
    )]
    NeedsModel {
        /// The label set asked for.
        set: LabelSet,
    },
    /// A label parameter outside the range it can take for this dataset.
    #[error("label parameter `{field}` = {given}: expected {expected}")]
    Param {
        /// The parameter's key.
        field: &'static str,
        /// The value given.
        given: f64,
        /// What it can be.
        expected: String,
    },
}

/// The labeller's result.
pub type Result<T> = std::result::Result<T, LabelError>;
