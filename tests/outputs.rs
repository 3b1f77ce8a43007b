//! End-to-end: one policy for existing outputs in every command. An existing output is refused
//! without `--force` and left byte-identical; `--force` replaces only what cotnav wrote (a folder
//! with its marker, an ONNX file cotnav produced), and the replacement leaves nothing of the old
//! output behind.

use crate::common::*;
use std::path::Path;

fn refused(output: &std::process::Output, what: &str) {
    assert!(!output.status.success(), "{}", text(output));
    says(output, what);
}

/// `output` was refused for an existing output and `root` holds what it held before.
fn refused_keeps(output: &std::process::Output, root: &Path, before: &FileMap) {
    refused(output, "pass --force");
    assert!(
        &files(root) == before,
        "the refused run changed {}",
        root.display()
    );
}

type FileMap = std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>;

fn ok(output: &std::process::Output) {
    assert!(output.status.success(), "{}", text(output));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn synth_label_and_map_refuse_to_overwrite_and_force_replaces_only_their_own_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    ok(&synth(&world, "3", &[]));
    let before = files(&world);
    refused_keeps(&synth(&world, "4", &[]), &world, &before);

    // --force does not touch what cotnav did not write: a plain file, a folder of notes.
    let afile = dir.path().join("afile.txt");
    std::fs::write(&afile, "keep me").unwrap();
    refused(&synth(&afile, "3", &["--force"]), "is a file");
    assert_eq!(std::fs::read_to_string(&afile).unwrap(), "keep me");
    let notes = dir.path().join("notes");
    std::fs::create_dir(&notes).unwrap();
    std::fs::write(notes.join("todo.txt"), "mine").unwrap();
    refused(
        &synth(&notes, "3", &["--force"]),
        "was not written by cotnav",
    );
    assert_eq!(files(&notes).len(), 1);

    // Labels: a rerun is refused and leaves the old labels byte-identical; --force replaces
    // them whole (no preview of the old run survives a run without --preview).
    let label = |extra: &[&str]| {
        let mut args = vec!["label", s(&world), "--set", "sl"];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    ok(&label(&["--preview"]));
    let labels = world.join("labels/sl");
    let first = files(&labels);
    assert!(first.keys().any(|p| p.starts_with("preview")));
    refused_keeps(&label(&[]), &labels, &first);
    ok(&label(&["--force"]));
    let second = files(&labels);
    assert!(
        !second.keys().any(|p| p.starts_with("preview")),
        "{:?}",
        second.keys()
    );
    for (path, bytes) in &second {
        assert_eq!(Some(bytes), first.get(path), "{} differs", path.display());
    }

    // Maps: a rerun into a folder is refused; --force replaces the folder, so a plan of the old
    // map does not stay beside the new one.
    let maps = dir.path().join("map");
    let map = |extra: &[&str]| {
        let mut args = vec!["map", s(&world), "--labels", "sl", "--out", s(&maps)];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    ok(&map(&[]));
    std::fs::write(maps.join("plan.json"), "{}").unwrap();
    let before = files(&maps);
    refused_keeps(&map(&[]), &maps, &before);
    ok(&map(&["--force"]));
    assert!(maps.join("map.json").is_file());
    assert!(!maps.join("plan.json").exists(), "the old plan survived");
    let siblings: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(siblings.is_empty(), "left behind: {siblings:?}");
}

#[test]
fn export_and_train_refuse_to_overwrite_and_force_replaces_only_their_own_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let onnx = dir.path().join("model.onnx");
    let export = |extra: &[&str]| {
        let mut args = vec![
            "export",
            "--model",
            "unet-resnet",
            "--size",
            "small",
            "--height",
            "32",
            "--width",
            "32",
            "--out",
        ];
        args.push(s(&onnx));
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    ok(&export(&[]));
    let first = std::fs::read(&onnx).unwrap();
    refused(&export(&["--seed", "2"]), "pass --force");
    assert_eq!(std::fs::read(&onnx).unwrap(), first);
    ok(&export(&["--seed", "2", "--force"]));
    assert_ne!(
        std::fs::read(&onnx).unwrap(),
        first,
        "other weights, other file"
    );
    std::fs::write(&onnx, "not a model").unwrap();
    refused(
        &export(&["--force"]),
        "is not an ONNX model written by cotnav",
    );
    assert_eq!(std::fs::read_to_string(&onnx).unwrap(), "not a model");

    let config = dir.path().join("tiny.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"tiny\"\noutput_dir = \"{root}/runs\"\nheight = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\n[model]\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 2\n",
            root = dir.path().display()
        ),
    )
    .unwrap();
    let train = |extra: &[&str]| {
        let mut args = vec!["--config", s(&config)];
        args.extend_from_slice(extra);
        train_bin(&args)
    };
    ok(&train(&[]));
    let run = dir.path().join("runs/tiny");
    let before = files(&run);
    refused_keeps(&train(&[]), &run, &before);
    says(&train(&[]), "--resume to continue it, or --force");
    ok(&train(&["--force"]));
    let events: Vec<_> = files(&run.join("logs"))
        .into_keys()
        .filter(|p| p.to_string_lossy().contains("tfevents"))
        .collect();
    assert_eq!(
        events.len(),
        1,
        "one TensorBoard log, not two mixed: {events:?}"
    );
    assert!(run.join("metrics.json").is_file());
}

#[test]
fn output_into_a_closed_pipe_ends_quietly_instead_of_panicking() {
    use std::os::unix::process::ExitStatusExt;
    // `cotnav models | head -0`: the pipe's reader is gone before cotnav writes.
    for bin in [env!("CARGO_BIN_EXE_cotnav"), env!("CARGO_BIN_EXE_train")] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let arg = if bin.ends_with("cotnav") {
            "models"
        } else {
            "--help"
        };
        let out = std::process::Command::new(bin)
            .arg(arg)
            .stdout(writer)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{bin}: {stderr}");
        assert_eq!(out.status.signal(), Some(13), "{bin}: ended by SIGPIPE");
    }
}
