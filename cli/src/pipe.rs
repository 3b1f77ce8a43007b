//! Output into a pipe that closes early (`cotnav plan MAP ... | head -1`): the process ends
//! quietly, as Unix tools do, instead of panicking in `println!` on the broken pipe.

/// Restores the default action of SIGPIPE (the Rust runtime ignores it, which turns every
/// write to a closed pipe into an error and `println!` into a panic).
pub fn end_quietly_on_broken_pipe() {
    // SAFETY: called first thing in main, before any thread starts; setting a signal's action to
    // its default touches no Rust state.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
