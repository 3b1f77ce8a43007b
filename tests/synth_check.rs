//! End-to-end: `cotnav synth` and `cotnav check`: deterministic worlds, numpy-readable rasters,
//! problems named by file and line, outputs kept unless forced.

use crate::common::*;
use std::process::Command;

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
        says(&output, "30 keyframes 80x60");
        let check = cotnav(&["check", out.to_str().unwrap()]);
        assert!(check.status.success(), "{}", text(&check));
        says(&check, ": ok, 30 keyframes 80x60");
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
    says(&output, "power.csv: line 8, field voltage_v: found NaN");
    says(
        &output,
        "keyframes.csv: line 5, field depth: depth/000004.png does not exist",
    );
    says(&output, "2 problem(s)");
}

/// Problems that stop a file from being read (a row that does not parse, a missing file) are all
/// listed in one run, not one per run.
#[test]
fn check_lists_three_unreadable_rows_and_files_in_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "3", &["--frames", "5"]).status.success());
    let spoil = |file: &str, line: usize, field: usize, value: &str| {
        let path = ds.join(file);
        let mut lines: Vec<String> = std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        let mut fields: Vec<String> = lines[line].split(',').map(String::from).collect();
        fields[field] = value.into();
        lines[line] = fields.join(",");
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    };
    spoil("keyframes.csv", 2, 1, "soon");
    spoil("trajectory.csv", 4, 3, "high");
    std::fs::remove_file(ds.join("cloud.ply")).unwrap();
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(!output.status.success());
    says(&output, "keyframes.csv: line 3, field `timestamp`");
    says(&output, "trajectory.csv: line 5, field `tz`");
    says(&output, "cloud.ply");
    says(&output, "3 problem(s)");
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
    says(
        &output,
        "unknown preset `huge`; expected tiny, demo or paper",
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
    says(&refused, "already exists");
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

/// Locomotion modes in a dataset: `[modes]` in dataset.toml and a `mode` column in power.csv;
/// `cotnav check` names a mode the table does not list and one that is no mode name, by line.
#[test]
fn check_takes_modes_and_names_an_unknown_one_by_line() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth(&ds, "3", &["--frames", "5"]).status.success());
    let toml = ds.join("dataset.toml");
    let spec = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(
        &toml,
        format!("{spec}\n[modes]\nnames = [\"drive\", \"crawl\"]\nswitch_energy_m = 0.3\n"),
    )
    .unwrap();
    let power = ds.join("power.csv");
    let original = std::fs::read_to_string(&power).unwrap();
    let with_modes = |mode_of: &dyn Fn(usize) -> &'static str| {
        let lines: Vec<String> = original
            .lines()
            .enumerate()
            .map(|(i, line)| match i {
                0 => format!("{line},mode"),
                _ => format!("{line},{}", mode_of(i)),
            })
            .collect();
        std::fs::write(&power, lines.join("\n") + "\n").unwrap();
    };
    with_modes(&|i| if i % 3 == 0 { "crawl" } else { "drive" });
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let dataset = cotnav_data::Dataset::open(&ds).unwrap();
    assert_eq!(dataset.spec.mode_names().len(), 2);
    assert_eq!(dataset.power[2].mode.as_ref().unwrap().as_str(), "crawl");
    // The labels of a dataset with modes are made per mode, each from its own path COT.
    let labelled = cotnav(&["label", ds.to_str().unwrap(), "--set", "sl"]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    assert!(ds.join("labels/sl/modes/crawl/000001.png").is_file());
    with_modes(&|i| if i == 5 { "fly" } else { "drive" });
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(!output.status.success());
    says(
        &output,
        "power.csv: line 6, field mode: mode `fly` is not one of dataset.toml's modes (drive, crawl)",
    );
    says(&output, "1 problem(s)");
    with_modes(&|i| if i == 8 { "Fly" } else { "drive" });
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(!output.status.success());
    says(
        &output,
        "power.csv: line 9: mode `Fly`: expected a name of lowercase letters",
    );
    // A mode listed twice is refused by field.
    std::fs::write(
        &toml,
        format!("{spec}\n[modes]\nnames = [\"drive\", \"drive\"]\n"),
    )
    .unwrap();
    let output = cotnav(&["check", ds.to_str().unwrap()]);
    assert!(!output.status.success());
    says(&output, "field modes.names: mode `drive` is listed twice");
    // Climb heights name listed modes only, and are heights.
    with_modes(&|_| "drive");
    let climbs = |body: &str| {
        let modes = "[modes]\nnames = [\"drive\", \"crawl\"]\n[modes.climb_m]\n";
        std::fs::write(&toml, format!("{spec}\n{modes}{body}")).unwrap();
        cotnav(&["check", ds.to_str().unwrap()])
    };
    let unknown = climbs("drive = 0.1\nfly = 3.0\n");
    assert!(!unknown.status.success());
    says(
        &unknown,
        "field modes.climb_m: `fly` is not one of the modes (drive, crawl)",
    );
    let negative = climbs("crawl = -0.2\n");
    assert!(!negative.status.success());
    says(
        &negative,
        "field modes.climb_m: crawl: found -0.2, expected a step height",
    );
    let fine = climbs("drive = 0.1\ncrawl = 0.25\n");
    assert!(fine.status.success(), "{}", text(&fine));
}
