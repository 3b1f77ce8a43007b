//! `cotnav check` on a synthetic world: the pristine world has no problem, and each kind of
//! breakage is reported once, naming its file, line or field and what was expected.

use cotnav_data::check::check_dataset;
use cotnav_synth::{Preset, SynthConfig, SynthPlan};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A tiny synthetic dataset, generated once per test run.
fn pristine() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let mut config = SynthConfig::preset(Preset::Tiny, 11);
        config.set_keyframes(8);
        SynthPlan::new(&config, None)
            .unwrap()
            .write(&dir.path().join("ds"), false, &|| {})
            .unwrap();
        dir
    })
    .path()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// A copy of the tiny dataset with `edit` applied to the text of `file`.
fn broken(file: &str, edit: impl Fn(&str) -> String) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_dir(&pristine().join("ds"), dir.path());
    let path = dir.path().join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, edit(&text)).unwrap();
    dir
}

/// Replaces field `column` of data row `row` (0-based, header excluded).
fn set_field(text: &str, row: usize, column: &str, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let index = lines[0].split(',').position(|c| c == column).unwrap();
    let mut fields: Vec<String> = lines[row + 1].split(',').map(String::from).collect();
    fields[index] = value.to_string();
    lines[row + 1] = fields.join(",");
    lines.join("\n") + "\n"
}

fn field(text: &str, row: usize, column: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let index = lines[0].split(',').position(|c| c == column).unwrap();
    lines[row + 1].split(',').nth(index).unwrap().to_string()
}

fn assert_one_problem(dir: &Path, file: &str, at: &str, says: &str) {
    let problems = check_dataset(dir);
    assert_eq!(problems.len(), 1, "expected one problem, got {problems:#?}");
    let p = &problems[0];
    assert_eq!(p.file, PathBuf::from(file), "{p}");
    assert!(p.at.contains(at), "`{}` should name `{at}`", p.at);
    assert!(
        p.expected.contains(says),
        "`{}` should say `{says}`",
        p.expected
    );
}

#[test]
fn the_pristine_dataset_has_no_problem() {
    assert_eq!(check_dataset(&pristine().join("ds")), vec![]);
}

#[test]
fn a_missing_rgb_image_names_the_keyframe_line() {
    let dir = broken("keyframes.csv", |t| t.to_string());
    std::fs::remove_file(dir.path().join("rgb/000003.png")).unwrap();
    assert_one_problem(
        dir.path(),
        "keyframes.csv",
        "line 4, field rgb",
        "rgb/000003.png does not exist",
    );
}

#[test]
fn an_image_of_the_wrong_size_names_its_file() {
    let dir = broken("keyframes.csv", |t| t.to_string());
    let small = cotnav_data::images::Gray16Image::new(40, 30);
    cotnav_data::images::write_gray16(&dir.path().join("depth/000002.png"), &small).unwrap();
    assert_one_problem(
        dir.path(),
        "depth/000002.png",
        "image size",
        "found 40x30 (width x height), expected 80x60",
    );
}

#[test]
fn a_corrupt_png_names_its_file() {
    let dir = broken("keyframes.csv", |t| t.to_string());
    std::fs::write(
        dir.path().join("rgb/000005.png"),
        b"\x89PNG\r\n\x1a\nnot really",
    )
    .unwrap();
    assert_one_problem(
        dir.path(),
        "rgb/000005.png",
        "image data",
        "not a decodable PNG",
    );
}

#[test]
fn a_timestamp_going_back_names_its_line() {
    let dir = broken("trajectory.csv", |t| {
        let earlier = field(t, 9, "timestamp");
        set_field(t, 10, "timestamp", &earlier)
    });
    assert_one_problem(
        dir.path(),
        "trajectory.csv",
        "line 12, field timestamp",
        "expected strictly increasing timestamps",
    );
}

#[test]
fn a_nan_voltage_names_its_line() {
    let dir = broken("power.csv", |t| set_field(t, 20, "voltage_v", "NaN"));
    assert_one_problem(
        dir.path(),
        "power.csv",
        "line 22, field voltage_v",
        "expected a positive, finite voltage",
    );
}

#[test]
fn a_negative_voltage_names_its_line() {
    let dir = broken("power.csv", |t| set_field(t, 3, "voltage_v", "-16.2"));
    assert_one_problem(
        dir.path(),
        "power.csv",
        "line 5, field voltage_v",
        "found -16.2",
    );
}

#[test]
fn a_negative_current_names_its_line() {
    let dir = broken("power.csv", |t| set_field(t, 40, "current_a", "-0.5"));
    assert_one_problem(
        dir.path(),
        "power.csv",
        "line 42, field current_a",
        "expected a finite current >= 0",
    );
}

#[test]
fn a_non_unit_quaternion_names_its_line() {
    let dir = broken("keyframes.csv", |t| set_field(t, 1, "qw", "1.5"));
    assert_one_problem(
        dir.path(),
        "keyframes.csv",
        "line 3, fields qx,qy,qz,qw",
        "expected a unit quaternion",
    );
}

#[test]
fn a_keyframe_outside_the_trajectory_names_its_line() {
    let dir = broken("keyframes.csv", |t| {
        let last = t.lines().count() - 2;
        let late: f64 = field(t, last, "timestamp").parse::<f64>().unwrap() + 3600.0;
        set_field(t, last, "timestamp", &late.to_string())
    });
    assert_one_problem(
        dir.path(),
        "keyframes.csv",
        "line 9, field timestamp",
        "outside the trajectory's time span",
    );
}

#[test]
fn a_missing_column_is_one_problem_naming_the_header() {
    let dir = broken("power.csv", |t| t.replacen("current_a", "amps", 1));
    assert_one_problem(
        dir.path(),
        "power.csv",
        "line 1 (header)",
        "missing column `current_a`",
    );
}

#[test]
fn open_fails_with_the_first_problem() {
    let dir = broken("power.csv", |t| set_field(t, 2, "current_a", "NaN"));
    let err = cotnav_data::Dataset::open(dir.path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("power.csv: line 4, field current_a"), "{err}");
}

#[test]
fn a_principal_point_outside_the_image_names_the_camera_field() {
    // TUM's 640x480 default intrinsics on the tiny world's 80x60 images.
    let dir = broken("dataset.toml", |t| {
        t.lines()
            .map(|l| match l.split('=').next().map(str::trim) {
                Some("cx") => "cx = 319.5".to_string(),
                _ => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    });
    assert_one_problem(
        dir.path(),
        "dataset.toml",
        "[camera] cx",
        "found 319.5, outside the image's width of 80 px",
    );
}
