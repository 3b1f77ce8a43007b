//! Kill-anywhere: each writing command is SIGKILLed at several moments while it replaces an
//! existing output with `--force`; its target must then hold either the complete old output or
//! the complete new one (byte for byte), and a rerun must succeed.

use crate::common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

type Snapshot = BTreeMap<PathBuf, Vec<u8>>;

/// The files of `target`: a folder's files by relative path, or a file's bytes under "".
fn snapshot(target: &Path) -> Option<Snapshot> {
    if target.is_dir() {
        Some(files(target))
    } else if target.is_file() {
        Some(BTreeMap::from([(
            PathBuf::new(),
            std::fs::read(target).unwrap(),
        )]))
    } else {
        None
    }
}

/// What stays the same between two runs of a training command: the clock readings
/// (train_seconds, inference timing, TensorBoard's wall times in the event file and its name)
/// and the burnpack files (whose headers, and for the optimizer's state even whose length,
/// differ run to run; the weights they hold show in metrics.json's figures) are left out;
/// every other byte is kept.
fn without_clocks(files: Snapshot) -> Snapshot {
    files
        .into_iter()
        .map(|(path, bytes)| {
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            if name.starts_with("events.out.tfevents") {
                (path.with_file_name("events"), Vec::new())
            } else if name.ends_with(".bpk") {
                (path, Vec::new())
            } else if name == "metrics.json" {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                let m = v.as_object_mut().unwrap();
                m.remove("train_seconds");
                m.remove("inference_ms_per_frame");
                (path, v.to_string().into_bytes())
            } else if name == "run.json" {
                // `cotnav run`'s timings: the stage times, the run's seconds and fps.
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                let m = v.as_object_mut().unwrap();
                for key in ["seconds", "fps", "median_ms"] {
                    m.remove(key);
                }
                for frame in m["per_frame"].as_array_mut().unwrap() {
                    frame.as_object_mut().unwrap().remove("ms");
                }
                (path, v.to_string().into_bytes())
            } else if name == "report.md" {
                let text = String::from_utf8(bytes).unwrap();
                let kept: Vec<&str> = text.lines().filter(|l| !l.contains("ms/frame")).collect();
                (path, kept.join("\n").into_bytes())
            } else {
                (path, bytes)
            }
        })
        .collect()
}

/// The paths whose bytes differ between two snapshots (or that only one holds).
fn differing(a: Option<&Snapshot>, b: Option<&Snapshot>) -> Vec<PathBuf> {
    let empty = Snapshot::new();
    let (a, b) = (a.unwrap_or(&empty), b.unwrap_or(&empty));
    let mut paths: Vec<PathBuf> = a
        .keys()
        .chain(b.keys())
        .filter(|k| a.get(*k) != b.get(*k))
        .cloned()
        .collect();
    paths.sort();
    paths.dedup();
    paths
}

/// Leftover temporary files or folders (`.NAME.tmp-PID`) of `target` beside it.
fn leftovers(target: &Path) -> Vec<String> {
    let prefix = format!(".{}.tmp-", target.file_name().unwrap().to_string_lossy());
    std::fs::read_dir(target.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&prefix))
        .collect()
}

/// Runs `cotnav args` (or `train args` when `train`) to completion once for the new output,
/// restores `old`, then kills the command at moments spread over that run's duration (and a
/// few milliseconds in) and checks that `target` is whole: the old output or the new one, as
/// `same` sees them. A rerun must then succeed and leave no temporary file behind.
fn kill_anywhere_with(
    bin: &str,
    args: &[&str],
    target: &Path,
    restore: &dyn Fn(),
    same: &dyn Fn(Snapshot) -> Snapshot,
) {
    let command = || {
        let mut c = Command::new(bin);
        c.args(args);
        c
    };
    let view = |t: &Path| snapshot(t).map(same);
    restore();
    let old = view(target);
    let started = std::time::Instant::now();
    let done = command().output().unwrap();
    let took = started.elapsed();
    assert!(done.status.success(), "{}", text(&done));
    let new = view(target).unwrap();
    assert_ne!(
        old.as_ref(),
        Some(&new),
        "the new output differs from the old one"
    );
    let (mut saw_old, mut saw_new) = (0, 0);
    let early = [0u64, 2, 10, 40].map(Duration::from_millis);
    let spread = [0.1, 0.3, 0.5, 0.7, 0.85, 0.95, 0.99].map(|f| took.mul_f64(f));
    for delay in early.into_iter().chain(spread) {
        restore();
        let mut child = command()
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(delay);
        let _ = child.kill();
        child.wait().unwrap();
        let now = view(target);
        if now == old {
            saw_old += 1;
        } else if now.as_ref() == Some(&new) {
            saw_new += 1;
        } else {
            panic!(
                "{}: killed after {delay:?} of {took:?}, the target is neither the old output nor the new one (differs from the old in {:?}, from the new in {:?})",
                args.join(" "),
                differing(now.as_ref(), old.as_ref()),
                differing(now.as_ref(), Some(&new))
            );
        }
    }
    eprintln!(
        "{}: {saw_old} kills left the old output, {saw_new} the new ({took:?} a run)",
        args.join(" ")
    );
    assert!(
        saw_old > 0,
        "{}: no kill landed before the commit",
        args.join(" ")
    );
    restore();
    let again = command().output().unwrap();
    assert!(again.status.success(), "{}", text(&again));
    let rerun = view(target);
    assert!(
        rerun.as_ref() == Some(&new),
        "{}: the rerun differs in {:?}",
        args.join(" "),
        differing(rerun.as_ref(), Some(&new))
    );
    assert_eq!(
        leftovers(target),
        Vec::<String>::new(),
        "{}",
        args.join(" ")
    );
}

/// [`kill_anywhere_with`] for a `cotnav` command whose output is the same byte for byte.
fn kill_anywhere(args: &[&str], target: &Path, restore: &dyn Fn()) {
    kill_anywhere_with(env!("CARGO_BIN_EXE_cotnav"), args, target, restore, &|s| s);
}

/// Copies folder `from` to `to` (replacing it).
fn copy_tree(from: &Path, to: &Path) {
    if to.exists() {
        std::fs::remove_dir_all(to).unwrap();
    }
    for (path, bytes) in files(from) {
        let file = to.join(path);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, bytes).unwrap();
    }
}

#[test]
fn synth_label_map_and_export_leave_the_old_or_the_new_output_when_killed() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    // synth: a world of seed 1 replaced by one of seed 2.
    assert!(synth(&d("old-world"), "1", &[]).status.success());
    let world = d("world");
    let w = world.to_str().unwrap().to_string();
    kill_anywhere(
        &[
            "synth", "--preset", "tiny", "--seed", "2", "--out", &w, "--force",
        ],
        &world,
        &|| copy_tree(&d("old-world"), &world),
    );
    // label: SL labels of a wider path window replaced by the defaults'.
    let params = d("wide.toml");
    std::fs::write(&params, "[path]\nwindow_ahead_m = 2.0\n").unwrap();
    let p = params.to_str().unwrap();
    assert!(cotnav(&["label", &w, "--set", "sl", "--params", p])
        .status
        .success());
    let labels = world.join("labels/sl");
    copy_tree(&labels, &d("old-labels"));
    kill_anywhere(&["label", &w, "--set", "sl", "--force"], &labels, &|| {
        copy_tree(&d("old-labels"), &labels)
    });
    // map: a 0.2 m map replaced by a 0.1 m one.
    let map = d("map");
    let m = map.to_str().unwrap();
    assert!(
        cotnav(&["map", &w, "--gt", "--resolution", "0.2", "--out", m])
            .status
            .success()
    );
    copy_tree(&map, &d("old-map"));
    kill_anywhere(&["map", &w, "--gt", "--out", m, "--force"], &map, &|| {
        copy_tree(&d("old-map"), &map)
    });
    // export: fresh weights of seed 1 replaced by seed 2's.
    let onnx = d("model.onnx");
    let o = onnx.to_str().unwrap();
    let fresh = [
        "export",
        "--model",
        "unet-resnet",
        "--height",
        "64",
        "--width",
        "96",
    ];
    let first = cotnav(&[&fresh[..], &["--seed", "1", "--out", o]].concat());
    assert!(first.status.success(), "{}", text(&first));
    let old_onnx = std::fs::read(&onnx).unwrap();
    kill_anywhere(
        &[&fresh[..], &["--seed", "2", "--out", o, "--force"]].concat(),
        &onnx,
        &|| std::fs::write(&onnx, &old_onnx).unwrap(),
    );
}

/// The arguments `args` as the `&str`s a command takes.
fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Copies `from` over `to`: the restore of a target whose old output is kept at `from`.
fn restorer<'a>(from: &'a Path, to: &'a Path) -> impl Fn() + 'a {
    move || copy_tree(from, to)
}

#[test]
fn ingest_confidence_plan_train_run_and_ablate_leave_the_old_or_the_new_output_when_killed() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    let world = d("world");
    assert!(synth(&world, "1", &[]).status.success());
    let w = world.to_str().unwrap();
    // ingest: every frame a keyframe, replaced by one keyframe a metre.
    let tum = d("tum");
    let written = Command::new(python())
        .arg(repo().join("scripts/reference/dataset_to_tum.py"))
        .arg(&world)
        .arg(&tum)
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", text(&written));
    let spec = cotnav_data::Dataset::open(&world).unwrap().spec;
    let c = &spec.camera;
    let offset = base_frame_offset(c);
    let intrinsics = format!("{},{},{},{}", c.fx, c.fy, c.cx, c.cy);
    let ingested = d("ingested");
    let (power, robot) = (tum.join("power.csv"), world.join("dataset.toml"));
    let ingest = |distance: &str, angle: &str| {
        vec![
            "ingest".to_string(),
            "tum".into(),
            tum.display().to_string(),
            "--out".into(),
            ingested.display().to_string(),
            "--power".into(),
            power.display().to_string(),
            "--intrinsics".into(),
            intrinsics.clone(),
            "--robot".into(),
            robot.display().to_string(),
            offset.clone(),
            "--keyframe-angle".into(),
            angle.into(),
            "--keyframe-distance".into(),
            distance.into(),
            "--force".into(),
        ]
    };
    assert!(cotnav(&strs(&ingest("0", "0"))).status.success());
    copy_tree(&ingested, &d("old-ingested"));
    let sparse = ingest("1.0", "360");
    kill_anywhere(
        &strs(&sparse),
        &ingested,
        &restorer(&d("old-ingested"), &ingested),
    );

    // confidence: C-SAM of autoencoder seed 1 replaced by seed 2's.
    assert!(
        cotnav(&["label", w, "--set", "sl-sam", "--masks", "builtin"])
            .status
            .success()
    );
    let confidence = |seed: &str| {
        vec![
            "confidence".to_string(),
            w.to_string(),
            "--set".into(),
            "steps=1".into(),
            "--set".into(),
            "batch_size=2".into(),
            "--set".into(),
            "masks=\"builtin\"".into(),
            "--set".into(),
            format!("seed={seed}"),
            "--force".into(),
        ]
    };
    let c_sam = world.join("labels/c-sam");
    let made = cotnav(&strs(&confidence("1")));
    assert!(made.status.success(), "{}", text(&made));
    copy_tree(&c_sam, &d("old-c-sam"));
    kill_anywhere_with(
        env!("CARGO_BIN_EXE_cotnav"),
        &strs(&confidence("2")),
        &c_sam,
        &restorer(&d("old-c-sam"), &c_sam),
        &without_clocks,
    );

    // plan: a plan to the middle of the drive replaced by one to its end, plan.json and
    // plan.png together.
    let map = d("map");
    let m = map.to_str().unwrap();
    assert!(cotnav(&["map", w, "--gt", "--out", m]).status.success());
    let xy = base_positions(&world);
    let plan = |goal: &str| ["plan", m, "--start", &xy[0], "--goal", goal].map(String::from);
    assert!(cotnav(&strs(&plan(&xy[xy.len() / 2]))).status.success());
    copy_tree(&map, &d("old-map"));
    let end = plan(&xy[xy.len() - 1]);
    kill_anywhere(&strs(&end), &map, &restorer(&d("old-map"), &map));

    // train --force: a run at lr 1e-3 replaced by one at 1e-2.
    let root = dir.path().display().to_string();
    let config = d("small.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"small\"\noutput_dir = \"{root}/runs\"\nheight = 32\nwidth = 64\n[data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\nlabel_set = \"sl\"\n[model]\nsize = \"small\"\n[optim]\nbatch_size = 2\nsteps = 2\nlr = 1e-3\n"
        ),
    )
    .unwrap();
    let cfg = config.to_str().unwrap();
    let trained = train_bin(&["--config", cfg]);
    assert!(trained.status.success(), "{}", text(&trained));
    let run = d("runs/small");
    copy_tree(&run, &d("old-run"));
    kill_anywhere_with(
        env!("CARGO_BIN_EXE_train"),
        &["--config", cfg, "--set", "optim.lr=1e-2", "--force"],
        &run,
        &restorer(&d("old-run"), &run),
        &without_clocks,
    );

    // run --force: the live pipeline to the middle of the drive replaced by one to its end,
    // run.json, run.gif and the map as one.
    let live = d("live");
    let (r, l) = (run.to_str().unwrap(), live.to_str().unwrap());
    let live_run = |goal: &str| {
        ["run", w, "--run", r, "--out", l, "--force"]
            .map(String::from)
            .into_iter()
            .chain([format!("--goal={goal}")])
            .collect::<Vec<_>>()
    };
    let made = cotnav(&strs(&live_run(&xy[xy.len() / 2])));
    assert!(made.status.success(), "{}", text(&made));
    copy_tree(&live, &d("old-live"));
    kill_anywhere_with(
        env!("CARGO_BIN_EXE_cotnav"),
        &strs(&live_run(&xy[xy.len() - 1])),
        &live,
        &restorer(&d("old-live"), &live),
        &without_clocks,
    );

    // ablate --force: the sweep of training seed 1 replaced by seed 2's, runs and tables as one.
    let sweep = |seed: u32| {
        let path = d(&format!("ablation-{seed}.toml"));
        std::fs::write(
            &path,
            format!(
                "name = \"sweep\"\noutput_dir = \"{root}/ablations\"\nsets = [\"sl\", \"sl-sam\"]\n[[models]]\nkind = \"unet-resnet\"\nsize = \"small\"\n[train]\nheight = 32\nwidth = 64\nseed = {seed}\n[train.data]\nsynthetic_preset = \"tiny\"\ncache_dir = \"{root}/cache\"\n[train.optim]\nbatch_size = 2\nsteps = 2\n"
            ),
        )
        .unwrap();
        path.display().to_string()
    };
    let (one, two) = (sweep(1), sweep(2));
    let made = cotnav(&["ablate", "--config", &one]);
    assert!(made.status.success(), "{}", text(&made));
    let ablation = d("ablations/sweep");
    let refused = cotnav(&["ablate", "--config", &two]);
    assert!(!refused.status.success());
    says(&refused, "--force");
    copy_tree(&ablation, &d("old-sweep"));
    kill_anywhere_with(
        env!("CARGO_BIN_EXE_cotnav"),
        &["ablate", "--config", &two, "--force"],
        &ablation,
        &restorer(&d("old-sweep"), &ablation),
        &without_clocks,
    );
}
