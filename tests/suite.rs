//! End-to-end: `cotnav suite`: a recipe on several worlds, on their own and held out whole.

use crate::common::*;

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
    says(
        &refused,
        "cross 3: expected to train on 1 to 2 of the 3 worlds",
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

#[test]
fn suite_flags_pick_label_sets_c_sam_and_held_out_runs_only() {
    let dir = tempfile::tempdir().unwrap();
    let recipe = dir.path().join("recipe.toml");
    std::fs::write(
        &recipe,
        "height = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\nlabel_set = \"sl\"\n[model]\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 1\nlr = 1e-3\n",
    )
    .unwrap();
    let confidence = dir.path().join("confidence.toml");
    std::fs::write(&confidence, "steps = 1\nbatch_size = 2\n").unwrap();
    let out = dir.path().join("suite");
    let output = cotnav(&[
        "suite",
        "--config",
        recipe.to_str().unwrap(),
        "--worlds",
        "2",
        "--first-seed",
        "4",
        "--run-seeds",
        "1",
        "--label-sets",
        "sl,sl-sam",
        "--c-sam",
        "--confidence",
        confidence.to_str().unwrap(),
        "--cross",
        "1",
        "--no-per-world",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", text(&output));
    let csv = std::fs::read_to_string(out.join("suite.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // --no-per-world: only the held-out runs, one per label set; --c-sam: C-SAM's figures on
    // every world although no run trains on its labels.
    let runs: Vec<(&str, &str, &str)> = rows.iter().map(|r| (r[0], r[1], r[2])).collect();
    assert_eq!(
        runs,
        [
            ("seed5-variant-1", "held-out", "sl"),
            ("seed5-variant-1", "held-out", "sl-sam")
        ],
        "{csv}"
    );
    assert!(rows.iter().all(|r| r[12].parse::<f64>().is_ok()), "{csv}");
    for world in ["seed4-procedural", "seed5-variant-1"] {
        assert!(out
            .join("worlds")
            .join(world)
            .join("labels/c-sam/stats.json")
            .is_file());
    }
}
