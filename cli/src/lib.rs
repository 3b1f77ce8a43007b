//! What the `cotnav` and `train` binaries share: progress reports that work in a terminal and
//! under nohup, CI or a pipe alike, a quiet end when a pipe closes early, and their allocator.

pub mod allocator;
pub mod keys;
pub mod pipe;
pub mod progress;
