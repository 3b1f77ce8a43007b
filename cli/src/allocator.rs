//! The binaries' memory allocator: mimalloc, told to keep the memory it frees for the next
//! allocation. A training step allocates and frees tensors of the same sizes every step; glibc's
//! malloc hands each large block back to the kernel and maps a fresh one for the next, and
//! mimalloc's default returns freed memory after 10 ms, so each new tensor paid page faults and
//! the kernel's zeroing (a 7-step `cotnav bench train` of U-Net tiny on flex: 314 000 faults
//! with glibc, 1 039 000 with mimalloc's default, 125 000 with freed memory kept, which is the
//! first touch of its working set, all with 4 KiB pages; where the kernel gives mimalloc
//! transparent huge pages, about 700). Memory stays with the process until it exits, as
//! PyTorch's caching allocator keeps it on a GPU.
//!
//! LibTorch (and every other C or C++ library) allocates through glibc's malloc, which is told
//! the same: blocks up to its largest mmap threshold come from the heap, and the heap's top is
//! not handed back. Without that, U-Net tiny's training step on tch took 216 ms instead of 170
//! ms, its forward and AdamW phases most of the difference.

use libmimalloc_sys::{mi_option_set, mi_option_t};

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc 3's `mi_option_purge_delay` (the 16th of `mi_option_e` in its `mimalloc.h`; the sys
/// crate names no constant for it): how many milliseconds freed memory waits before it is
/// returned to the OS, -1 for never. `tests/allocator.rs` checks what it does.
const PURGE_DELAY: mi_option_t = 15;

/// Keeps the memory the process frees for its next allocations instead of returning it to the
/// OS, unless `MIMALLOC_PURGE_DELAY` chooses otherwise for mimalloc (it reads it at start-up),
/// or `GLIBC_TUNABLES`, `MALLOC_MMAP_THRESHOLD_` or `MALLOC_TRIM_THRESHOLD_` for glibc's
/// malloc; the binaries call it first thing in `main`.
pub fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: sets one of mimalloc's options, an integer it reads when it next purges.
        unsafe { mi_option_set(PURGE_DELAY, -1) }
    }
    if GLIBC_VARIABLES
        .iter()
        .all(|v| std::env::var_os(v).is_none())
    {
        keep_freed_c_memory();
    }
}

/// The environment variables by which a user sets glibc's malloc, which then is left alone.
const GLIBC_VARIABLES: [&str; 3] = [
    "GLIBC_TUNABLES",
    "MALLOC_MMAP_THRESHOLD_",
    "MALLOC_TRIM_THRESHOLD_",
];

/// The mmap threshold: 32 MiB, the ceiling glibc's own dynamic threshold rises to on 64-bit
/// systems (`DEFAULT_MMAP_THRESHOLD_MAX`). U-Net paper's tch step (batch 4 at 128x160) took
/// 355 ms with it and 379 ms with 1 GiB (417 ms with glibc's defaults).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MMAP_THRESHOLD_MAX: libc::c_int = 32 << 20;

/// Tells glibc's malloc to serve blocks up to [`MMAP_THRESHOLD_MAX`] from its heap and never
/// to trim the heap's top; whether it took both settings.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_c_memory() -> bool {
    // SAFETY: mallopt sets two of malloc's integer parameters, in range, and takes effect for
    // the allocations after it.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX) == 1
    }
}

/// Another C library's malloc is left as it is.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_c_memory() -> bool {
    false
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use std::process::Command;

    /// The variable that makes [`touch_twice`] the child of [`faults_of_a_second_touch`].
    const CHILD: &str = "COTNAV_MALLOC_CHILD";

    /// The minor page faults of this process so far.
    fn minor_faults() -> i64 {
        let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
        // SAFETY: getrusage fills the struct it is given.
        unsafe {
            assert_eq!(libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()), 0);
            usage.assume_init().ru_minflt
        }
    }

    /// In the child: allocates 16 MiB from glibc's malloc, touches every page, frees it, and
    /// prints the faults of doing that again, after [`super::keep_freed_c_memory`] where the
    /// parent asks.
    #[test]
    fn touch_twice() {
        let Some(mode) = std::env::var_os(CHILD) else {
            return;
        };
        // SAFETY: prctl with integer arguments; mallopt as in keep_freed_c_memory.
        unsafe { assert_eq!(libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0), 0) };
        if mode == "keep" {
            assert!(super::keep_freed_c_memory());
        }
        const SIZE: usize = 16 << 20;
        let touch = || {
            // SAFETY: a block of SIZE bytes, written within its bounds, then freed.
            unsafe {
                let block = libc::malloc(SIZE).cast::<u8>();
                assert!(!block.is_null());
                for offset in (0..SIZE).step_by(4096) {
                    block.add(offset).write_volatile(1);
                }
                libc::free(block.cast());
            }
        };
        touch();
        let before = minor_faults();
        touch();
        println!("faults {}", minor_faults() - before);
    }

    /// The faults of the child's second touch, `mode` "keep" or "default".
    fn faults_of_a_second_touch(mode: &str) -> i64 {
        let mut child = Command::new(std::env::current_exe().unwrap());
        child
            .args(["--exact", "allocator::tests::touch_twice", "--nocapture"])
            .env(CHILD, mode);
        for variable in super::GLIBC_VARIABLES {
            child.env_remove(variable);
        }
        let output = child.output().unwrap();
        let printed = String::from_utf8_lossy(&output.stdout);
        assert!(output.status.success(), "{printed}");
        printed
            .lines()
            .find_map(|l| l.strip_prefix("faults "))
            .unwrap_or_else(|| panic!("no faults line in {printed}"))
            .parse()
            .unwrap()
    }

    #[test]
    fn freed_c_memory_is_kept_for_the_next_allocation() {
        // 16 MiB is 4096 pages: with glibc's defaults the block goes back to the kernel on
        // free and every page faults again; kept, none of them does.
        let (default, kept) = (
            faults_of_a_second_touch("default"),
            faults_of_a_second_touch("keep"),
        );
        assert!(
            default > 3000 && kept < 100,
            "second touch of 16 MiB: {default} faults with glibc's defaults, {kept} kept"
        );
    }
}
