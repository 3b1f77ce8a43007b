//! Training, evaluation and the `cotnav` command line (DESIGN.md §Training, §CLI).

pub mod batch;
pub mod config;
pub mod loss;
pub mod metrics;
pub mod network;
pub mod step;
pub mod trainer;
