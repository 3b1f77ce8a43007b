//! End-to-end: `train` and `cotnav eval`: a tiny run, refused configs, resume after a kill, `cotnav
//! bench train`.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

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
    // The first run says it makes the synthetic world before it trains.
    let world = dir.path().join("cache/tiny-seed1");
    says(
        &output,
        &format!("generating the synthetic world into {}", world.display()),
    );
    // stderr is a pipe here, as under nohup or CI: plain progress lines instead of a bar.
    says(&output, "training: 1/2 steps, loss ");
    says(&output, "training: 2/2 steps, loss ");
    assert!(dir
        .path()
        .join("runs/tiny/latest-00000002.model.bpk")
        .is_file());
    // Without --height/--width a run exports at the size it was trained at.
    let exported = export_verifies(
        &["--run", dir.path().join("runs/tiny").to_str().unwrap()],
        &dir.path().join("asymformer.onnx"),
        &["rgb", "depth"],
        &["cot"],
        "asymformer tiny",
    );
    assert!(exported.contains("inputs rgb [1, 3, 32, 64]"), "{exported}");
    // --max-depth replaces the dataset's depth range as the file's normalisation.
    let deeper = dir.path().join("deeper.onnx");
    let made = cotnav(&[
        "export",
        "--run",
        dir.path().join("runs/tiny").to_str().unwrap(),
        "--max-depth",
        "7.5",
        "--out",
        deeper.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", text(&made));
    let view = cotnav_export::verify::run(&deeper, &[]).unwrap().view;
    assert_eq!(view.metadata["max_depth_m"], "7.5");
    // --print-config prints the config with --set applied, and trains nothing.
    let printed = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        "name=\"printed\"",
        "--set",
        "optim.lr=0.25",
        "--print-config",
    ]);
    assert!(printed.status.success(), "{}", text(&printed));
    let shown: toml::Value = toml::from_str(&String::from_utf8_lossy(&printed.stdout)).unwrap();
    assert_eq!(shown["optim"]["lr"].as_float(), Some(0.25));
    assert_eq!(shown["model"]["kind"].as_str(), Some("asymformer"));
    assert!(!dir.path().join("runs/printed").exists());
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
    says(
        &bad,
        "--set optim.learning_rate: unknown field `learning_rate`",
    );
    // --help lists every key, an unset one too.
    let help = train_bin(&["--help"]);
    says(&help, "lr = ");
    says(&help, "[optim]");
    let size = train_bin(&["--config", config.to_str().unwrap(), "--set", "height=30"]);
    says(&size, "height/width: input of 30x64");
    let missing = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        "data.dataset=\"/nonexistent\"",
    ]);
    says(
        &missing,
        "data.dataset: /nonexistent is not a dataset folder",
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
    says(&unlabelled, "expected the `sl` labels (run `cotnav label");
    assert!(
        !dir.path().join("runs/unlabelled").exists(),
        "nothing is written before the checks pass"
    );
    // eval --dataset: every keyframe of another labelled recording.
    let labelled = cotnav(&["label", world.to_str().unwrap(), "--set", "sl"]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    let elsewhere = cotnav(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--dataset",
        world.to_str().unwrap(),
    ]);
    assert!(elsewhere.status.success(), "{}", text(&elsewhere));
    let keyframes = cotnav_data::Dataset::open(&world).unwrap().keyframes.len();
    says(
        &elsewhere,
        &format!(": {keyframes} keyframes, MSE vs labels "),
    );
    assert!(
        !text(&elsewhere).contains(&expected),
        "{}",
        text(&elsewhere)
    );
    // --json: the same figures as a file; the synthetic world's unshadowed twin gives every
    // terrain seen in shadow its twin's error on the same pixels, and a twin that is the
    // recorded RGB itself gives exactly the in-shadow error.
    let terrain_rows = |json: &Path| -> Vec<serde_json::Value> {
        let eval = cotnav(&[
            "eval",
            "--run",
            run.to_str().unwrap(),
            "--dataset",
            world.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(eval.status.success(), "{}", text(&eval));
        let figures: serde_json::Value =
            serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap();
        assert_eq!(figures["keyframes"].as_u64(), Some(keyframes as u64));
        figures["mae_per_terrain"].as_array().unwrap().clone()
    };
    let shadowed = |rows: &[serde_json::Value]| -> Vec<serde_json::Value> {
        rows.iter()
            .filter(|r| r["shadow_pixels"].as_u64().unwrap() > 0)
            .cloned()
            .collect()
    };
    let twin_rows = shadowed(&terrain_rows(&dir.path().join("twin.json")));
    assert!(!twin_rows.is_empty(), "no surface seen in shadow");
    for row in &twin_rows {
        assert!(row["mae_shadow_unshadowed"].is_f64(), "{row}");
    }
    let twins = world.join("gt/unshadowed");
    for entry in std::fs::read_dir(world.join("rgb")).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), twins.join(entry.file_name())).unwrap();
    }
    for row in shadowed(&terrain_rows(&dir.path().join("same.json"))) {
        let (shadow, twin) = (
            row["mae_shadow"].as_f64().unwrap(),
            row["mae_shadow_unshadowed"].as_f64().unwrap(),
        );
        assert!((shadow - twin).abs() < 1e-6, "{row}");
    }
    // C-SAM labels come from `cotnav confidence`, and the hint says so.
    let c_sam = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        &format!("data.dataset=\"{}\"", world.display()),
        "--set",
        "data.label_set=\"c-sam\"",
        "--set",
        "name=c-sam",
    ]);
    assert!(!c_sam.status.success());
    says(
        &c_sam,
        &format!("(run `cotnav confidence {}`)", world.display()),
    );
    // One keyframe cannot be split into train, validation and test: refused before training,
    // not after it when the report finds no test keyframe.
    let single = dir.path().join("single");
    assert!(synth(&single, "3", &["--frames", "1"]).status.success());
    let labelled = cotnav(&["label", single.to_str().unwrap(), "--set", "sl"]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    let one = train_bin(&[
        "--config",
        config.to_str().unwrap(),
        "--set",
        &format!("data.dataset=\"{}\"", single.display()),
        "--set",
        "name=one",
    ]);
    assert!(!one.status.success());
    says(&one, "1 keyframe(s); a trained recording needs at least 3");
    assert!(!dir.path().join("runs/one").exists());
    let zero = synth(&dir.path().join("zero"), "3", &["--frames", "0"]);
    assert!(!zero.status.success());
    says(&zero, "--frames 0; expected at least 1 keyframe");
    assert!(!dir.path().join("zero").exists());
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

/// Waits until `file` exists while `child` runs: panics if the child exits first or after
/// five minutes, rather than spinning for ever.
fn wait_for(file: &Path, child: &mut std::process::Child) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while !file.is_file() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the run exited ({status}) before writing {}",
                file.display()
            );
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no {} after 5 minutes",
            file.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

/// The tensors of a run's `latest` checkpoint by name.
fn latest_weights(run: &Path) -> Vec<(String, Vec<u8>)> {
    let run = cotnav_train::checkpoint::RunDir {
        root: run.to_path_buf(),
    };
    run.weights("latest").unwrap()
}

#[test]
fn ctrl_c_says_how_to_resume_and_exits_130() {
    let dir = tempfile::tempdir().unwrap();
    let config = resumable_config(dir.path(), "stopped");
    let mut child = Command::new(env!("CARGO_BIN_EXE_train"))
        .args(["--config", config.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let state = dir.path().join("runs/stopped/latest.state.json");
    wait_for(&state, &mut child);
    let sent = Command::new("kill")
        .args(["-s", "INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(130), "{}", text(&output));
    says(&output, "interrupted; `train --config ");
    says(&output, "--resume` continues");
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
    wait_for(&state, &mut child);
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
    says(
        &resumed,
        &format!("from its latest checkpoint, step {step} of 16"),
    );
    // The resumed run's curve is the whole run's, the same as the uninterrupted one's.
    let losses = |run: &str| -> Vec<f64> {
        let m: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.path().join(format!("runs/{run}/metrics.json"))).unwrap(),
        )
        .unwrap();
        m["losses"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    assert_eq!(losses("killed"), losses("full"));
    let k = killed.to_str().unwrap();
    let again = train_bin(&["--config", k, "--resume"]);
    assert!(again.status.success(), "{}", text(&again));
    says(&again, "no step trained (the run had finished)");
    let changed = train_bin(&["--config", k, "--resume", "--set", "height=64"]);
    assert!(!changed.status.success());
    says(
        &changed,
        "--resume with another height than the run was trained with",
    );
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
            "3",
            "--rounds",
            "2",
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
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let out = text(&output);
    says(&output, "kernels on flex: convolution im2col + GEMM");
    says(&output, "batch 1 at 32x64 on cpu, ");
    // The two sides run on one thread count (here 1, from RAYON_NUM_THREADS), printed once.
    says(&output, "1 threads on both sides");
    assert!(
        out.lines()
            .any(|l| l.starts_with("| asymformer | tiny | flex | ")),
        "{out}"
    );
    let row = out
        .lines()
        .find(|l| l.starts_with("| unet-resnet | tiny | flex | "))
        .unwrap_or_else(|| panic!("{out}"));
    // | unet-resnet | tiny | flex | step [min-max] | forward | backward | optimizer | PyTorch
    // step [min-max] (f / b / o) | ratio |: medians of the 3 timed steps, within their range.
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    let bracketed = |cell: &str| -> [f64; 3] {
        let (median, rest) = cell.split_once(" [").unwrap();
        let (lo, rest) = rest.split_once('-').unwrap();
        let hi = rest.split_once(']').unwrap().0;
        [median, lo, hi].map(|v| v.parse().unwrap())
    };
    let (ours, twin) = (bracketed(cells[4]), bracketed(cells[8]));
    for [m, lo, hi] in [ours, twin] {
        assert!(lo > 0.0 && lo <= m && m <= hi, "{row}");
    }
    says(&output, "2 rounds of 3 timed steps a side");
    // The ratio is the median of the two rounds' ratios, each listed, and each round's ratio
    // lies between our fastest step over the twin's slowest and our slowest over its fastest.
    let (ratio, rounds) = ratio_and_rounds(cells[9]);
    assert_eq!(rounds.len(), 2, "{row}");
    assert!(
        (ratio - (rounds[0] + rounds[1]) / 2.0).abs() <= 0.006,
        "{row}"
    );
    for r in rounds {
        assert!(
            ours[1] / twin[2] - 0.006 <= r && r <= ours[2] / twin[1] + 0.006,
            "{row}"
        );
    }
}

/// A world of two modes from recording to plan: labels per mode, a network with a channel per
/// mode (trained by `train`), its ONNX file with an output per mode checked in ONNX Runtime,
/// and its map of a layer per mode.
#[test]
fn a_run_on_a_world_of_two_modes_exports_and_maps_every_mode() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    let made = synth(
        &world,
        "14",
        &["--modes", "drive,crawl", "--mode-leg-m", "3"],
    );
    assert!(made.status.success(), "{}", text(&made));
    let labelled = cotnav(&["label", world.to_str().unwrap(), "--set", "sl"]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    says(&labelled, "mode crawl: ");
    let config = dir.path().join("modes.toml");
    let root = dir.path().display().to_string();
    std::fs::write(
        &config,
        format!(
            "name = \"modes\"\noutput_dir = \"{root}/runs\"\nheight = 32\nwidth = 64\n[data]\ndataset = \"{}\"\nlabel_set = \"sl\"\n[model]\nkind = \"unet-resnet\"\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 2\nlr = 1e-2\n",
            world.display()
        ),
    )
    .unwrap();
    let trained = train_bin(&["--config", config.to_str().unwrap()]);
    assert!(trained.status.success(), "{}", text(&trained));
    says(&trained, "mode drive: test MSE vs its gt ");
    says(&trained, "mode crawl: test MSE vs its gt ");
    let run = dir.path().join("runs/modes");
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("## Per locomotion mode"), "{report}");
    let exported = export_verifies(
        &["--run", run.to_str().unwrap()],
        &dir.path().join("modes.onnx"),
        &["rgb", "depth"],
        &["cot_drive", "cot_crawl"],
        "unet-resnet small",
    );
    assert!(exported.contains("cot_crawl"), "{exported}");
    let maps = dir.path().join("map");
    let mapped = map_of_run(&world, &run, &maps);
    says(&mapped, "mode crawl: against world/cot_crawl.npy: MAE ");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("map.json")).unwrap()).unwrap();
    assert_eq!(info["modes"], serde_json::json!(["drive", "crawl"]));
    // Each layer is the network's own channel: the two differ.
    let (drive, crawl) = (
        std::fs::read(maps.join("cot.npy")).unwrap(),
        std::fs::read(maps.join("cot_crawl.npy")).unwrap(),
    );
    assert_eq!(drive.len(), crawl.len());
    assert_ne!(drive, crawl);
}
