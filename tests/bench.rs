//! Smoke tests of every `cotnav bench` on tiny sizes: each runs, prints its figure as a median
//! of the asked number of runs with the fastest and slowest, and the thread count.

use crate::common::*;
use std::process::Command;

/// Every "M UNIT (min A, max B; N runs)" of `printed`: (M, A, B, N).
fn spreads(printed: &str) -> Vec<(f64, f64, f64, usize)> {
    let pieces: Vec<&str> = printed.split(" (min ").collect();
    pieces
        .windows(2)
        .map(|w| {
            let before: Vec<&str> = w[0].split_whitespace().collect();
            let median = before[before.len() - 2].parse().unwrap();
            let (min, rest) = w[1].split_once(", max ").unwrap();
            let (max, rest) = rest.split_once("; ").unwrap();
            let runs = rest.split_once(" runs)").unwrap().0;
            (
                median,
                min.parse().unwrap(),
                max.parse().unwrap(),
                runs.parse().unwrap(),
            )
        })
        .collect()
}

/// Runs `cotnav bench ARGS` on 2 threads and checks that it printed `figures` spreads of
/// `runs` runs each, the thread count, and nothing out of order.
fn bench(args: &[&str], figures: usize, runs: usize) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_cotnav"))
        .arg("bench")
        .args(args)
        .env("COTNAV_PYTHON", python())
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let printed = text(&output);
    let found = spreads(&printed);
    assert_eq!(found.len(), figures, "{printed}");
    for (median, min, max, n) in found {
        assert!(min > 0.0 && min <= median && median <= max, "{printed}");
        assert_eq!(n, runs, "{printed}");
    }
    assert!(printed.contains("2 threads"), "{printed}");
    printed
}

#[test]
fn bench_synth_map_plan_run_and_label_print_medians_of_their_runs() {
    bench(
        &["synth", "--preset", "tiny", "--frames", "2", "--runs", "2"],
        2,
        2,
    );
    let map = bench(
        &["map", "--frames", "3", "--model-frames", "1", "--runs", "2"],
        3,
        2,
    );
    assert!(map.contains("cells observed"), "{map}");
    bench(&["plan", "--size", "150", "--runs", "3"], 3, 3);
    let run = bench(
        &["run", "--frames", "4", "--model-frames", "0", "--runs", "2"],
        1,
        2,
    );
    assert!(
        run.contains("run 640x480, 4 frames x 2 replays, replanning every frame"),
        "{run}"
    );
    assert!(run.contains("projection + merge + plan "), "{run}");
    let label = bench(
        &["label", "--preset", "tiny", "--frames", "3", "--runs", "2"],
        2,
        2,
    );
    assert!(label.contains("label sl 80x60, 3 keyframes"), "{label}");
}

#[test]
fn bench_ingest_times_ros1_and_ros2_bags_written_by_rosbags() {
    // The same images as a ROS1 bag and as ROS2 bags of both storages: two figures each.
    let printed = bench(&["ingest", "--frames", "2", "--runs", "2"], 6, 2);
    for format in ["ros1, none", "ros2-sqlite3", "ros2-mcap"] {
        assert!(
            printed.contains(&format!("ingest bag ({format})")),
            "{printed}"
        );
    }
    assert!(printed.contains("2 keyframes"), "{printed}");
    assert!(
        printed.contains("x the time of the first format"),
        "{printed}"
    );
    // Each format beside the Python twin reading the same bag (rosbags) and writing its images
    // (OpenCV).
    assert_eq!(
        printed.matches("x the rosbags + OpenCV twin's ").count(),
        3,
        "{printed}"
    );
}

#[test]
fn bench_camera_times_each_conversion_beside_opencv() {
    // Seven conversions of one 640x480 keyframe, each beside OpenCV's time (the RVL reader
    // beside OpenCV's PNG decoding of the same depth), the twin on the same 2 threads.
    let printed = bench(&["camera", "--runs", "2"], 7, 2);
    assert!(
        printed.contains("camera images 640x480, 2 threads, against opencv 4.13.0, 2 threads"),
        "{printed}"
    );
    for name in [
        "bayer",
        "yuv422",
        "rectify-map",
        "rectify-rgb",
        "rectify-depth",
        "depth-png",
    ] {
        let line = printed
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name}: ")))
            .unwrap_or_else(|| panic!("{name}: {printed}"));
        let ratio: f64 = line
            .rsplit_once(": ")
            .and_then(|(_, r)| r.strip_suffix('x'))
            .and_then(|r| r.parse().ok())
            .unwrap_or_else(|| panic!("{line}"));
        assert!(ratio > 0.0 && ratio.is_finite(), "{line}");
    }
    assert!(
        printed.contains("OpenCV reads no RVL: ") && printed.contains("x its PNG decoding"),
        "{printed}"
    );
}

#[test]
fn bench_model_prints_each_network_beside_its_pytorch_twin() {
    let printed = bench(
        &["model", "--size", "tiny", "--runs", "2", "--rounds", "3"],
        0,
        2,
    );
    assert!(printed.contains("2 threads on both sides"), "{printed}");
    assert!(printed.contains("3 rounds of 2 runs a side"), "{printed}");
    // | model | config | input | ms [min-max] | PyTorch ms [min-max] | ratio | backend |
    let row = |kind: &str| -> Vec<String> {
        printed
            .lines()
            .find(|l| l.starts_with(&format!("| {kind} | tiny")))
            .unwrap_or_else(|| panic!("{printed}"))
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let bracketed = |cell: &str| -> [f64; 3] {
        let (median, range) = cell.split_once(" [").unwrap();
        let (lo, hi) = range.trim_end_matches(']').split_once('-').unwrap();
        [median, lo, hi].map(|v| v.parse().unwrap())
    };
    for kind in ["unet-resnet", "nested-autoencoder"] {
        let cells = row(kind);
        let (ours, twin) = (bracketed(&cells[4]), bracketed(&cells[5]));
        for [m, lo, hi] in [ours, twin] {
            assert!(lo > 0.0 && lo <= m && m <= hi, "{cells:?}");
        }
        // The median of three rounds' ratios, each between our fastest run over the twin's
        // slowest and our slowest over its fastest.
        let (ratio, rounds) = ratio_and_rounds(&cells[6]);
        assert_eq!(rounds.len(), 3, "{cells:?}");
        assert_eq!(ratio, rounds[1], "{cells:?}");
        assert!(rounds.windows(2).all(|w| w[0] <= w[1]), "{cells:?}");
        for r in rounds {
            assert!(
                ours[1] / twin[2] - 0.006 <= r && r <= ours[2] / twin[1] + 0.006,
                "{cells:?}"
            );
        }
    }
    // No twin of cotnav's tiny AsymFormer, nor of DFormer and CMX without their official
    // checkouts: their rows say so.
    for kind in ["asymformer", "dformer", "cmx"] {
        assert_eq!(row(kind)[6], "-", "{kind}");
    }
}

#[test]
fn no_pytorch_skips_the_twins_and_asymformer_src_must_be_a_checkout() {
    // With --no-pytorch no Python is run: a missing one is not even looked for.
    let without = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_cotnav"))
            .arg("bench")
            .args(args)
            .env("COTNAV_PYTHON", "/nonexistent/python")
            .output()
            .unwrap()
    };
    let model = without(&["model", "--size", "tiny", "--runs", "1", "--no-pytorch"]);
    assert!(model.status.success(), "{}", text(&model));
    let printed = text(&model);
    let row = printed
        .lines()
        .find(|l| l.starts_with("| unet-resnet | tiny"))
        .unwrap_or_else(|| panic!("{printed}"));
    assert_eq!(row.split('|').nth(5).unwrap().trim(), "-", "{row}");
    let small = [
        "train",
        "--size",
        "tiny",
        "--model",
        "unet-resnet",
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
    ];
    let train = without(&[&small[..], &["--no-pytorch"]].concat());
    assert!(train.status.success(), "{}", text(&train));
    let model = ["model", "--size", "tiny", "--runs", "1"];
    for (args, flag, src, expected) in [
        (
            &small[..],
            "--asymformer-src",
            "/nonexistent/AsymFormer",
            "--asymformer-src /nonexistent/AsymFormer: no src/AsymFormer.py there",
        ),
        (
            &model[..],
            "--dformer-src",
            "/nonexistent/DFormer",
            "--dformer-src /nonexistent/DFormer: no models/encoders/DFormer.py there; expected a checkout of VCIP-RGBD/DFormer",
        ),
        (
            &model[..],
            "--cmx-src",
            "/nonexistent/CMX",
            "--cmx-src /nonexistent/CMX: no models/encoders/dual_segformer.py there; expected a checkout of huaaaliu/RGBX_Semantic_Segmentation",
        ),
    ] {
        let refused = Command::new(env!("CARGO_BIN_EXE_cotnav"))
            .arg("bench")
            .args(args)
            .args([flag, src])
            .env("COTNAV_PYTHON", python())
            .output()
            .unwrap();
        assert!(!refused.status.success(), "{flag}");
        says(&refused, expected);
    }
}

#[test]
fn a_device_that_cannot_run_is_refused_by_name_before_anything_is_timed() {
    // Refused before any Python is run: a missing one is not even looked for.
    let refused = |args: &[&str], expected: &str| {
        let output = Command::new(env!("CARGO_BIN_EXE_cotnav"))
            .arg("bench")
            .args(args)
            .env("COTNAV_PYTHON", "/nonexistent/python")
            .output()
            .unwrap();
        assert!(!output.status.success(), "{args:?}");
        says(&output, expected);
    };
    let train = ["train", "--size", "tiny", "--steps", "1", "--batch", "1"];
    refused(
        &[&train[..], &["--device", "cuda", "--backend", "flex"]].concat(),
        "device: flex runs on the CPU only; use backend = \"tch\"",
    );
    refused(
        &["model", "--size", "tiny", "--device", "gpu"],
        "invalid value 'gpu' for '--device <DEVICE>': unknown device `gpu`; expected cpu, cuda or cuda:N",
    );
    refused(
        &[&train[..], &["--backend", "torch"]].concat(),
        "invalid value 'torch' for '--backend <BACKEND>': unknown backend `torch`; expected flex or tch",
    );
    // Without --backend a CUDA device is benched on LibTorch alone: this build has none, or a
    // LibTorch that sees no 100th GPU (a CPU build, or a CUDA build's count).
    let expected = if cfg!(feature = "tch") {
        "device: `cuda:99`: "
    } else {
        "backend: `tch` is not built in (this build has flex)"
    };
    refused(&[&train[..], &["--device", "cuda:99"]].concat(), expected);
}

#[test]
fn the_pytorch_twins_refuse_a_device_their_pytorch_cannot_run_on() {
    let scripts = repo().join("scripts/reference");
    for script in ["bench_train.py", "bench_models.py"] {
        for (device, expected) in [
            ("mps", "--device mps; expected cpu, cuda or cuda:N"),
            ("cuda:x", "--device cuda:x; expected cpu, cuda or cuda:N"),
            ("cuda:99", "--device cuda:99: this PyTorch (2.9.0"),
        ] {
            let output = Command::new(python())
                .arg(scripts.join(script))
                .args(["--device", device, "--serve"])
                .stdin(std::process::Stdio::null())
                .output()
                .unwrap();
            assert_eq!(
                output.status.code(),
                Some(1),
                "{script} {device}: {}",
                text(&output)
            );
            says(&output, expected);
        }
    }
}
