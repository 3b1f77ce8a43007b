//! Training, evaluation and the `cotnav` command line (docs/architecture.md §Training, §CLI).
//!
//! # Example
//!
//! A run's config from TOML with a `--set` override on top; every key not given takes its
//! default, and a misspelt key is refused with its path:
//! ```
//! use cotnav_train::config::TrainConfig;
//! let text = "height = 32\nwidth = 64\n[data]\nlabel_set = \"sl\"\n[optim]\nsteps = 2\n";
//! let config = TrainConfig::parse(text, "run.toml", &["optim.lr=0.01".into()]).unwrap();
//! assert_eq!((config.height, config.width, config.optim.steps), (32, 64, Some(2)));
//! assert_eq!(config.optim.lr, 0.01);
//! let err = TrainConfig::parse(text, "run.toml", &["optim.step=3".into()]).unwrap_err();
//! assert!(err.to_string().starts_with("--set optim.step: unknown field"), "{err}");
//! ```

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
pub mod reference_scripts;
pub mod report;
pub mod samples;
pub mod sources;
pub mod split;
pub mod step;
pub mod suite;
pub mod summary;
pub mod terrain_error;
pub mod trainer;
pub mod training_loop;

pub use error::{Result, TrainError};
