//! End-to-end: `cotnav label`: every label set with its stats and previews, and refused inputs.

use crate::common::*;

#[test]
fn label_writes_each_set_with_stats_and_previews() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "5", &["--frames", "6"]).status.success());
    let d = ds.to_str().unwrap();
    let sl = cotnav(&["label", d, "--set", "sl", "--preview"]);
    assert!(sl.status.success(), "{}", text(&sl));
    says(&sl, "labels/sl: 6 keyframes");
    let sam = cotnav(&["label", d, "--set", "sl-sam", "--masks", "builtin"]);
    says(&sam, "masks from the built-in segmenter");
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
    says(&output, "power.csv: timestamps: the log covers");
    says(&output, "expected the battery log to cover the drive");
    assert!(!ds.join("labels").exists(), "nothing is written");
}

/// The label values of every keyframe of `set` under `ds`, 16-bit as written.
fn label_values(ds: &std::path::Path, set: &str) -> Vec<u16> {
    let mut values = Vec::new();
    let mut pngs: Vec<_> = std::fs::read_dir(ds.join("labels").join(set))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    pngs.sort();
    for png in pngs {
        values.extend(image::open(png).unwrap().into_luma16().into_raw());
    }
    values
}

#[test]
fn label_params_and_all_visible_path_change_the_labels() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "5", &["--frames", "6"]).status.success());
    let d = ds.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["label", d, "--masks", "builtin", "--force"];
        args.extend_from_slice(extra);
        let out = cotnav(&args);
        assert!(out.status.success(), "{}", text(&out));
    };
    // --params with a path stretch of 1 m ahead of each keyframe labels fewer pixels than the
    // default (the depth range ahead); --all-visible-path lifts the stretch: every part of
    // the path in view.
    let params = dir.path().join("params.toml");
    std::fs::write(&params, "path_ahead_m = 1.0\n").unwrap();
    let p = params.to_str().unwrap();
    run(&["--set", "sl"]);
    let default = label_values(&ds, "sl");
    run(&["--set", "sl", "--params", p]);
    let near = label_values(&ds, "sl");
    run(&["--set", "sl", "--params", p, "--all-visible-path"]);
    let all = label_values(&ds, "sl");
    let count = |v: &[u16]| v.iter().filter(|&&x| x != 0).count();
    let (near, default, all) = (count(&near), count(&default), count(&all));
    assert!(
        near + near / 10 < default && default <= all,
        "labelled pixels: {near} 1 m ahead, {default} by default, {all} with --all-visible-path"
    );
    // --params: obstacles of SL-SAM take non_traversable_cot, 2.0 by default, 3.5 here.
    run(&["--set", "sl-sam"]);
    let at = |v: &[u16], cot: f64| {
        let code = (cot * cotnav_data::images::COT_SCALE) as u16;
        v.iter().filter(|&&x| x == code).count()
    };
    let default = label_values(&ds, "sl-sam");
    std::fs::write(&params, "non_traversable_cot = 3.5\n").unwrap();
    run(&["--set", "sl-sam", "--params", params.to_str().unwrap()]);
    let given = label_values(&ds, "sl-sam");
    let obstacles = at(&default, 2.0);
    assert!(obstacles > 500, "{obstacles} non-traversable pixels");
    assert_eq!(at(&given, 3.5), obstacles);
    assert_eq!(at(&given, 2.0), 0);
    std::fs::write(&params, "non_traversable = 3.5\n").unwrap();
    let out = cotnav(&[
        "label",
        d,
        "--set",
        "sl-sam",
        "--force",
        "--params",
        params.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    says(&out, "params.toml");
    says(&out, "non_traversable");
}
