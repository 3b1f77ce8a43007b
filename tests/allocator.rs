//! The binaries' allocator keeps the memory it frees: a short `cotnav bench train` on flex
//! faults in a fraction of the pages of the same run with mimalloc returning freed memory to the
//! OS at once (`MIMALLOC_PURGE_DELAY=0`, which also shows the variable overrides the binaries'
//! choice). mimalloc's default delay (10 ms) is no reference: how often it purges depends on how
//! fast the steps run, and its faults fell from 6x to 2.6x the kept run's as flex got faster.
//! Each run's faults are its own (`wait4` on its pid), whatever else the test binary runs.

use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};

/// Waits for the child `pid` and returns whether it exited with status 0 and its minor page
/// faults.
fn wait_with_minor_faults(pid: u32) -> (bool, i64) {
    let mut status = 0;
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: wait4 reaps the child it is given and fills the status and the struct.
    let usage = unsafe {
        assert_eq!(
            libc::wait4(pid as libc::pid_t, &mut status, 0, usage.as_mut_ptr()),
            pid as libc::pid_t
        );
        usage.assume_init()
    };
    (
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        usage.ru_minflt,
    )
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
    // Transparent huge pages off for the child, so a fault is one 4 KiB page whatever the
    // machine's THP setting: under `always`, both runs would fault in 2 MiB at a time and the
    // start-up's fixed faults would hide the difference.
    // SAFETY: between fork and exec the closure makes one system call with integer arguments.
    unsafe {
        bench.pre_exec(|| match libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0) {
            0 => Ok(()),
            _ => Err(std::io::Error::last_os_error()),
        });
    }
    // Its output goes to a file, read only if it fails: an unread pipe could fill and block it.
    let mut log = tempfile::tempfile().unwrap();
    #[expect(
        clippy::zombie_processes,
        reason = "wait4 reaps it, to read its own usage"
    )]
    let child = bench
        .stdout(Stdio::null())
        .stderr(log.try_clone().unwrap())
        .spawn()
        .unwrap();
    let (succeeded, faults) = wait_with_minor_faults(child.id());
    if !succeeded {
        let mut printed = String::new();
        log.seek(SeekFrom::Start(0)).unwrap();
        log.read_to_string(&mut printed).unwrap();
        panic!("cotnav bench train failed (purge delay {purge_delay:?}):\n{printed}");
    }
    faults
}

#[test]
fn freed_memory_is_kept_for_the_next_allocation() {
    let default = faults_of_a_bench(Some("0"));
    let kept = faults_of_a_bench(None);
    // Kept, the faults are the first touch of the working set (about 120 000 pages); purged at
    // once, most of it is faulted in again every step (about 520 000, 2 cores).
    assert!(
        kept * 3 < default,
        "{kept} page faults with freed memory kept, {default} with mimalloc's default"
    );
}
