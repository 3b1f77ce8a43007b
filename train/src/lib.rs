//! Training, evaluation and the `cotnav` command line (DESIGN.md §Training, §CLI).

pub mod ablation;
pub mod augment;
pub mod backend;
pub mod batch;
pub mod bench;
pub mod checkpoint;
pub mod confidence;
pub mod config;
pub mod error;
pub mod evaluate;
pub mod event_log;
pub mod loader;
pub mod loss;
pub mod metrics;
pub mod network;
pub mod predict;
pub mod report;
pub mod samples;
pub mod sources;
pub mod split;
pub mod step;
pub mod suite;
pub mod summary;
pub mod terrain_error;
pub mod trainer;

pub use error::{Result, TrainError};
