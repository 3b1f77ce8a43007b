//! End-to-end: `cotnav label`: every label set with its stats and previews, and refused inputs.

mod common;

use common::*;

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
