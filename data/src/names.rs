//! The error of reading a paper concept's name (a label set, a mask source, a world preset)
//! that is not one cotnav knows.

/// A name that is not one of the values its kind has.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{given}`; expected {expected}")]
pub struct UnknownName {
    /// What was named: `label set`, `mask source`, `preset`.
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The names there are, as a phrase (`sl, sl-sam, un-sam or c-sam`).
    pub expected: &'static str,
}
