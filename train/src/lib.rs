//! Training, evaluation and the `cotnav` command line (DESIGN.md §Training, §CLI).

pub mod loss;
pub mod metrics;
