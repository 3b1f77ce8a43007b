//! Helpers of the end-to-end tests: running the binaries, reading their output, tiny worlds,
//! the reference Python. Each module of tests/end_to_end.rs uses a part of them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn cotnav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cotnav"))
        .args(args)
        .output()
        .expect("cotnav runs")
}

/// Asserts that `output` (stdout and stderr) contains `what`, showing all of it otherwise.
pub fn says(output: &Output, what: &str) {
    assert!(text(output).contains(what), "{}", text(output));
}

pub fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

pub fn synth(out: &Path, seed: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "synth",
        "--preset",
        "tiny",
        "--seed",
        seed,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    cotnav(&args)
}

/// Every file under `root` with its bytes, by relative path.
pub fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut found = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                found.insert(
                    path.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                );
            }
        }
    }
    found
}

/// The repository's root, from the `CARGO_MANIFEST_DIR` that cargo sets when it runs the tests
/// (the build's own value otherwise): a test binary kept in a build cache made in another
/// checkout must read this checkout's scripts and fixtures.
pub fn repo() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
        .join("..")
}

/// The reference Python (`COTNAV_PYTHON`, else the environment `scripts/setup-python.sh` makes).
pub fn python() -> PathBuf {
    cotnav_export::verify::test_python()
        .expect("the test Python: run scripts/setup-python.sh or set COTNAV_PYTHON")
}

/// The ratio cell of `cotnav bench model` / `bench train`, "M (r1, r2, ...)": the median M and
/// each round's ratio.
pub fn ratio_and_rounds(cell: &str) -> (f64, Vec<f64>) {
    let (median, rounds) = cell
        .split_once(" (")
        .unwrap_or_else(|| panic!("ratio cell `{cell}`"));
    let rounds = rounds
        .trim_end_matches(')')
        .split(", ")
        .map(|r| r.parse().unwrap())
        .collect();
    (median.parse().unwrap(), rounds)
}

pub fn train_bin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_train"))
        .args(args)
        .output()
        .expect("train runs")
}

/// Runs `cotnav export ARGS --out OUT --verify`, asserts that ONNX Runtime matched burn on every
/// input it printed, and checks the file's boundaries and metadata as ONNX Runtime sees them.
pub fn export_verifies(
    args: &[&str],
    out: &Path,
    inputs: &[&str],
    outputs: &[&str],
    kind: &str,
) -> String {
    let mut all = vec!["export"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap(), "--verify"]);
    let output = cotnav(&all);
    assert!(output.status.success(), "{}", text(&output));
    let printed = text(&output);
    let diffs: Vec<f64> = printed
        .lines()
        .filter_map(|l| l.split("max abs diff ").nth(1))
        .map(|d| d.trim().parse().unwrap())
        .collect();
    assert!(!diffs.is_empty(), "{printed}");
    let spread = printed
        .lines()
        .filter_map(|l| l.split("burn range ").nth(1)?.split(',').next())
        .map(|r| {
            let (lo, hi) = r.split_once("..").unwrap();
            hi.parse::<f64>().unwrap() - lo.parse::<f64>().unwrap()
        })
        .fold(0.0, f64::max);
    assert!(
        spread > 1e-3,
        "burn's outputs are flat, the comparison shows nothing: {printed}"
    );
    assert!(diffs.iter().all(|d| *d <= 1e-4), "{printed}");
    assert!(
        printed.contains("every operator is in TensorRT's ONNX support list"),
        "{printed}"
    );
    let view = cotnav_export::verify::run(out, &[]).unwrap().view;
    assert_eq!(view.opset[0].version, 17);
    let names = |b: &[cotnav_export::verify::Boundary]| {
        b.iter().map(|b| b.name.clone()).collect::<Vec<_>>()
    };
    assert_eq!(names(&view.inputs), inputs);
    assert_eq!(names(&view.outputs), outputs);
    assert_eq!(view.metadata["model_kind"], kind);
    assert_eq!(view.metadata["cotnav_version"], env!("CARGO_PKG_VERSION"));
    let normalisation: serde_json::Value =
        serde_json::from_str(&view.metadata["input_normalisation"]).unwrap();
    assert_eq!(normalisation["rgb_mean"][0], 0.485f32 as f64);
    assert!(view.metadata["max_depth_m"].parse::<f64>().unwrap() > 0.0);
    printed
}

/// The MAE of the map in `map_dir` against the true raster of `world_dir` (a synthetic world's
/// `world/`) over the cells both hold, and their count, computed by numpy from the two
/// `cot.npy` files and their `map.json` origins.
pub fn map_truth_mae(map_dir: &Path, world_dir: &Path) -> (f64, usize) {
    layer_truth_mae(map_dir, "cot.npy", world_dir, "cot.npy")
}

/// [`map_truth_mae`] of the map layer `layer` against the true raster `truth` (a mode's).
pub fn layer_truth_mae(map_dir: &Path, layer: &str, world_dir: &Path, truth: &str) -> (f64, usize) {
    let script = r#"
import sys, json, numpy as np
m, w, layer, raster = sys.argv[1:5]
cot = np.load(m + "/" + layer)[0]
info = json.load(open(m + "/map.json"))
truth = np.load(w + "/" + raster)
world = json.load(open(w + "/map.json"))
r = info["resolution_m"]
rows, cols = np.nonzero(np.isfinite(cot))
x = info["origin_m"][0] + (cols + 0.5) * r
y = info["origin_m"][1] + (rows + 0.5) * r
tc = np.floor((x - world["origin_m"][0]) / r).astype(int)
tr = np.floor((y - world["origin_m"][1]) / r).astype(int)
inside = (tc >= 0) & (tc < truth.shape[1]) & (tr >= 0) & (tr < truth.shape[0])
errors = np.abs(cot[rows[inside], cols[inside]].astype(np.float64) - truth[tr[inside], tc[inside]])
print(errors.mean(), int(inside.sum()))
"#;
    let out = Command::new(python())
        .args([
            "-c",
            script,
            map_dir.to_str().unwrap(),
            world_dir.to_str().unwrap(),
            layer,
            truth,
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let printed = String::from_utf8_lossy(&out.stdout);
    let (mae, n) = printed.trim().split_once(' ').unwrap();
    (mae.parse().unwrap(), n.parse().unwrap())
}

/// The base positions of a dataset's drive (`trajectory.csv`), each as the "x,y" that `cotnav
/// plan` takes.
pub fn base_positions(dataset: &Path) -> Vec<String> {
    let mut rows = csv::Reader::from_path(dataset.join("trajectory.csv")).unwrap();
    rows.records()
        .map(|r| {
            let r = r.unwrap();
            format!("{},{}", &r[1], &r[2])
        })
        .collect()
}

/// `--base-frame-offset=x,y,z,qx,qy,qz,qw` of `camera`'s mounting, as `cotnav ingest` takes it.
pub fn base_frame_offset(camera: &cotnav_data::Camera) -> String {
    let m = &camera.base_t_camera;
    let numbers: Vec<String> = m
        .translation
        .iter()
        .chain(&m.quaternion_xyzw)
        .map(|v| v.to_string())
        .collect();
    format!("--base-frame-offset={}", numbers.join(","))
}

/// `cotnav map WORLD --run RUN --out OUT`, checked to succeed.
pub fn map_of_run(world: &Path, run: &Path, out: &Path) -> Output {
    let mapped = cotnav(&[
        "map",
        world.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(mapped.status.success(), "{}", text(&mapped));
    mapped
}

/// Writes `dataset` as a bag with the repo's `rosbags` script (`extra`: its options).
pub fn dataset_to_bag(dataset: &Path, bag: &Path, extra: &[&str]) {
    let script = repo().join("scripts/reference/dataset_to_bag.py");
    let out = Command::new(python())
        .arg(script)
        .arg(dataset)
        .arg(bag)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}
