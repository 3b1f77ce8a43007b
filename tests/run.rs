//! End-to-end: `cotnav run`, the live pipeline, against the batch commands on the same frames:
//! its final map equals `cotnav map --run` and its last plan `cotnav plan` on that map.

use crate::common::*;
use std::path::Path;

/// The map folder's two layers, as numpy reads them, compared cell by cell: whether both have
/// the same grid and observed cells, and the largest COT and distance difference.
fn compare_maps(a: &Path, b: &Path) -> String {
    let script = r#"
import sys, json, numpy as np
a, b = np.load(sys.argv[1] + "/cot.npy"), np.load(sys.argv[2] + "/cot.npy")
ia, ib = json.load(open(sys.argv[1] + "/map.json")), json.load(open(sys.argv[2] + "/map.json"))
assert a.shape == b.shape and ia["origin_m"] == ib["origin_m"], (a.shape, b.shape)
seen = np.isfinite(a[0])
assert (seen == np.isfinite(b[0])).all(), "observed cells differ"
print(int(seen.sum()), float(np.abs(a[0] - b[0])[seen].max()), float(np.abs(a[1] - b[1])[seen].max()))
"#;
    let out = std::process::Command::new(python())
        .args(["-c", script, a.to_str().unwrap(), b.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// ONNX Runtime's shared library of the test Python environment's onnxruntime.
fn ort_library() -> std::path::PathBuf {
    let out = std::process::Command::new(python())
        .args([
            "-c",
            "import glob, os, onnxruntime\nprint(sorted(glob.glob(os.path.join(os.path.dirname(onnxruntime.__file__), 'capi', 'libonnxruntime.so*')))[0])",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    std::path::PathBuf::from(String::from_utf8_lossy(&out.stdout).trim())
}

#[test]
fn the_live_pipeline_streams_the_batch_map_and_its_last_plan() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "4", &["--frames", "16"]).status.success());
    let labelled = cotnav(&["label", world.to_str().unwrap(), "--set", "sl"]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    let root = dir.path().display().to_string();
    let config = dir.path().join("tiny.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"tiny\"\noutput_dir = \"{root}/runs\"\nheight = 64\nwidth = 96\n[data]\ndataset = \"{root}/world\"\nlabel_set = \"sl\"\n[model]\nkind = \"unet-resnet\"\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 12\nlr = 1e-3\n"
        ),
    )
    .unwrap();
    let trained = train_bin(&["--config", config.to_str().unwrap()]);
    assert!(trained.status.success(), "{}", text(&trained));
    let run = dir.path().join("runs/tiny");
    let batch = dir.path().join("batch-map");
    map_of_run(&world, &run, &batch);
    // The goal: where the robot was 40 % into its drive, behind it at the end.
    let positions = base_positions(&world);
    let goal = &positions[positions.len() * 4 / 10];
    let live = dir.path().join("live");
    let streamed = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        &format!("--goal={goal}"),
        "--replan-every",
        "3",
        "--out",
        live.to_str().unwrap(),
    ]);
    assert!(streamed.status.success(), "{}", text(&streamed));
    says(&streamed, "16 frames at ");
    let compared = compare_maps(&live.join("map"), &batch);
    let figures: Vec<f64> = compared.split(' ').map(|v| v.parse().unwrap()).collect();
    assert!(figures[0] > 500.0, "{compared}: observed cells");
    assert!(
        figures[1] <= 1e-6 && figures[2] <= 1e-6,
        "{compared}: per-cell differences"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(live.join("run.json")).unwrap()).unwrap();
    let frames = report["per_frame"].as_array().unwrap();
    assert_eq!(frames.len(), 16);
    for (n, frame) in frames.iter().enumerate() {
        let replanned = !frame["plan"].is_null() || !frame["plan_error"].is_null();
        assert_eq!(replanned, n % 3 == 0 || n == 15, "frame {n} replanned");
        for stage in ["read", "inference", "projection", "merge", "plan"] {
            assert!(frame["ms"][stage].as_f64().unwrap() >= 0.0);
        }
    }
    assert!(report["fps"].as_f64().unwrap() > 0.0);
    // After the first plan the replanner repairs its search (D* Lite) rather than making it
    // again: some plans are repairs, and they cost what A* finds (below, for the last).
    let plans: Vec<&serde_json::Value> = frames
        .iter()
        .map(|f| &f["plan"])
        .filter(|p| !p.is_null())
        .collect();
    assert!(plans.len() >= 3, "{} plans", plans.len());
    assert_eq!(plans[0]["fresh"], true);
    assert!(
        plans[1..].iter().any(|p| p["fresh"] == false),
        "every plan was made afresh: {plans:?}"
    );
    // The animated view, read by an independent decoder (PIL): a frame per frame, the camera
    // and COT panels beside the 240-cell map window, the last plan drawn in red.
    let decoded = std::process::Command::new(python())
        .args([
            "-c",
            "import sys\nfrom PIL import Image\nim = Image.open(sys.argv[1])\nn = im.n_frames\nim.seek(n - 1)\nlast = im.convert('RGB')\nred = sum(1 for p in last.getdata() if p == (230, 30, 30))\nprint(n, im.size[0], im.size[1], red)",
            live.join("run.gif").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(decoded.status.success(), "{}", text(&decoded));
    let numbers: Vec<usize> = String::from_utf8_lossy(&decoded.stdout)
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(numbers[..3], [16, 160 + 240, 240], "frames, width, height");
    // One pixel per plan cell, less those under the robot's and the goal's markers.
    let cells = report["last_plan"]["cells"].as_u64().unwrap() as usize;
    assert!(
        (1..=cells).contains(&numbers[3]),
        "{} plan pixels in the last frame for a plan of {cells} cells",
        numbers[3]
    );
    // The last plan costs what `cotnav plan` finds on the final map from the same start.
    let last = &report["last_plan"];
    assert!(!last.is_null(), "{}", text(&streamed));
    let start = format!(
        "--start={},{}",
        last["start_m"][0].as_f64().unwrap(),
        last["start_m"][1].as_f64().unwrap()
    );
    let planned = cotnav(&[
        "plan",
        batch.to_str().unwrap(),
        &start,
        &format!("--goal={goal}"),
    ]);
    assert!(planned.status.success(), "{}", text(&planned));
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(batch.join("plan.json")).unwrap()).unwrap();
    // The same energy; among paths of equal energy the two searches may take other cells.
    let optimal = &plan["energy_optimal"];
    let (a, b) = (
        last["energy_over_mg_m"].as_f64().unwrap(),
        optimal["energy_over_mg_m"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-9, "energy {a} vs cotnav plan's {b}");
    // A rerun without --force is refused and leaves the run intact; bad options are refused
    // before anything is written.
    let before = files(&live);
    let again = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        &format!("--goal={goal}"),
        "--out",
        live.to_str().unwrap(),
    ]);
    assert!(!again.status.success());
    assert_eq!(files(&live), before);
    let other = dir.path().join("other");
    for (flag, value, says_what) in [
        (
            "--replan-every",
            "0",
            "--replan-every 0; expected at least 1",
        ),
        ("--rate", "-2", "--rate -2; expected a positive speed-up"),
        ("--goal", "north", "`north`: expected x,y in metres"),
        (
            "--provider",
            "vulkan",
            "unknown execution provider `vulkan`; expected cpu, cuda or tensorrt",
        ),
    ] {
        let mut args = vec![
            "run",
            world.to_str().unwrap(),
            "--run",
            run.to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
        ];
        let goal_flag = format!("--goal={goal}");
        if flag != "--goal" {
            args.push(&goal_flag);
        }
        let pair = format!("{flag}={value}");
        args.push(&pair);
        let refused = cotnav(&args);
        assert!(!refused.status.success(), "{flag} {value}");
        says(&refused, says_what);
        assert!(!other.exists(), "{flag} {value}: nothing written");
    }
    // ONNX Runtime: the run exported, each keyframe predicted by both engines in-process (within
    // 1e-4 per pixel), and `cotnav run --onnx` maps what burn maps.
    let onnx = dir.path().join("tiny.onnx");
    let exported = cotnav(&[
        "export",
        "--run",
        run.to_str().unwrap(),
        "--out",
        onnx.to_str().unwrap(),
    ]);
    assert!(exported.status.success(), "{}", text(&exported));
    let library = ort_library();
    let dataset = cotnav_data::Dataset::open(&world).unwrap();
    let max_depth = dataset.spec.camera.max_depth_m;
    let mut burn = cotnav_robot::engine::BurnEngine::open(&run, max_depth).unwrap();
    let mut ort = cotnav_robot::engine::OrtEngine::open(
        &onnx,
        &library,
        cotnav_robot::engine::OrtProvider::Cpu,
    )
    .unwrap();
    use cotnav_robot::engine::CotEngine;
    let mut worst = 0.0f32;
    for k in &dataset.keyframes {
        let sample = cotnav_train::samples::load_rgbd(&dataset, k).unwrap();
        let (a, b) = (
            burn.predict(k, &sample).unwrap(),
            ort.predict(k, &sample).unwrap(),
        );
        assert_eq!(a.len(), 80 * 60);
        for (x, y) in a.iter().zip(&b) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(
        worst <= 1e-4,
        "ONNX Runtime vs burn: {worst} per pixel at worst"
    );
    let live_ort = dir.path().join("live-ort");
    let streamed = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
        &format!("--ort-lib={}", library.display()),
        &format!("--goal={goal}"),
        "--no-view",
        "--out",
        live_ort.to_str().unwrap(),
    ]);
    assert!(streamed.status.success(), "{}", text(&streamed));
    says(&streamed, "ONNX Runtime (CPUExecutionProvider)");
    assert!(!live_ort.join("run.gif").exists(), "--no-view");
    let compared = compare_maps(&live_ort.join("map"), &live.join("map"));
    let cot_difference: f64 = compared.split(' ').nth(1).unwrap().parse().unwrap();
    assert!(cot_difference <= 1e-4, "{compared}");
    // A provider the library lacks (the test environment's wheel is the CPU build) is refused
    // by name, before anything is written.
    let refused = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
        &format!("--ort-lib={}", library.display()),
        "--provider=cuda",
        &format!("--goal={goal}"),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    says(&refused, "has no CUDAExecutionProvider; use --provider cpu");
    assert!(!other.exists());
    // An ONNX file without cotnav's metadata is refused naming what is missing.
    let bare = dir.path().join("bare.onnx");
    let stripped = std::process::Command::new(python())
        .args([
            "-c",
            "import sys, onnx\nm = onnx.load(sys.argv[1])\ndel m.metadata_props[:]\nonnx.save(m, sys.argv[2])",
            onnx.to_str().unwrap(),
            bare.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(stripped.status.success(), "{}", text(&stripped));
    let refused = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--onnx",
        bare.to_str().unwrap(),
        &format!("--ort-lib={}", library.display()),
        &format!("--goal={goal}"),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    says(&refused, "bare.onnx: no `input_normalisation` metadata");
    assert!(!other.exists());
    // A goal far outside anything the robot saw: the run completes and says why there is no
    // plan.
    let far = cotnav(&[
        "run",
        world.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        "--goal=500,500",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(far.status.success(), "{}", text(&far));
    says(
        &far,
        "no plan at the last frame: goal (500.00, 500.00) is outside the map",
    );
}

/// Exports an untrained small U-Net for `height` x `width` inputs to `out`.
fn export_untrained(out: &Path, height: usize, width: usize) {
    let (height, width) = (height.to_string(), width.to_string());
    let exported = cotnav(&[
        "export",
        "--model",
        "unet-resnet",
        "--size",
        "small",
        "--height",
        &height,
        "--width",
        &width,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(exported.status.success(), "{}", text(&exported));
}

#[test]
fn a_bag_replays_as_the_dataset_ingested_from_it_and_a_missing_topic_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "6", &["--frames", "12"]).status.success());
    let bag = dir.path().join("world.bag");
    dataset_to_bag(&world, &bag, &[]);
    // An untrained network is enough: both replays must map the same frames the same way.
    let onnx = dir.path().join("small.onnx");
    export_untrained(&onnx, 64, 96);
    let offset = base_frame_offset(&cotnav_data::Dataset::open(&world).unwrap().spec.camera);
    let robot = world.join("dataset.toml");
    let bag_flags = |rgb: &'static str| {
        vec![
            "--rgb".to_string(),
            rgb.to_string(),
            "--depth=/camera/depth/image_rect_raw".into(),
            "--camera-info=/camera/color/camera_info".into(),
            "--odom=/odom".into(),
            "--battery=/battery".into(),
            format!("--robot={}", robot.display()),
            offset.clone(),
        ]
    };
    let ingested = dir.path().join("ingested");
    let mut args: Vec<String> = vec!["ingest".into(), "bag".into(), bag.display().to_string()];
    args.extend(["--out".into(), ingested.display().to_string()]);
    args.extend(bag_flags("/camera/color/image_raw"));
    let done = cotnav(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(done.status.success(), "{}", text(&done));
    let positions = base_positions(&ingested);
    let goal = format!("--goal={}", positions[positions.len() * 4 / 10]);
    let ort = format!("--ort-lib={}", ort_library().display());
    let replay = |recording: &Path, out: &Path, flags: Vec<String>| {
        let mut args: Vec<String> = vec!["run".into(), recording.display().to_string()];
        args.extend(["--onnx".into(), onnx.display().to_string(), ort.clone()]);
        args.extend([goal.clone(), "--no-view".into(), "--out".into()]);
        args.push(out.display().to_string());
        args.extend(flags);
        cotnav(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let from_dataset = dir.path().join("from-dataset");
    let streamed = replay(&ingested, &from_dataset, vec![]);
    assert!(streamed.status.success(), "{}", text(&streamed));
    let from_bag = dir.path().join("from-bag");
    let streamed = replay(&bag, &from_bag, bag_flags("/camera/color/image_raw"));
    assert!(streamed.status.success(), "{}", text(&streamed));
    says(&streamed, "read ");
    let compared = compare_maps(&from_bag.join("map"), &from_dataset.join("map"));
    let figures: Vec<f64> = compared.split(' ').map(|v| v.parse().unwrap()).collect();
    assert!(figures[0] > 100.0, "{compared}: observed cells");
    assert_eq!((figures[1], figures[2]), (0.0, 0.0), "{compared}");
    let report = |dir: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap()
    };
    let (a, b) = (report(&from_bag), report(&from_dataset));
    assert_eq!(a["frames"], b["frames"]);
    assert_eq!(
        a["last_plan"]["energy_over_mg_m"],
        b["last_plan"]["energy_over_mg_m"]
    );
    // The bag's dataset was only a step: the output holds what a dataset's replay writes.
    let names = |dir: &Path| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    };
    assert_eq!(names(&from_bag), names(&from_dataset));
    // A topic the bag lacks is named; a bare bag and a dataset with topic flags are refused;
    // nothing is written.
    let other = dir.path().join("other");
    let missing = replay(&bag, &other, bag_flags("/camera/nope"));
    assert!(!missing.status.success());
    says(&missing, "/camera/nope");
    let bare = replay(&bag, &other, vec![]);
    assert!(!bare.status.success());
    says(&bare, "a bag needs the flags `cotnav ingest bag` takes");
    let mixed = replay(&ingested, &other, bag_flags("/camera/color/image_raw"));
    assert!(!mixed.status.success());
    says(&mixed, "is a dataset folder; the topic flags");
    assert!(!other.exists());
    // A network whose input is smaller than the frames (80x60) is refused with the export that
    // fits; one larger takes them padded, as burn pads them (above).
    let narrow = dir.path().join("narrow.onnx");
    export_untrained(&narrow, 64, 64);
    let refused = cotnav(&[
        "run",
        ingested.to_str().unwrap(),
        "--onnx",
        narrow.to_str().unwrap(),
        &ort,
        &goal,
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    says(
        &refused,
        "frames of 80x60 are larger than the ONNX file's 64x64 input; export it with --height 64 --width 96",
    );
    assert!(!other.exists());
}
