//! What the `cotnav` and `train` binaries share: progress reports that work in a terminal and
//! under nohup, CI or a pipe alike.

pub mod keys;
pub mod progress;
