//! End-to-end: `cotnav confidence` (C-SAM), `cotnav ablate` (Table II), and exporting and mapping
//! the runs they make.

use crate::common::*;

#[test]
fn confidence_writes_c_sam_over_sl_sam_and_refuses_bad_input_writing_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "4", &[]).status.success());
    let d = world.to_str().unwrap();
    let missing = cotnav(&["confidence", d, "--set", "steps=1"]);
    assert!(!missing.status.success());
    says(&missing, "expected the `sl-sam` labels (run `cotnav label");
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
    says(&none, "no traversable mask in any keyframe");
    std::fs::remove_dir_all(&sl_sam).unwrap();
    std::fs::rename(&saved, &sl_sam).unwrap();
    let sam = cotnav(&["confidence", d, "--set", "steps=1", "--set", "masks=sam"]);
    assert!(!sam.status.success());
    says(&sam, "no masks for keyframe");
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
        "--preview",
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
        let (before, after) = (read("sl-sam"), read("c-sam"));
        assert_eq!(before.len(), after.len());
        for (a, b) in before.iter().zip(after) {
            assert!(*a == b || (*a == 0 && b == 2000), "{name:?}: {a} -> {b}");
        }
    }
    // The plot (640 x 360) framed by its title, axes and legend.
    let picture = image::open(c_sam.join("confidence.png")).unwrap();
    assert!(
        picture.width() > 640 + 200 && picture.height() == 360 + 45,
        "{:?}",
        (picture.width(), picture.height())
    );
    // The previews: each keyframe's image (80 x 60) above its legend strip.
    let preview = image::open(c_sam.join("preview/000001.png")).unwrap();
    assert!(
        preview.width() >= 200 && preview.height() > 60 + 40,
        "{:?}",
        (preview.width(), preview.height())
    );
    // Settings that turn mostly terrain are warned about (judged on gt), others are not.
    let on_obstacles = stats["turned_on_gt_obstacles_pct"].as_f64();
    assert_eq!(
        text(&ok).contains("warning: only"),
        on_obstacles.is_some_and(|p| p < 50.0),
        "{on_obstacles:?}: {}",
        text(&ok)
    );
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
    says(
        &model,
        "error_model: unknown variant `gamma`, expected `normal` or `lognormal`",
    );
    let bogus = cotnav(&["confidence", d, "--set", "score=bogus"]);
    says(
        &bogus,
        "score: unknown variant `bogus`, expected `latent` or `reconstruction`",
    );
    let reconstruction = cotnav(&[
        "confidence",
        d,
        "--set",
        "steps=1",
        "--set",
        "score=reconstruction",
        "--force",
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
    // Each MSE is the test MSE against gt/ of its run: `cotnav eval` of the run's best
    // checkpoint prints the same figure.
    for row in &rows[1..] {
        let mse: f64 = row[2].parse().unwrap();
        let run = dir
            .path()
            .join(format!("runs/tiny/runs/{}-unet-resnet-tiny", row[0]));
        let eval = cotnav(&["eval", "--run", run.to_str().unwrap()]);
        assert!(eval.status.success(), "{}", text(&eval));
        let printed = text(&eval);
        let gt: f64 = printed
            .split(", vs gt ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{printed}"));
        assert!(
            mse > 0.0 && (mse - gt).abs() <= 5e-5,
            "{row:?}: eval says {gt}"
        );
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
    let (numpy_mae, compared) = map_truth_mae(&mapped, &world.join("world"));
    assert!(
        mae > 0.0 && (mae - numpy_mae).abs() < 1e-6,
        "{mae} vs numpy's {numpy_mae}"
    );
    assert_eq!(info["truth"]["compared_cells"], compared);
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
    says(&exported, "nested-autoencoder tiny");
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
    says(&refused, "ablation.toml");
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
    says(&size, "--height/--width: input of 30x640");
    assert_eq!(
        md.lines().filter(|l| l.starts_with("| ")).count(),
        5,
        "{md}"
    );
}
