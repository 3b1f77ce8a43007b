//! What the `cotnav` and `train` binaries share: progress reports that work in a terminal and
//! under nohup, CI or a pipe alike, and a quiet end when a pipe closes early.

pub mod allocator;
pub mod keys;
pub mod pipe;
pub mod progress;
