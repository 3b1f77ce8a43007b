//! Kill-anywhere: each writing command is SIGKILLed at several moments while it replaces an
//! existing output with `--force`; its target must then hold either the complete old output or
//! the complete new one (byte for byte), and a rerun must succeed.

mod common;

use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The files of `target`: a folder's files by relative path, or a file's bytes under "".
fn snapshot(target: &Path) -> Option<BTreeMap<PathBuf, Vec<u8>>> {
    if target.is_dir() {
        Some(files(target))
    } else if target.is_file() {
        Some(BTreeMap::from([(
            PathBuf::new(),
            std::fs::read(target).unwrap(),
        )]))
    } else {
        None
    }
}

/// Runs `cotnav args` to completion once for the new output, restores `old`, then kills the
/// command after each delay and checks that `target` is whole.
fn kill_anywhere(args: &[&str], target: &Path, restore: &dyn Fn()) {
    restore();
    let old = snapshot(target).expect("an old output to replace");
    let done = cotnav(args);
    assert!(done.status.success(), "{}", text(&done));
    let new = snapshot(target).unwrap();
    assert_ne!(old, new, "the new output differs from the old one");
    let (mut saw_old, mut saw_new) = (0, 0);
    for delay_ms in [0u64, 2, 5, 10, 20, 40, 80, 160, 320, 640, 1200, 2400] {
        restore();
        let mut child = Command::new(env!("CARGO_BIN_EXE_cotnav"))
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        let _ = child.kill();
        child.wait().unwrap();
        let now = snapshot(target);
        if now.as_ref() == Some(&old) {
            saw_old += 1;
        } else if now.as_ref() == Some(&new) {
            saw_new += 1;
        } else {
            panic!(
                "{}: killed after {delay_ms} ms, the target is neither the old output nor the new one",
                args.join(" ")
            );
        }
    }
    eprintln!(
        "{}: {saw_old} kills left the old output, {saw_new} the new",
        args.join(" ")
    );
    assert!(
        saw_old > 0,
        "{}: no kill landed before the commit",
        args.join(" ")
    );
    restore();
    let again = cotnav(args);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(snapshot(target).unwrap(), new);
}

/// Copies folder `from` to `to` (replacing it).
fn copy_tree(from: &Path, to: &Path) {
    if to.exists() {
        std::fs::remove_dir_all(to).unwrap();
    }
    for (path, bytes) in files(from) {
        let file = to.join(path);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, bytes).unwrap();
    }
}

#[test]
fn synth_label_map_and_export_leave_the_old_or_the_new_output_when_killed() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    // synth: a world of seed 1 replaced by one of seed 2.
    assert!(synth(&d("old-world"), "1", &[]).status.success());
    let world = d("world");
    let w = world.to_str().unwrap().to_string();
    kill_anywhere(
        &[
            "synth", "--preset", "tiny", "--seed", "2", "--out", &w, "--force",
        ],
        &world,
        &|| copy_tree(&d("old-world"), &world),
    );
    // label: SL labels of a wider path window replaced by the defaults'.
    let params = d("wide.toml");
    std::fs::write(&params, "[path]\nwindow_ahead_m = 2.0\n").unwrap();
    let p = params.to_str().unwrap();
    assert!(cotnav(&["label", &w, "--set", "sl", "--params", p])
        .status
        .success());
    let labels = world.join("labels/sl");
    copy_tree(&labels, &d("old-labels"));
    kill_anywhere(&["label", &w, "--set", "sl", "--force"], &labels, &|| {
        copy_tree(&d("old-labels"), &labels)
    });
    // map: a 0.2 m map replaced by a 0.1 m one.
    let map = d("map");
    let m = map.to_str().unwrap();
    assert!(
        cotnav(&["map", &w, "--gt", "--resolution", "0.2", "--out", m])
            .status
            .success()
    );
    copy_tree(&map, &d("old-map"));
    kill_anywhere(&["map", &w, "--gt", "--out", m, "--force"], &map, &|| {
        copy_tree(&d("old-map"), &map)
    });
    // export: fresh weights of seed 1 replaced by seed 2's.
    let onnx = d("model.onnx");
    let o = onnx.to_str().unwrap();
    let fresh = [
        "export",
        "--model",
        "unet-resnet",
        "--height",
        "64",
        "--width",
        "96",
    ];
    let first = cotnav(&[&fresh[..], &["--seed", "1", "--out", o]].concat());
    assert!(first.status.success(), "{}", text(&first));
    let old_onnx = std::fs::read(&onnx).unwrap();
    kill_anywhere(
        &[&fresh[..], &["--seed", "2", "--out", o, "--force"]].concat(),
        &onnx,
        &|| std::fs::write(&onnx, &old_onnx).unwrap(),
    );
}
