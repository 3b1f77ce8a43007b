//! End-to-end: the same outputs on any thread count, as the README promises: synth, label, map
//! and a short training run on flex with RAYON_NUM_THREADS=1 and 2 give byte-identical files.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs the world → labels → map → training chain with `threads` rayon threads under `root`.
fn chain(root: &Path, threads: &str) {
    let run = |bin: &str, args: &[&str]| {
        let out = Command::new(bin)
            .args(args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(out.status.success(), "{threads} threads: {}", text(&out));
    };
    let cotnav = env!("CARGO_BIN_EXE_cotnav");
    let world = root.join("world");
    let w = world.to_str().unwrap();
    run(
        cotnav,
        &["synth", "--preset", "tiny", "--seed", "8", "--out", w],
    );
    run(cotnav, &["label", w, "--set", "sl-sam"]);
    let map = root.join("map");
    run(
        cotnav,
        &[
            "map",
            w,
            "--labels",
            "sl-sam",
            "--out",
            map.to_str().unwrap(),
        ],
    );
    let config = root.join("run.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"threads\"\noutput_dir = \"{}/runs\"\nheight = 32\nwidth = 64\n[data]\ndataset = \"{w}\"\nlabel_set = \"sl-sam\"\n[optim]\nbatch_size = 2\nsteps = 3\nlr = 1e-3\ncheckpoint_every = 3\n",
            root.display()
        ),
    )
    .unwrap();
    run(
        env!("CARGO_BIN_EXE_train"),
        &["--config", config.to_str().unwrap()],
    );
}

#[test]
fn synth_labels_map_and_training_are_byte_identical_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let roots: Vec<PathBuf> = ["1", "2"]
        .iter()
        .map(|threads| {
            let root = dir.path().join(format!("threads-{threads}"));
            chain(&root, threads);
            root
        })
        .collect();
    for part in ["world", "map"] {
        let (a, b) = (files(&roots[0].join(part)), files(&roots[1].join(part)));
        assert!(a.len() > 3, "{part}: {} files", a.len());
        assert_eq!(
            a.keys().collect::<Vec<_>>(),
            b.keys().collect::<Vec<_>>(),
            "{part}"
        );
        for (path, bytes) in &a {
            assert!(
                bytes == &b[path],
                "{part}/{} differs between 1 and 2 threads",
                path.display()
            );
        }
    }
    // The run: the same tensors (by name) and the same loss curve (its timings, TensorBoard
    // wall clocks and the burnpack header differ by nature).
    let weights = |root: &Path| {
        cotnav_train::checkpoint::RunDir {
            root: root.join("runs/threads"),
        }
        .weights("latest")
        .unwrap()
    };
    let (a, b) = (weights(&roots[0]), weights(&roots[1]));
    assert!(a.len() > 50 && a.len() == b.len());
    for ((name, x), (other, y)) in a.iter().zip(&b) {
        assert_eq!(name, other);
        assert!(x == y, "{name} differs between 1 and 2 threads");
    }
    let losses = |root: &Path| {
        let state: serde_json::Value = serde_json::from_slice(
            &std::fs::read(root.join("runs/threads/latest.state.json")).unwrap(),
        )
        .unwrap();
        state["losses"].clone()
    };
    assert_eq!(losses(&roots[0]).as_array().map(Vec::len), Some(3));
    assert_eq!(losses(&roots[0]), losses(&roots[1]));
}
