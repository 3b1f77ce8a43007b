//! End-to-end tests of the `cotnav` command line on tiny synthetic worlds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cotnav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cotnav"))
        .args(args)
        .output()
        .expect("cotnav runs")
}

fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

fn synth(out: &Path, seed: &str, extra: &[&str]) -> Output {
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
fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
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

/// The reference Python: `COTNAV_PYTHON`, else the environment `scripts/setup-python.sh` makes.
fn python() -> PathBuf {
    if let Ok(python) = std::env::var("COTNAV_PYTHON") {
        return PathBuf::from(python);
    }
    let venv = std::env::var("COTNAV_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(std::env::var("HOME").expect("HOME is set")).join(".cache/cotnav-venv")
        });
    venv.join("bin/python")
}

#[test]
fn synth_is_deterministic_per_seed_and_check_passes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    for (out, seed) in [(&a, "1"), (&b, "1"), (&c, "2")] {
        let output = synth(out, seed, &[]);
        assert!(output.status.success(), "{}", text(&output));
        assert!(
            text(&output).contains("30 keyframes 80x60"),
            "{}",
            text(&output)
        );
        let check = cotnav(&["check", out.to_str().unwrap()]);
        assert!(check.status.success(), "{}", text(&check));
        assert!(
            text(&check).contains(": ok, 30 keyframes 80x60"),
            "{}",
            text(&check)
        );
    }
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert!(fa.len() >= 30 * 4 + 8, "{} files", fa.len());
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (path, bytes) in &fa {
        assert!(
            bytes == &fb[path],
            "{} differs between two runs of seed 1",
            path.display()
        );
    }
    let differing = fa
        .iter()
        .filter(|(p, bytes)| fc.get(*p) != Some(bytes))
        .count();
    assert!(
        differing > fa.len() / 2,
        "seed 2 changed only {differing} files"
    );
}

#[test]
fn check_lists_problems_with_file_and_line_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "3", &["--frames", "5"]).status.success());
    let power = ds.join("power.csv");
    let mut lines: Vec<String> = std::fs::read_to_string(&power)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let mut fields: Vec<String> = lines[7].split(',').map(String::from).collect();
    fields[1] = "NaN".into();
    lines[7] = fields.join(",");
    std::fs::write(&power, lines.join("\n") + "\n").unwrap();
    std::fs::remove_file(ds.join("depth/000004.png")).unwrap();
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(!output.status.success());
    let out = text(&output);
    assert!(
        out.contains("power.csv: line 8, field voltage_v: found NaN"),
        "{out}"
    );
    assert!(
        out.contains("keyframes.csv: line 5, field depth: depth/000004.png does not exist"),
        "{out}"
    );
    assert!(out.contains("2 problem(s)"), "{out}");
}

#[test]
fn world_rasters_are_readable_by_numpy() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "4", &["--frames", "4"]).status.success());
    let script = r#"
import json, sys, numpy as np
d = sys.argv[1]
meta = json.load(open(d + "/world/map.json"))
cot = np.load(d + "/world/cot.npy"); classes = np.load(d + "/world/classes.npy")
assert cot.dtype == np.float32 and classes.dtype == np.uint8, (cot.dtype, classes.dtype)
assert cot.shape == (meta["rows"], meta["cols"]) == classes.shape
names = {s["index"]: s for s in meta["surfaces"]}
expected = np.array([names[int(c)]["cot"] for c in classes.ravel()], dtype=np.float32).reshape(cot.shape)
assert np.array_equal(cot, expected)
print("numpy ok", cot.shape, float(cot.min()), float(cot.max()))
"#;
    let output = Command::new(python())
        .args(["-c", script, ds.to_str().unwrap()])
        .output()
        .expect("the reference Python runs: run scripts/setup-python.sh or set COTNAV_PYTHON");
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("numpy ok"));
}

#[test]
fn an_unknown_preset_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let output = cotnav(&[
        "synth",
        "--preset",
        "huge",
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(
        text(&output).contains("unknown preset `huge`; expected tiny, demo or paper"),
        "{}",
        text(&output)
    );
    assert!(!dir.path().join("x").exists());
}

#[test]
fn an_unwritable_output_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let output = synth(&file.join("ds"), "1", &["--frames", "2"]);
    assert!(!output.status.success());
    assert!(text(&output).contains("a-file"), "{}", text(&output));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
}

#[test]
fn a_corrupt_texture_fails_and_leaves_no_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let textures = dir.path().join("textures");
    std::fs::create_dir(&textures).unwrap();
    std::fs::write(
        textures.join("dirt.png"),
        b"\x89PNG\r\n\x1a\n\0\0\0\rIHDRtruncated",
    )
    .unwrap();
    let out = dir.path().join("ds");
    let output = synth(&out, "1", &["--textures", textures.to_str().unwrap()]);
    assert!(!output.status.success());
    assert!(text(&output).contains("dirt.png"), "{}", text(&output));
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        left,
        vec![std::ffi::OsString::from("textures")],
        "nothing but the textures remains"
    );
}

#[test]
fn an_existing_output_is_kept_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    assert!(synth(&out, "1", &["--frames", "3"]).status.success());
    let before = files(&out);
    let refused = synth(&out, "2", &["--frames", "3"]);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("already exists"),
        "{}",
        text(&refused)
    );
    assert!(files(&out) == before);
    assert!(synth(&out, "2", &["--frames", "3", "--force"])
        .status
        .success());
    assert!(files(&out) != before);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("ds")]);
}

#[test]
fn label_writes_each_set_with_stats_and_previews() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "5", &["--frames", "6"]).status.success());
    let d = ds.to_str().unwrap();
    let sl = cotnav(&["label", d, "--set", "sl", "--preview"]);
    assert!(sl.status.success(), "{}", text(&sl));
    assert!(
        text(&sl).contains("labels/sl: 6 keyframes"),
        "{}",
        text(&sl)
    );
    let sam = cotnav(&["label", d, "--set", "sl-sam", "--masks", "builtin"]);
    assert!(
        text(&sam).contains("masks from the built-in segmenter"),
        "{}",
        text(&sam)
    );
    let un = cotnav(&["label", d, "--set", "un-sam"]);
    assert!(text(&un).contains("100.00% labelled"), "{}", text(&un));
    for set in ["sl", "sl-sam", "un-sam"] {
        let labels = ds.join("labels").join(set);
        assert!(labels.join("stats.json").is_file());
        assert_eq!(
            std::fs::read_dir(&labels)
                .unwrap()
                .filter(|e| e
                    .as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == "png"))
                .count(),
            6
        );
    }
    assert!(ds.join("labels/sl/preview/000006.png").is_file());
    let bad = cotnav(&["label", d, "--set", "c-sam"]);
    assert!(!bad.status.success());
    assert!(
        text(&bad).contains(
            "label set `c-sam` comes from a trained autoencoder: run `cotnav confidence`"
        ),
        "{}",
        text(&bad)
    );
}

#[test]
fn label_refuses_a_power_log_that_does_not_cover_the_drive() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "6", &["--frames", "6"]).status.success());
    let power = ds.join("power.csv");
    let text_before = std::fs::read_to_string(&power).unwrap();
    let lines: Vec<&str> = text_before.lines().collect();
    std::fs::write(&power, lines[..lines.len() / 2].join("\n") + "\n").unwrap();
    let output = cotnav(&["label", ds.to_str().unwrap(), "--set", "sl"]);
    assert!(!output.status.success());
    let out = text(&output);
    assert!(
        out.contains("power.csv: timestamps: the log covers"),
        "{out}"
    );
    assert!(
        out.contains("expected the battery log to cover the drive"),
        "{out}"
    );
    assert!(!ds.join("labels").exists(), "nothing is written");
}

#[test]
fn models_lists_every_network_with_its_parameter_count() {
    let output = cotnav(&["models"]);
    assert!(output.status.success(), "{}", text(&output));
    let out = text(&output);
    // segmentation_models_pytorch's Unet(resnet50, in_channels=4, classes=1) has 32,524,241.
    assert!(
        out.contains("| unet-resnet | paper (ResNet-50) | 32524241 |"),
        "{out}"
    );
    // The official AsymFormer B0_T with one output class has 33,049,553.
    assert!(
        out.contains("| asymformer | paper (B0_T) | 33049553 |"),
        "{out}"
    );
    assert_eq!(
        out.lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| model"))
            .count(),
        8,
        "{out}"
    );
    // The small U-Net is the genuinely small CPU network: at most 2 M parameters.
    let small: usize = out
        .lines()
        .find(|l| l.starts_with("| unet-resnet | small"))
        .and_then(|l| l.trim_end_matches(" |").rsplit("| ").next())
        .and_then(|n| n.trim().parse().ok())
        .expect("a small U-Net row");
    assert!((500_000..=2_000_000).contains(&small), "{small}");
}

fn train_bin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_train"))
        .args(args)
        .output()
        .expect("train runs")
}

/// Runs `cotnav export ARGS --out OUT --verify`, asserts that ONNX Runtime matched burn on every
/// input it printed, and checks the file's boundaries and metadata as ONNX Runtime sees them.
fn export_verifies(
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

#[test]
fn train_runs_a_tiny_config_and_refuses_bad_ones_before_training() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("tiny.toml");
    // lr 1e-2: after two steps at 1e-4 the AsymFormer's COT is still ReLU-zero everywhere, and
    // the export check below would compare zeros with zeros.
    let root = dir.path().display().to_string();
    std::fs::write(
        &config,
        format!(
            "name = \"tiny\"\noutput_dir = \"{root}/runs\"\nheight = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\nlabel_set = \"sl\"\n[model]\nkind = \"asymformer\"\n[optim]\nbatch_size = 2\nsteps = 2\nlr = 1e-2\n"
        ),
    )
    .unwrap();
    let output = train_bin(&["--config", config.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("2 steps"), "{}", text(&output));
    assert!(dir
        .path()
        .join("runs/tiny/latest-00000002.model.bpk")
        .is_file());
    export_verifies(
        &[
            "--run",
            dir.path().join("runs/tiny").to_str().unwrap(),
            "--height",
            "32",
            "--width",
            "64",
        ],
        &dir.path().join("asymformer.onnx"),
        &["rgb", "depth"],
        &["cot"],
        "asymformer tiny",
    );
    let reader = r#"
import sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
acc = EventAccumulator(sys.argv[1], size_guidance={"images": 0, "scalars": 0})
acc.Reload()
tags = acc.Tags()
loss = acc.Scalars("train/loss")
assert [e.step for e in loss] == [1, 2], loss
assert len(acc.Scalars("validation/mse")) == 1 and len(acc.Scalars("train/lr")) == 2
image = acc.Images("validation/prediction")[0]
assert (image.width, image.height) == (64, 32), (image.width, image.height)
import io
from PIL import Image
png = Image.open(io.BytesIO(image.encoded_image_string))
assert png.size == (64, 32), png.size
print("tensorboard ok", sorted(tags["scalars"]))
"#;
    let read = Command::new(python())
        .args([
            "-c",
            reader,
            dir.path().join("runs/tiny/logs").to_str().unwrap(),
        ])
        .output()
        .expect("the reference Python runs");
    assert!(read.status.success(), "{}", text(&read));
    assert!(text(&read).contains("tensorboard ok"), "{}", text(&read));
    let run = dir.path().join("runs/tiny");
    let eval = cotnav(&["eval", "--run", run.to_str().unwrap()]);
    assert!(eval.status.success(), "{}", text(&eval));
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("metrics.json")).unwrap()).unwrap();
    let expected = format!(
        "MSE vs labels {:.4}",
        metrics["test_mse_labels"].as_f64().unwrap()
    );
    assert!(
        text(&eval).contains(&expected),
        "{} vs {expected}",
        text(&eval)
    );
    // The gt figure splits into the pixels the labels cover and those they leave unknown: the
    // whole is a pixel-weighted mean of the two parts, so it lies between them.
    let figure = |key: &str| metrics[key].as_f64().unwrap();
    let (all, labelled, unlabelled) = (
        figure("test_mse_gt"),
        figure("test_mse_gt_labelled"),
        figure("test_mse_gt_unlabelled"),
    );
    assert!(
        labelled.min(unlabelled) <= all
            && all <= labelled.max(unlabelled)
            && labelled != unlabelled,
        "{all} {labelled} {unlabelled}"
    );
    let parts = format!(
        "(on labelled pixels {labelled:.4}, on unlabelled {unlabelled:.4}; on pixels with depth {:.4})",
        figure("test_mse_gt_with_depth")
    );
    assert!(text(&eval).contains(&parts), "{} vs {parts}", text(&eval));
    let bad = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        "optim.learning_rate=1",
    ]);
    assert!(!bad.status.success());
    assert!(
        text(&bad).contains("unknown field `learning_rate`"),
        "{}",
        text(&bad)
    );
    let size = train_bin(&["--config", config.to_str().unwrap(), "--set", "height=30"]);
    assert!(
        text(&size).contains("height/width: input of 30x64"),
        "{}",
        text(&size)
    );
    let missing = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        "data.dataset=\"/nonexistent\"",
    ]);
    assert!(
        text(&missing).contains("data.dataset: /nonexistent is not a dataset folder"),
        "{}",
        text(&missing)
    );
    let world = dir.path().join("world");
    assert!(synth(&world, "3", &[]).status.success());
    let unlabelled = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        &format!("data.dataset=\"{}\"", world.display()),
        "--set",
        "name=unlabelled",
    ]);
    assert!(!unlabelled.status.success());
    assert!(
        text(&unlabelled).contains("expected the `sl` labels (run `cotnav label"),
        "{}",
        text(&unlabelled)
    );
    assert!(
        !dir.path().join("runs/unlabelled").exists(),
        "nothing is written before the checks pass"
    );
}

/// The config of the kill-and-resume test: the tiny U-Net on the tiny world, a checkpoint every
/// second step.
fn resumable_config(dir: &Path, name: &str) -> PathBuf {
    let root = dir.display().to_string();
    let config = dir.join(format!("{name}.toml"));
    std::fs::write(
        &config,
        format!(
            "name = \"{name}\"\noutput_dir = \"{root}/runs\"\nheight = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\nlabel_set = \"sl\"\n[optim]\nbatch_size = 2\nsteps = 16\nlr = 1e-3\ncheckpoint_every = 2\n"
        ),
    )
    .unwrap();
    config
}

/// The tensors of a run's `latest` checkpoint by name.
fn latest_weights(run: &Path) -> Vec<(String, Vec<u8>)> {
    let run = cotnav_train::checkpoint::RunDir {
        root: run.to_path_buf(),
    };
    run.weights("latest").unwrap()
}

#[test]
fn a_killed_run_resumes_to_the_weights_of_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let full = resumable_config(dir.path(), "full");
    let output = train_bin(&["--config", full.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let killed = resumable_config(dir.path(), "killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_train"))
        .args(["--config", killed.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let state = dir.path().join("runs/killed/latest.state.json");
    while !state.is_file() {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    assert!(
        !child.wait().unwrap().success(),
        "the run was killed (SIGKILL), not finished"
    );
    let at: serde_json::Value = serde_json::from_slice(&std::fs::read(&state).unwrap()).unwrap();
    let step = at["step"].as_u64().unwrap();
    assert!((2..16).contains(&step), "killed at step {step}");
    eprintln!("killed after the checkpoint of step {step}");
    let resumed = train_bin(&["--config", killed.to_str().unwrap(), "--resume"]);
    assert!(resumed.status.success(), "{}", text(&resumed));
    assert!(text(&resumed).contains("16 steps"), "{}", text(&resumed));
    let (a, b) = (
        latest_weights(&dir.path().join("runs/killed")),
        latest_weights(&dir.path().join("runs/full")),
    );
    assert!(a.len() > 50 && a.len() == b.len());
    for ((name, x), (other, y)) in a.iter().zip(&b) {
        assert_eq!(name, other);
        assert!(
            x == y,
            "{name} differs between the resumed and the uninterrupted run"
        );
    }
}

#[test]
fn bench_train_prints_ms_per_step_beside_the_pytorch_twin() {
    let output = Command::new(env!("CARGO_BIN_EXE_cotnav"))
        .args([
            "bench",
            "train",
            "--size",
            "tiny",
            "--steps",
            "1",
            "--batch",
            "1",
            "--height",
            "32",
            "--width",
            "64",
            "--backend",
            "flex",
        ])
        .env("COTNAV_PYTHON", python())
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let out = text(&output);
    assert!(
        out.contains("kernels on flex: convolution im2col + GEMM"),
        "{out}"
    );
    assert!(
        out.lines()
            .any(|l| l.starts_with("| asymformer | tiny | flex | ")),
        "{out}"
    );
    let row = out
        .lines()
        .find(|l| l.starts_with("| unet-resnet | tiny | flex | "))
        .unwrap_or_else(|| panic!("{out}"));
    // | unet-resnet | tiny | flex | step | forward | backward | optimizer | PyTorch step (f / b
    // / o) | ratio |
    let cells: Vec<f64> = row
        .split('|')
        .skip(4)
        .take(6)
        .map(|c| c.split_whitespace().next().unwrap().parse().unwrap())
        .collect();
    assert!(cells.iter().all(|&v| v > 0.0), "{row}");
    let phases = cells[1] + cells[2] + cells[3];
    assert!(
        (phases / cells[0] - 1.0).abs() < 0.02,
        "the phases make the step: {row}"
    );
    assert!((cells[0] / cells[4] / cells[5] - 1.0).abs() < 0.05, "{row}");
}

#[test]
fn confidence_writes_c_sam_over_sl_sam_and_refuses_bad_input_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "4", &[]).status.success());
    let d = world.to_str().unwrap();
    let missing = cotnav(&["confidence", d, "--set", "steps=1"]);
    assert!(!missing.status.success());
    assert!(
        text(&missing).contains("expected the `sl-sam` labels (run `cotnav label"),
        "{}",
        text(&missing)
    );
    assert!(cotnav(&["label", d, "--set", "sl-sam"]).status.success());
    let c_sam = world.join("labels/c-sam");
    // SL-SAM without a single path pixel: no traversable mask, so σ is undefined.
    let sl_sam = world.join("labels/sl-sam");
    let saved = dir.path().join("sl-sam-saved");
    std::fs::rename(&sl_sam, &saved).unwrap();
    std::fs::create_dir(&sl_sam).unwrap();
    std::fs::copy(saved.join("stats.json"), sl_sam.join("stats.json")).unwrap();
    for entry in std::fs::read_dir(&saved).unwrap() {
        let name = entry.unwrap().file_name();
        if name.to_string_lossy().ends_with(".png") {
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(80, 60)
                .save(sl_sam.join(&name))
                .unwrap();
        }
    }
    let none = cotnav(&["confidence", d, "--set", "steps=1"]);
    assert!(!none.status.success());
    assert!(
        text(&none).contains("no traversable mask in any keyframe"),
        "{}",
        text(&none)
    );
    std::fs::remove_dir_all(&sl_sam).unwrap();
    std::fs::rename(&saved, &sl_sam).unwrap();
    let sam = cotnav(&["confidence", d, "--set", "steps=1", "--set", "masks=sam"]);
    assert!(!sam.status.success());
    assert!(
        text(&sam).contains("no masks for keyframe"),
        "{}",
        text(&sam)
    );
    assert!(!c_sam.exists(), "nothing written on bad input");
    // The paper's settings (the defaults are reconstruction and lognormal): c(e) on SE below.
    let ok = cotnav(&[
        "confidence",
        d,
        "--set",
        "steps=2",
        "--set",
        "batch_size=2",
        "--set",
        "score=latent",
        "--set",
        "error_model=normal",
    ]);
    assert!(ok.status.success(), "{}", text(&ok));
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(c_sam.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["keyframes"], 30);
    assert_eq!(stats["steps"], 2);
    let (sl_sam, c) = (
        stats["sl_sam_labelled_pct"].as_f64().unwrap(),
        stats["labelled_pct"].as_f64().unwrap(),
    );
    assert!(sl_sam <= c && c <= 100.0, "SL-SAM {sl_sam} %, C-SAM {c} %");
    let (mu, sigma) = (
        stats["error_model"]["mean"].as_f64().unwrap(),
        stats["error_model"]["std"].as_f64().unwrap(),
    );
    let boundary = stats["decision_boundary"].as_f64().unwrap();
    assert!((boundary - (mu + sigma * (2.0 * 10f64.ln()).sqrt())).abs() < 1e-9);
    // C-SAM only adds non-traversable labels to SL-SAM's unknown pixels.
    let names: Vec<_> = std::fs::read_dir(world.join("labels/sl-sam"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".png"))
        .collect();
    assert_eq!(names.len(), 30);
    for name in names {
        let read = |set: &str| {
            image::open(world.join("labels").join(set).join(&name))
                .unwrap()
                .into_luma16()
                .into_raw()
        };
        for (a, b) in read("sl-sam").iter().zip(read("c-sam")) {
            assert!(*a == b || (*a == 0 && b == 2000), "{name:?}: {a} -> {b}");
        }
    }
    let picture = image::open(c_sam.join("confidence.png")).unwrap();
    assert_eq!((picture.width(), picture.height()), (640, 360));
    // masks.csv: one row per scored mask, the confidence of eq. c(e) and the turned ones.
    let mut rows = csv::Reader::from_path(c_sam.join("masks.csv")).unwrap();
    let header = rows.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (kind, error, confidence, turned, obstacle) = (
        col("kind"),
        col("error"),
        col("confidence"),
        col("turned"),
        col("gt_obstacle_pct"),
    );
    let masks = &stats["masks"];
    let (mut count, mut turned_count) = (0, 0);
    for row in rows.records() {
        let row = row.unwrap();
        count += 1;
        let e: f64 = row[error].parse().unwrap();
        let c: f64 = row[confidence].parse().unwrap();
        let expected = if e > mu {
            (-(e - mu).powi(2) / (2.0 * sigma * sigma)).exp()
        } else {
            1.0
        };
        assert!((c - expected).abs() < 1e-9, "{row:?}");
        if &row[turned] == "true" {
            turned_count += 1;
            assert_eq!(&row[kind], "unlabelled");
            assert!(c <= 0.1);
        }
        let share: f64 = row[obstacle].parse().unwrap();
        assert!((0.0..=100.0).contains(&share));
    }
    let total = ["traversable", "unlabelled", "other", "unscored"]
        .iter()
        .map(|k| masks[k].as_u64().unwrap())
        .sum::<u64>();
    assert_eq!(count, total);
    assert_eq!(turned_count, masks["turned"].as_u64().unwrap());
    let model = cotnav(&["confidence", d, "--set", "error_model=\"gamma\""]);
    assert!(
        text(&model)
            .contains("error_model: unknown variant `gamma`, expected `normal` or `lognormal`"),
        "{}",
        text(&model)
    );
    let bogus = cotnav(&["confidence", d, "--set", "score=bogus"]);
    assert!(
        text(&bogus)
            .contains("score: unknown variant `bogus`, expected `latent` or `reconstruction`"),
        "{}",
        text(&bogus)
    );
    let reconstruction = cotnav(&[
        "confidence",
        d,
        "--set",
        "steps=1",
        "--set",
        "score=reconstruction",
    ]);
    assert!(reconstruction.status.success(), "{}", text(&reconstruction));
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(c_sam.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["config"]["score"], "reconstruction");
}

#[test]
fn ablate_writes_a_table_ii_row_per_label_set() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().display().to_string();
    let config = dir.path().join("ablation.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"tiny\"\noutput_dir = \"{root}/runs\"\n[[models]]\nkind = \"unet-resnet\"\nsize = \"tiny\"\n[train]\nheight = 32\nwidth = 64\n[train.data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\n[train.optim]\nbatch_size = 2\nsteps = 2\n[confidence]\nsteps = 1\nbatch_size = 2\n"
        ),
    )
    .unwrap();
    let output = cotnav(&["ablate", "--config", config.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let csv = std::fs::read_to_string(dir.path().join("runs/tiny/ablation.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows[0],
        vec!["labels", "labelled_pct", "mse_unet-resnet_tiny"]
    );
    let sets: Vec<&str> = rows[1..].iter().map(|r| r[0]).collect();
    assert_eq!(sets, vec!["sl", "sl-sam", "un-sam", "c-sam"]);
    let labelled: Vec<f64> = rows[1..].iter().map(|r| r[1].parse().unwrap()).collect();
    assert!(labelled[0] <= labelled[1] && labelled[1] <= labelled[3] && labelled[3] <= labelled[2]);
    assert!(
        (labelled[2] - 100.0).abs() < 1e-9,
        "UN-SAM labels every pixel"
    );
    for row in &rows[1..] {
        let mse: f64 = row[2].parse().unwrap();
        assert!(mse.is_finite() && mse > 0.0, "{row:?}");
    }
    let md = std::fs::read_to_string(dir.path().join("runs/tiny/ablation.md")).unwrap();
    assert!(
        md.contains("| labels | labelled % | unet-resnet tiny |"),
        "{md}"
    );
    assert!(md.contains("| C-SAM | "), "{md}");
    // The trained U-Net exports with a dynamic batch; the C-SAM autoencoder's weights export too.
    let run = dir.path().join("runs/tiny/runs/c-sam-unet-resnet-tiny");
    let onnx = dir.path().join("unet.onnx");
    let printed = export_verifies(
        &[
            "--run",
            run.to_str().unwrap(),
            "--height",
            "32",
            "--width",
            "64",
            "--dynamic-batch",
        ],
        &onnx,
        &["rgb", "depth"],
        &["cot"],
        "unet-resnet tiny",
    );
    let view = cotnav_export::verify::run(&onnx, &[]).unwrap().view;
    assert_eq!(view.inputs[0].shape[0], "batch");
    assert!(
        printed.contains("random, batch 1") && printed.contains("random, batch 3"),
        "{printed}"
    );
    // The trained U-Net's predictions mapped: its MAE against the world's true raster.
    let mapped = dir.path().join("map");
    let world = dir.path().join("cache/tiny-seed1");
    let made = cotnav(&[
        "map",
        world.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        "--out",
        mapped.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", text(&made));
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(mapped.join("map.json")).unwrap()).unwrap();
    let mae = info["truth"]["mae"].as_f64().unwrap();
    assert!(mae.is_finite() && mae > 0.0, "{info}");
    assert!(info["source"].as_str().unwrap().starts_with("run "));
    let weights = dir
        .path()
        .join("cache/tiny-seed1/labels/c-sam/autoencoder.bpk");
    export_verifies(
        &[
            "--checkpoint",
            weights.to_str().unwrap(),
            "--model",
            "nested-autoencoder",
            "--height",
            "32",
            "--width",
            "64",
        ],
        &dir.path().join("autoencoder.onnx"),
        &["rgbd"],
        &["reconstruction"],
        "nested-autoencoder tiny",
    );
    // `autoencoder`, the network's name in `cotnav export` before 0.2, still names it.
    let old_name = dir.path().join("old-name.onnx");
    let exported = cotnav(&[
        "export",
        "--model",
        "autoencoder",
        "--height",
        "32",
        "--width",
        "64",
        "--out",
        old_name.to_str().unwrap(),
    ]);
    assert!(exported.status.success(), "{}", text(&exported));
    assert!(
        text(&exported).contains("nested-autoencoder tiny"),
        "{}",
        text(&exported)
    );
    // An unwritable output (its parent is a file) fails and leaves nothing; so does a bad size.
    let blocked = dir.path().join("ablation.toml/model.onnx");
    let refused = cotnav(&[
        "export",
        "--model",
        "unet-resnet",
        "--height",
        "32",
        "--width",
        "64",
        "--out",
        blocked.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("ablation.toml"),
        "{}",
        text(&refused)
    );
    assert!(std::fs::read_dir(dir.path()).unwrap().all(|e| {
        !e.unwrap()
            .file_name()
            .to_string_lossy()
            .contains("model.onnx")
    }));
    let size = cotnav(&[
        "export",
        "--model",
        "asymformer",
        "--height",
        "30",
        "--out",
        "x.onnx",
    ]);
    assert!(
        text(&size).contains("--height/--width: input of 30x640"),
        "{}",
        text(&size)
    );
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| ")).count(),
        5,
        "{md}"
    );
}

#[test]
fn map_and_plan_a_synthetic_world_and_refuse_bad_ends() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "2", &[]).status.success());
    let maps = dir.path().join("map");
    let made = cotnav(&[
        "map",
        world.to_str().unwrap(),
        "--gt",
        "--out",
        maps.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", text(&made));
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("map.json")).unwrap()).unwrap();
    let mae = info["truth"]["mae"].as_f64().unwrap();
    assert!(mae <= 0.05, "MAE against the true raster {mae}");
    let (rows, cols) = (
        info["rows"].as_u64().unwrap(),
        info["cols"].as_u64().unwrap(),
    );
    let observed = info["observed_cells"].as_u64().unwrap();
    // numpy reads the 2 x rows x cols map: NaN COT exactly where the distance is infinite.
    let check = std::process::Command::new(python())
        .args([
            "-c",
            "import sys, numpy as np; m = np.load(sys.argv[1]); assert m.dtype == np.float32; print(m.shape[0], m.shape[1], m.shape[2], int(np.isfinite(m[0]).sum()), int((np.isnan(m[0]) == np.isinf(m[1])).all()))",
            maps.join("cot.npy").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(check.status.success(), "{}", text(&check));
    assert_eq!(
        String::from_utf8_lossy(&check.stdout).trim(),
        format!("2 {rows} {cols} {observed} 1")
    );
    let picture = image::open(maps.join("cot.png")).unwrap();
    assert_eq!(picture.height() as u64, rows);
    // Start and goal at the camera positions of the keyframes a quarter and three quarters in.
    let dataset = cotnav_data::Dataset::open(&world).unwrap();
    let at = |f: f64| {
        let k = &dataset.keyframes[(f * dataset.keyframes.len() as f64) as usize];
        let t = k.world_t_camera.translation();
        format!("{:.3},{:.3}", t.x, t.y)
    };
    let (start, goal) = (at(0.25), at(0.75));
    let planned = cotnav(&[
        "plan",
        maps.to_str().unwrap(),
        "--start",
        &start,
        "--goal",
        &goal,
        "--unknown-cost",
        "1.5",
        "--truth",
        world.join("world").to_str().unwrap(),
    ]);
    assert!(planned.status.success(), "{}", text(&planned));
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("plan.json")).unwrap()).unwrap();
    let figure = |path: &str, key: &str| plan[path][key].as_f64().unwrap();
    assert!(
        figure("energy_optimal", "energy_over_mg_m")
            <= figure("shortest", "energy_over_mg_m") + 1e-9
    );
    assert!(figure("shortest", "length_m") <= figure("energy_optimal", "length_m") + 1e-9);
    let first = &plan["energy_optimal"]["points_m"][0];
    let start_x: f64 = start.split(',').next().unwrap().parse().unwrap();
    assert!((first[0].as_f64().unwrap() - start_x).abs() <= 0.1);
    assert!(
        plan["true_energy_over_mg_m"]["energy_optimal"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(image::open(maps.join("plan.png")).is_ok());
    let outside = cotnav(&[
        "plan",
        maps.to_str().unwrap(),
        "--start",
        "1e4,0",
        "--goal",
        &goal,
    ]);
    assert!(!outside.status.success());
    assert!(
        text(&outside).contains("start (10000.00, 0.00) is outside the map"),
        "{}",
        text(&outside)
    );
    let garbled = cotnav(&[
        "plan",
        maps.to_str().unwrap(),
        "--start",
        "abc",
        "--goal",
        &goal,
    ]);
    assert!(
        text(&garbled).contains("`abc`: expected x,y in metres"),
        "{}",
        text(&garbled)
    );
    let missing = cotnav(&[
        "plan",
        dir.path().to_str().unwrap(),
        "--start",
        &start,
        "--goal",
        &goal,
    ]);
    assert!(text(&missing).contains("map.json"), "{}", text(&missing));
}

/// Writes `dataset` as a bag with the repo's `rosbags` script.
fn dataset_to_bag(dataset: &Path, bag: &Path, extra: &[&str]) {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/dataset_to_bag.py");
    let out = std::process::Command::new(python())
        .arg(script)
        .arg(dataset)
        .arg(bag)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}

/// `cotnav ingest bag` with the script's topics (`extra`: flag, topic pairs replacing them) and
/// `dataset`'s robot and camera mounting.
fn ingest(bag: &Path, out: &Path, dataset: &Path, extra: &[&str]) -> Output {
    let spec: toml::Value =
        toml::from_str(&std::fs::read_to_string(dataset.join("dataset.toml")).unwrap()).unwrap();
    let mount = &spec["camera"]["base_T_camera"];
    let numbers: Vec<String> = mount["translation"]
        .as_array()
        .unwrap()
        .iter()
        .chain(mount["quaternion_xyzw"].as_array().unwrap())
        .map(|v| v.as_float().unwrap().to_string())
        .collect();
    let offset = format!("--base-frame-offset={}", numbers.join(","));
    let robot = dataset.join("dataset.toml");
    let mut topics = vec![
        ("--rgb", "/camera/color/image_raw"),
        ("--depth", "/camera/depth/image_rect_raw"),
        ("--camera-info", "/camera/color/camera_info"),
        ("--odom", "/odom"),
        ("--battery", "/battery"),
    ];
    // `extra` pairs replace a topic of the same flag; other pairs are passed on.
    let mut passed = Vec::new();
    for pair in extra.chunks(2) {
        match topics.iter_mut().find(|t| t.0 == pair[0]) {
            Some(t) => t.1 = pair[1],
            None => passed.extend_from_slice(pair),
        }
    }
    let mut args = vec![
        "ingest",
        "bag",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    for (flag, topic) in &topics {
        args.extend([*flag, *topic]);
    }
    args.extend([
        "--robot",
        robot.to_str().unwrap(),
        &offset,
        "--keyframe-distance",
        "0",
        "--keyframe-angle",
        "0",
    ]);
    args.extend(passed);
    cotnav(&args)
}

#[test]
fn a_bag_written_by_rosbags_ingests_back_to_the_dataset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "4", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    for (name, extra) in [
        ("lz4", vec!["--compression", "lz4"]),
        (
            "bz2",
            vec![
                "--compression",
                "bz2",
                "--rgb-encoding",
                "bgr8",
                "--depth-encoding",
                "32FC1",
                "--poses",
                "pose",
            ],
        ),
        ("plain", vec![]),
    ] {
        let bag = dir.path().join(format!("{name}.bag"));
        dataset_to_bag(&world, &bag, &extra);
        let out = dir.path().join(name);
        let done = ingest(&bag, &out, &world, &[]);
        assert!(done.status.success(), "{name}: {}", text(&done));
        assert!(
            text(&done).contains("read 30 entries of /camera/color/image_raw"),
            "{}",
            text(&done)
        );
        let back = cotnav_data::Dataset::open(&out).unwrap();
        assert_eq!(back.spec.robot, original.spec.robot);
        let (a, b) = (&original.spec.camera, &back.spec.camera);
        assert_eq!(
            (a.width, a.height, a.fx, a.fy, a.cx, a.cy),
            (b.width, b.height, b.fx, b.fy, b.cx, b.cy)
        );
        assert_eq!(back.keyframes.len(), original.keyframes.len(), "{name}");
        for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
            assert!(
                (k.timestamp - o.timestamp).abs() < 1e-6,
                "{name}: {} vs {}",
                k.timestamp,
                o.timestamp
            );
            let moved = (k.world_t_camera.translation() - o.world_t_camera.translation()).norm();
            let turned = k
                .world_t_camera
                .0
                .rotation
                .angle_to(&o.world_t_camera.0.rotation);
            assert!(
                moved < 1e-6 && turned < 1e-6,
                "{name} keyframe {}: {moved} m, {turned} rad",
                k.id
            );
            assert_eq!(
                back.read_rgb(k).unwrap(),
                original.read_rgb(o).unwrap(),
                "{name}: RGB of {}",
                k.id
            );
            let (d1, d0) = (back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
            assert!(
                d1.as_raw()
                    .iter()
                    .zip(d0.as_raw())
                    .all(|(x, y)| x.abs_diff(*y) <= 1),
                "{name}: depth of {}",
                k.id
            );
        }
        assert_eq!(back.trajectory.len(), original.trajectory.len());
        for (s, o) in back.trajectory.iter().zip(&original.trajectory) {
            assert!((s.world_t_base.translation() - o.world_t_base.translation()).norm() < 1e-9);
        }
        assert_eq!(back.power.len(), original.power.len());
        for (p, o) in back.power.iter().zip(&original.power) {
            assert!(
                (p.voltage_v - o.voltage_v).abs() <= 1e-6 * o.voltage_v.abs().max(1.0),
                "{name}: voltage"
            );
            assert!(
                (p.current_a - o.current_a).abs() <= 1e-6 * o.current_a.abs().max(1.0),
                "{name}: current"
            );
        }
    }
    // The wheel speed topic fills power.csv's speed_mps with the logged speeds.
    let with_speed = dir.path().join("with-speed");
    let done = ingest(
        &dir.path().join("plain.bag"),
        &with_speed,
        &world,
        &["--speed", "/wheel_speed"],
    );
    assert!(done.status.success(), "{}", text(&done));
    let power = cotnav_data::Dataset::open(&with_speed).unwrap().power;
    assert!(original.power.iter().any(|p| p.speed_mps.unwrap() > 0.1));
    for (p, o) in power.iter().zip(&original.power) {
        assert!((p.speed_mps.unwrap() - o.speed_mps.unwrap()).abs() < 1e-9);
    }
    // A given cloud is taken as it is.
    let with_cloud = dir.path().join("with-cloud");
    let cloud = world.join("cloud.ply");
    let done = ingest(
        &dir.path().join("plain.bag"),
        &with_cloud,
        &world,
        &["--cloud", cloud.to_str().unwrap()],
    );
    assert!(done.status.success(), "{}", text(&done));
    let read = |p: &Path| cotnav_data::cloud::PointCloud::read(p).unwrap();
    assert!(
        read(&with_cloud.join("cloud.ply")) == read(&cloud),
        "the given cloud is kept"
    );
    // So is the cloud of a PointCloud2 topic (the script writes cloud.ply on /cloud_map).
    let from_topic = dir.path().join("cloud-topic");
    let done = ingest(
        &dir.path().join("plain.bag"),
        &from_topic,
        &world,
        &["--cloud", "/cloud_map"],
    );
    assert!(done.status.success(), "{}", text(&done));
    assert!(
        read(&from_topic.join("cloud.ply")) == read(&cloud),
        "the topic's cloud is kept"
    );
    // The SL labels of the ingested dataset equal the original's.
    let plain = dir.path().join("plain");
    for root in [&world, &plain] {
        let labelled = cotnav(&["label", root.to_str().unwrap(), "--set", "sl"]);
        assert!(labelled.status.success(), "{}", text(&labelled));
    }
    let (mut same, mut total) = (0usize, 0usize);
    for k in &original.keyframes {
        let read = |root: &Path| {
            image::open(
                root.join("labels/sl")
                    .join(format!("{}.png", k.file_stem())),
            )
            .unwrap()
            .into_luma16()
            .into_raw()
        };
        let (a, b) = (read(&world), read(&plain));
        total += a.len();
        same += a.iter().zip(&b).filter(|(x, y)| x == y).count();
    }
    assert_eq!(
        same,
        total,
        "SL labels differ on {} of {total} pixels",
        total - same
    );
}

#[test]
fn a_broken_bag_or_a_wrong_topic_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "5", &[]).status.success());
    let unindexed = dir.path().join("unindexed.bag");
    dataset_to_bag(&world, &unindexed, &["--unindexed"]);
    let out = dir.path().join("out");
    let refused = ingest(&unindexed, &out, &world, &[]);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("index_pos is 0: the recording was interrupted"),
        "{}",
        text(&refused)
    );
    let truncated = dir.path().join("truncated.bag");
    dataset_to_bag(&world, &truncated, &["--truncate", "200000"]);
    let cut = ingest(&truncated, &out, &world, &[]);
    assert!(text(&cut).contains("it is truncated"), "{}", text(&cut));
    let bag = dir.path().join("ok.bag");
    dataset_to_bag(&world, &bag, &[]);
    let wrong = ingest(&bag, &out, &world, &["--battery", "/odom"]);
    assert!(
        text(&wrong)
            .contains("topic /odom: of type sensor_msgs/BatteryState, found nav_msgs/Odometry"),
        "{}",
        text(&wrong)
    );
    let missing = ingest(&bag, &out, &world, &["--rgb", "/nope"]);
    assert!(
        text(&missing).contains("topic /nope: present in the bag; it has /battery"),
        "{}",
        text(&missing)
    );
    assert!(!out.exists(), "nothing written on bad input");
}

#[test]
fn a_tum_folder_ingests_back_to_the_dataset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "6", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let tum = dir.path().join("tum");
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/dataset_to_tum.py");
    let written = std::process::Command::new(python())
        .arg(script)
        .arg(&world)
        .arg(&tum)
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", text(&written));
    let c = &original.spec.camera;
    let m = &c.base_t_camera;
    let offset = format!(
        "--base-frame-offset={}",
        m.translation
            .iter()
            .chain(&m.quaternion_xyzw)
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    let intrinsics = format!("{},{},{},{}", c.fx, c.fy, c.cx, c.cy);
    let power = tum.join("power.csv");
    let robot = world.join("dataset.toml");
    let ingest_tum = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "ingest",
            "tum",
            tum.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--power",
            power.to_str().unwrap(),
            "--intrinsics",
            &intrinsics,
            "--robot",
            robot.to_str().unwrap(),
            &offset,
        ];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    let out = dir.path().join("back");
    let done = ingest_tum(&out, &["--keyframe-distance", "0", "--keyframe-angle", "0"]);
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
        assert!((k.timestamp - o.timestamp).abs() < 1e-6);
        assert!((k.world_t_camera.translation() - o.world_t_camera.translation()).norm() < 1e-6);
        assert_eq!(back.read_rgb(k).unwrap(), original.read_rgb(o).unwrap());
        let (d1, d0) = (back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
        assert!(d1
            .as_raw()
            .iter()
            .zip(d0.as_raw())
            .all(|(x, y)| x.abs_diff(*y) <= 1));
    }
    for (s, o) in back.trajectory.iter().zip(&original.trajectory) {
        assert!((s.world_t_base.translation() - o.world_t_base.translation()).norm() < 1e-9);
    }
    assert_eq!(back.power, original.power);
    // A NaN in the battery log is refused with its line; nothing is written.
    let log = std::fs::read_to_string(tum.join("power.csv")).unwrap();
    let mut lines: Vec<String> = log.lines().map(String::from).collect();
    let fields: Vec<&str> = lines[3].split(',').collect();
    lines[3] = format!("{},NaN,{}", fields[0], fields[2..].join(","));
    std::fs::write(tum.join("power.csv"), lines.join("\n") + "\n").unwrap();
    let other = dir.path().join("nan");
    let refused = ingest_tum(&other, &[]);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("power.csv: line 4"),
        "{}",
        text(&refused)
    );
    assert!(!other.exists());
}

#[test]
fn suite_trains_a_recipe_on_each_world_and_on_worlds_held_out_whole() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = dir.path().join("recipe.toml");
    std::fs::write(
        &recipe,
        "height = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\nlabel_set = \"sl\"\n[model]\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 2\nlr = 1e-3\n",
    )
    .unwrap();
    let out = dir.path().join("suite");
    let args = [
        "suite",
        "--config",
        recipe.to_str().unwrap(),
        "--worlds",
        "3",
        "--first-seed",
        "4",
        "--run-seeds",
        "1,2",
        "--cross",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    let mut bad = args.to_vec();
    bad[10] = "3";
    let refused = cotnav(&bad);
    assert!(!refused.status.success());
    assert!(
        text(&refused).contains("cross 3: expected to train on 1 to 2 of the 3 worlds"),
        "{}",
        text(&refused)
    );
    assert!(!out.exists(), "nothing written on bad input");
    let output = cotnav(&args);
    assert!(output.status.success(), "{}", text(&output));
    let csv = std::fs::read_to_string(out.join("suite.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // 3 worlds x 2 seeds on their own, then the third world held out from 2 runs on the others.
    assert_eq!(rows.len(), 8, "{csv}");
    let held_out: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == "held-out").collect();
    assert_eq!(held_out.len(), 2);
    assert!(held_out.iter().all(|r| r[0] == "seed6-procedural"), "{csv}");
    for row in &rows {
        let (mse, baseline, ratio): (f64, f64, f64) = (
            row[6].parse().unwrap(),
            row[7].parse().unwrap(),
            row[8].parse().unwrap(),
        );
        assert!((mse / baseline - ratio).abs() < 1e-5, "{row:?}");
        let within: f64 = row[10].parse().unwrap();
        assert!(within > 50.0 && within <= 100.0, "{row:?}");
    }
    // "Labels alone" recomputed in two passes from the PNGs: the labels' mean, then the errors.
    let world = out.join("worlds/seed4-procedural");
    let read = |dir: &str| -> Vec<Vec<f64>> {
        let mut files: Vec<_> = std::fs::read_dir(world.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .collect();
        files.sort();
        files
            .iter()
            .map(|p| {
                let image = cotnav_data::images::read_gray16(p, None).unwrap();
                image.as_raw().iter().map(|&v| v as f64 / 1000.0).collect()
            })
            .collect()
    };
    let (gt, labels) = (read("gt"), read("labels/sl"));
    assert_eq!(gt.len(), labels.len());
    let pairs: Vec<(f64, f64)> = gt
        .iter()
        .zip(&labels)
        .flat_map(|(g, l)| g.iter().copied().zip(l.iter().copied()))
        .filter(|&(g, _)| g > 0.0)
        .collect();
    let known: Vec<f64> = pairs.iter().map(|p| p.1).filter(|&l| l > 0.0).collect();
    let mean = known.iter().sum::<f64>() / known.len() as f64;
    let alone: f64 = pairs
        .iter()
        .map(|&(g, l)| {
            if l > 0.0 {
                (l - g).powi(2)
            } else {
                (mean - g).powi(2)
            }
        })
        .sum();
    let baseline: f64 = pairs.iter().map(|&(g, _)| (mean - g).powi(2)).sum();
    let own = rows
        .iter()
        .find(|r| r[0] == "seed4-procedural" && r[1] == "own")
        .unwrap();
    let reported: f64 = own[13].parse().unwrap();
    assert!(
        (reported - alone / baseline).abs() < 1e-5,
        "{reported} vs {}",
        alone / baseline
    );
    assert!(reported < 1.0, "labels beat their own mean: {reported}");
    // The world of odd position wears variant set 1, written as PNGs it was rendered with.
    assert!(out.join("textures/variant-1/asphalt.png").is_file());
    assert!(out
        .join("worlds/seed5-variant-1/gt/shadow/000001.png")
        .is_file());
    // The held-out runs trained on both other worlds and tested the third whole.
    let metrics: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("runs/cross2-sl-run1/metrics.json")).unwrap(),
    )
    .unwrap();
    let per_dataset = metrics["per_dataset"].as_array().unwrap();
    assert_eq!(per_dataset.len(), 3);
    assert_eq!(per_dataset[2]["held_out"], true);
    assert_eq!(per_dataset[2]["test_keyframes"], 30);
    assert!(per_dataset[2]["test_mse_gt"].as_f64().unwrap() > 0.0);
    let md = std::fs::read_to_string(out.join("suite.md")).unwrap();
    assert!(
        md.contains("## Trained on the sl labels of seed4-procedural, seed5-variant-1 together"),
        "{md}"
    );
    assert!(
        md.contains("Over worlds, each by its worst run: median ratio"),
        "{md}"
    );
    // A second call reuses every finished run (same recipe, same labels) and writes the same figures.
    let again = cotnav(&args);
    assert!(again.status.success(), "{}", text(&again));
    assert_eq!(std::fs::read_to_string(out.join("suite.csv")).unwrap(), csv);
}
