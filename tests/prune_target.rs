//! scripts/prune-target.sh, which `.ci/run` runs on its cached target folders: of a target
//! folder's executables it removes the older builds of each name, those of targets the
//! workspace no longer has, and the half-written links, and keeps the newest build, the
//! binaries copied up to release/, and everything else, in every profile's folder.

use crate::common::repo;
use std::fs::{File, FileTimes};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, SystemTime};

/// Writes `bytes` bytes at `path`, executable when `executable`, last modified `age` ago.
fn file(path: &Path, bytes: usize, executable: bool, age: Duration) {
    std::fs::write(path, vec![0u8; bytes]).unwrap();
    let mode = if executable { 0o755 } else { 0o644 };
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
    let modified = SystemTime::now() - age;
    File::options()
        .write(true)
        .open(path)
        .unwrap()
        .set_times(FileTimes::new().set_modified(modified))
        .unwrap();
}

#[test]
fn older_builds_and_dead_links_go_the_newest_and_the_copied_binaries_stay() {
    let target = tempfile::tempdir().unwrap();
    let deps = target.path().join("release/deps");
    std::fs::create_dir_all(&deps).unwrap();
    let hour = Duration::from_secs(3600);
    let mib = 1 << 20;
    // (name, bytes, executable, last modified this long ago)
    let files = [
        // Three builds of one test, the newest to stay.
        ("end_to_end-00000000000000a1", mib, true, 3 * hour),
        ("end_to_end-00000000000000a2", mib, true, 2 * hour),
        ("end_to_end-00000000000000a3", mib, true, hour),
        // The binary cargo copies up to release/ (hard-linked below, so two links), older than
        // the stale build of the same name beside it, and its own unit tests, the newest of
        // that name's single links.
        ("cotnav-00000000000000b1", mib, true, 5 * hour),
        ("cotnav-00000000000000b2", mib, true, 4 * hour),
        ("cotnav-00000000000000b3", mib, true, 3 * hour),
        // Not executables of a build: libraries, a dep-info file.
        ("libcotnav_data-00000000000000c1.rlib", 10, false, 9 * hour),
        ("libcotnav_data-00000000000000c2.rlib", 10, false, hour),
        ("end_to_end-00000000000000a1.d", 10, false, 3 * hour),
        // A test file that is no longer a target (merged into another).
        ("fuzz-00000000000000e1", mib, true, hour),
        // A link killed two hours ago, and one under way.
        ("train-00000000000000d1.tmpX1y2Z3", mib, true, 2 * hour),
        (
            "train-00000000000000d2.tmpA4b5C6",
            mib,
            true,
            Duration::ZERO,
        ),
    ];
    for (name, bytes, executable, age) in files {
        file(&deps.join(name), bytes, executable, age);
    }
    // The LibTorch tests' own profile (scripts/test-tch.sh): an older build of its one test.
    let profile_deps = target.path().join("tch-test/deps");
    std::fs::create_dir_all(&profile_deps).unwrap();
    for (name, age) in [
        ("kernels-00000000000000f1", 2 * hour),
        ("kernels-00000000000000f2", hour),
    ] {
        file(&profile_deps.join(name), mib, true, age);
    }
    std::fs::hard_link(
        deps.join("cotnav-00000000000000b1"),
        target.path().join("release/cotnav"),
    )
    .unwrap();

    let output = Command::new("bash")
        .arg(repo().join("scripts/prune-target.sh"))
        .arg(target.path())
        .output()
        .unwrap();
    let printed = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{printed}");
    assert!(
        printed.contains("removed 5 stale executables (5 MiB)"),
        "{printed}"
    );
    let mut left: Vec<String> = std::fs::read_dir(&deps)
        .unwrap()
        .map(|entry| entry.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(
        left,
        [
            "cotnav-00000000000000b1",
            "cotnav-00000000000000b3",
            "end_to_end-00000000000000a1.d",
            "end_to_end-00000000000000a3",
            "libcotnav_data-00000000000000c1.rlib",
            "libcotnav_data-00000000000000c2.rlib",
            "train-00000000000000d2.tmpA4b5C6",
        ]
    );
    assert!(target.path().join("release/cotnav").exists());
    assert!(
        printed.contains("removed 1 stale executables (1 MiB) under"),
        "{printed}"
    );
    assert!(!profile_deps.join("kernels-00000000000000f1").exists());
    assert!(profile_deps.join("kernels-00000000000000f2").exists());

    let again = Command::new("bash")
        .arg(repo().join("scripts/prune-target.sh"))
        .arg(target.path())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&again.stdout).contains("nothing stale"));
}
