//! The end-to-end tests of the `cotnav` and `train` command lines, one module per command or
//! promise, in one test binary: each test binary links the whole workspace (a few hundred MB in
//! a release build), so one binary instead of fifteen saves that much disk and link time.
//! `cargo test --release -p cotnav-cli --test end_to_end fuzz::` runs one module.

mod common;

mod allocator;
mod bench;
mod confidence_ablation;
mod cuda_check;
mod fuzz;
mod ingest;
mod kill;
mod label;
mod map_plan;
mod models;
mod outputs;
mod prune_target;
mod run;
mod suite;
mod synth_check;
mod threads;
mod train;
