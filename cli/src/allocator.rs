//! The binaries' memory allocator: mimalloc, told to keep the memory it frees for the next
//! allocation. A training step allocates and frees tensors of the same sizes every step; glibc's
//! malloc hands each large block back to the kernel and maps a fresh one for the next, and
//! mimalloc's default returns freed memory after 10 ms, so each new tensor paid page faults and
//! the kernel's zeroing (a 7-step `cotnav bench train` of U-Net tiny on flex: 314 000 faults
//! with glibc, 1 039 000 with mimalloc's default, 125 000 with freed memory kept, which is the
//! first touch of its working set, all with 4 KiB pages; where the kernel gives mimalloc
//! transparent huge pages, about 700). Memory stays with the process until it exits, as
//! PyTorch's caching allocator keeps it on a GPU.

use libmimalloc_sys::{mi_option_set, mi_option_t};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc 3's `mi_option_purge_delay` (the 16th of `mi_option_e` in its `mimalloc.h`; the sys
/// crate names no constant for it): how many milliseconds freed memory waits before it is
/// returned to the OS, -1 for never. `tests/allocator.rs` checks what it does.
const PURGE_DELAY: mi_option_t = 15;

/// Keeps the memory the process frees for its next allocations instead of returning it to the
/// OS, unless `MIMALLOC_PURGE_DELAY` chooses otherwise (mimalloc reads it at start-up); the
/// binaries call it first thing in `main`.
pub fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: sets one of mimalloc's options, an integer it reads when it next purges.
        unsafe { mi_option_set(PURGE_DELAY, -1) }
    }
}
