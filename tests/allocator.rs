//! The binaries' allocator keeps the memory it frees: a short `cotnav bench train` on flex
//! faults in a fraction of the pages of the same run with mimalloc's default purge delay
//! (`MIMALLOC_PURGE_DELAY=10`, which also shows the variable overrides the binaries' choice).
//! One test alone in this binary: the fault count is of all the children it waited for.

use std::process::Command;

/// The minor page faults of this process's children so far.
fn children_minor_faults() -> i64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage fills the struct it is given.
    let usage = unsafe {
        assert_eq!(
            libc::getrusage(libc::RUSAGE_CHILDREN, usage.as_mut_ptr()),
            0
        );
        usage.assume_init()
    };
    usage.ru_minflt
}

/// The page faults of five training steps (two of warm-up) of the tiny U-Net on flex,
/// `purge_delay` the environment's `MIMALLOC_PURGE_DELAY` if any.
fn faults_of_a_bench(purge_delay: Option<&str>) -> i64 {
    let mut bench = Command::new(env!("CARGO_BIN_EXE_cotnav"));
    bench.args([
        "bench",
        "train",
        "--backend",
        "flex",
        "--model",
        "unet-resnet",
        "--size",
        "tiny",
        "--steps",
        "1",
        "--rounds",
        "1",
        "--no-pytorch",
    ]);
    match purge_delay {
        Some(delay) => bench.env("MIMALLOC_PURGE_DELAY", delay),
        None => bench.env_remove("MIMALLOC_PURGE_DELAY"),
    };
    let before = children_minor_faults();
    let output = bench.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    children_minor_faults() - before
}

#[test]
fn freed_memory_is_kept_for_the_next_allocation() {
    // Transparent huge pages off for the children (they inherit it), so a fault is one 4 KiB
    // page whatever the machine's THP setting: under `always`, both runs would fault in 2 MiB
    // at a time and the start-up's fixed faults would hide the difference.
    // SAFETY: prctl with integer arguments only.
    assert_eq!(
        unsafe { libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0) },
        0
    );
    let default = faults_of_a_bench(Some("10"));
    let kept = faults_of_a_bench(None);
    // Kept, the faults are the first touch of the working set (about 120 000 pages); mimalloc's
    // default faults most of it in again every step.
    assert!(
        kept * 3 < default,
        "{kept} page faults with freed memory kept, {default} with mimalloc's default"
    );
}
