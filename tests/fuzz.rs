//! Fuzzing every reader on mutated and truncated inputs: PNG (8-bit RGB, 16-bit depth), PLY,
//! the CSV tables and dataset.toml, the training and confidence configs, SAM masks (RLE JSON and
//! PNG folders), ROS1 bags and ROS2 bags (SQLite and MCAP) with their messages (one read by the
//! message definition the bag carries), and TUM lists
//! and trajectories. Each case must
//! end in `Ok` or an error naming the file, never a panic, and within a few seconds.
//!
//! `COTNAV_FUZZ_CASES` sets the number of cases per reader (default 200, about 3,400 in all);
//! `COTNAV_FUZZ_CASES=8000 cargo test --release -p cotnav-cli --test end_to_end fuzz:: --
//! --nocapture` is the long run (over 100,000 cases).

use crate::common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The type the bags' `--husky-status` messages have, read by its definition.
const STATUS: &str = "husky_msgs/HuskyStatus";

/// Tokens that often break parsers of text formats.
const TOKENS: [&str; 12] = [
    "nan", "-1", "", "1e999", "\"", ",", "\n", "[", "0", "-0.0", "inf", "\u{fffd}",
];

/// One mutation of `bytes`: bytes flipped, a truncation, an insertion, a deletion, or a token
/// replacing a run of bytes.
fn mutate(rng: &mut ChaCha8Rng, bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let len = out.len().max(1);
    match rng.random_range(0..5) {
        0 => {
            for _ in 0..rng.random_range(1..5) {
                let i = rng.random_range(0..len).min(out.len().saturating_sub(1));
                if let Some(b) = out.get_mut(i) {
                    *b = rng.random();
                }
            }
        }
        1 => out.truncate(rng.random_range(0..len)),
        2 => {
            let at = rng.random_range(0..=out.len());
            let extra: Vec<u8> = (0..rng.random_range(1..17)).map(|_| rng.random()).collect();
            out.splice(at..at, extra);
        }
        3 => {
            let from = rng.random_range(0..=out.len());
            let to = (from + rng.random_range(1..64)).min(out.len());
            out.drain(from..to);
        }
        _ => {
            let from = rng.random_range(0..=out.len());
            let to = (from + rng.random_range(0..8)).min(out.len());
            let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            out.splice(from..to, token.iter().copied());
        }
    }
    out
}

/// What fuzzing one reader found.
#[derive(Default)]
struct Found {
    cases: usize,
    errors: usize,
    panics: Vec<String>,
    unnamed: Vec<String>,
    slowest: Duration,
}

/// Runs `read` on `cases` mutations of the file `file` (restored after each case); an error must
/// contain `name` (the file's name).
fn fuzz(
    label: &str,
    file: &Path,
    cases: usize,
    seed: u64,
    read: &dyn Fn() -> Result<(), String>,
) -> Found {
    let original = std::fs::read(file).unwrap();
    let name = file.file_name().unwrap().to_string_lossy().to_string();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut found = Found::default();
    for case in 0..cases {
        std::fs::write(file, mutate(&mut rng, &original)).unwrap();
        let started = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read));
        found.slowest = found.slowest.max(started.elapsed());
        found.cases += 1;
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(message)) => {
                found.errors += 1;
                if !message.contains(&name) && found.unnamed.len() < 5 {
                    found
                        .unnamed
                        .push(format!("{label} case {case}: {message}"));
                }
            }
            Err(panic) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                if found.panics.len() < 5 {
                    found.panics.push(format!("{label} case {case}: {what}"));
                }
            }
        }
    }
    std::fs::write(file, original).unwrap();
    found
}

fn cases() -> usize {
    std::env::var("COTNAV_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

/// A copy of `from` at `to`.
fn copy(from: &Path, to: &Path) -> PathBuf {
    std::fs::create_dir_all(to.parent().unwrap()).unwrap();
    std::fs::copy(from, to).unwrap();
    to.to_path_buf()
}

#[test]
fn every_reader_survives_mutated_and_truncated_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "3", &["--frames", "6"]).status.success());
    let scratch = dir.path().join("scratch");
    let n = cases();
    let mut results: Vec<(String, Found)> = Vec::new();
    let mut run = |label: &str, file: &Path, read: &dyn Fn() -> Result<(), String>| {
        let seed = results.len() as u64 + 1;
        results.push((label.to_string(), fuzz(label, file, n, seed, read)));
    };
    let err = |e: &dyn std::fmt::Display| e.to_string();

    let rgb = copy(&world.join("rgb/000001.png"), &scratch.join("rgb.png"));
    run("PNG 8-bit RGB", &rgb, &|| {
        cotnav_data::images::read_rgb(&rgb, None)
            .map(drop)
            .map_err(|e| err(&e))
    });
    let depth = copy(&world.join("depth/000001.png"), &scratch.join("depth.png"));
    run("PNG 16-bit depth", &depth, &|| {
        cotnav_data::images::read_gray16(&depth, Some((80, 60)))
            .map(drop)
            .map_err(|e| err(&e))
    });
    let cloud = copy(&world.join("cloud.ply"), &scratch.join("cloud.ply"));
    run("PLY cloud", &cloud, &|| {
        cotnav_data::PointCloud::read(&cloud)
            .map(drop)
            .map_err(|e| err(&e))
    });
    let tables = dir.path().join("tables");
    for file in [
        "dataset.toml",
        "keyframes.csv",
        "trajectory.csv",
        "power.csv",
    ] {
        copy(&world.join(file), &tables.join(file));
    }
    for file in [
        "dataset.toml",
        "keyframes.csv",
        "trajectory.csv",
        "power.csv",
    ] {
        run(file, &tables.join(file), &|| {
            let (_, errors) = cotnav_data::tables::RawTables::read_all(&tables);
            match errors.first() {
                Some(e) => Err(e.to_string()),
                None => Ok(()),
            }
        });
    }
    let train_config = scratch.join("train.toml");
    std::fs::write(
        &train_config,
        "name = \"fuzz\"\nheight = 64\nwidth = 96\n[data]\nlabel_set = \"sl\"\n[model]\nkind = \"asymformer\"\n[optim]\nbatch_size = 2\nsteps = 3\nlr = 1e-3\n[augment]\nflip_p = 0.5\n",
    )
    .unwrap();
    run("train config", &train_config, &|| {
        cotnav_train::config::TrainConfig::read(&train_config, &[])
            .map(drop)
            .map_err(|e| err(&e))
    });
    let confidence_config = scratch.join("confidence.toml");
    std::fs::write(
        &confidence_config,
        "seed = 2\nepochs = 3\nbatch_size = 4\nscore = \"latent\"\nerror_model = \"normal\"\n",
    )
    .unwrap();
    run("confidence config", &confidence_config, &|| {
        cotnav_train::confidence::config::ConfidenceConfig::read(Some(&confidence_config), &[])
            .map(drop)
            .map_err(|e| err(&e))
    });
    let fixtures = repo().join("tests/fixtures/sam");
    let rle = copy(&fixtures.join("000001.json"), &scratch.join("000001.json"));
    run("SAM RLE JSON", &rle, &|| {
        cotnav_labels::masks::sam::read_masks(&rle, 53, 37)
            .map(drop)
            .map_err(|e| err(&e))
    });
    let folder = scratch.join("sam/000001");
    for entry in std::fs::read_dir(fixtures.join("000001")).unwrap() {
        let entry = entry.unwrap();
        copy(&entry.path(), &folder.join(entry.file_name()));
    }
    for file in ["metadata.csv", "0.png"] {
        run(&format!("SAM folder {file}"), &folder.join(file), &|| {
            cotnav_labels::masks::sam::read_masks(&folder, 53, 37)
                .map(drop)
                .map_err(|e| err(&e))
        });
    }
    let script = repo().join("scripts/reference/dataset_to_bag.py");
    let write_bag = |out: &Path, args: &[&str]| {
        let written = std::process::Command::new(python())
            .arg(&script)
            .arg(&world)
            .arg(out)
            .args(args)
            .output()
            .unwrap();
        assert!(written.status.success(), "{}", text(&written));
    };
    let bag = dir.path().join("world.bag");
    write_bag(&bag, &["--compression", "lz4", "--husky-status"]);
    let (sqlite, mcap) = (dir.path().join("sqlite"), dir.path().join("mcap"));
    write_bag(&sqlite, &["--format", "ros2-sqlite3", "--husky-status"]);
    write_bag(
        &mcap,
        &[
            "--format",
            "ros2-mcap",
            "--compressed-rgb",
            "jpeg",
            "--compressed-depth",
            "rvl",
        ],
    );
    // A compressedDepth image read as ingest reads it: its declared size first, then only
    // one of a camera's size decoded.
    let compressed_depth = |msg: cotnav_ingest::ros_msgs::CompressedImageMsg<'_>| {
        use cotnav_ingest::compressed_depth::{CompressedDepth, CompressedDepthFormat};
        let Ok(Some(format)) = CompressedDepthFormat::parse(msg.format) else {
            return;
        };
        if let Ok(depth) = CompressedDepth::new(format, msg.data) {
            if depth
                .size()
                .is_ok_and(|(w, h)| u64::from(w) * u64::from(h) <= 1 << 20)
            {
                let _ = depth.decode(|m| (m * 1000.0) as u16);
            }
        }
    };
    for (label, file) in [
        ("ROS1 bag and its messages", bag),
        (
            "ROS2 SQLite bag and its CDR messages",
            sqlite.join("sqlite.db3"),
        ),
        (
            "ROS2 MCAP bag (compressed images) and its CDR messages",
            mcap.join("mcap.mcap"),
        ),
    ] {
        run(label, &file, &|| {
            use cotnav_ingest::ros_msgs;
            let opened = cotnav_ingest::recording::Recording::open(&file).map_err(|e| err(&e))?;
            let wire = opened.wire();
            // A message read by the definition the bag carries (damaged definitions too).
            let definitions = opened.definitions().map_err(|e| err(&e))?;
            let status = definitions
                .get(STATUS)
                .and_then(|text| cotnav_ingest::msg_def::Definitions::parse(STATUS, text).ok());
            let fields: Vec<_> = status
                .iter()
                .flat_map(|d| {
                    [
                        "left_driver_voltage",
                        "right_driver_current",
                        "capacity_estimate",
                    ]
                    .map(|f| d.locate(f).ok())
                })
                .flatten()
                .collect();
            opened
                .for_each(&mut |_, msgtype, _, data| {
                    // The decoders must refuse damaged messages, not panic; a refusal here is
                    // fine.
                    let _ = match msgtype {
                        "sensor_msgs/Image" => ros_msgs::image(data, wire).map(drop),
                        "sensor_msgs/CompressedImage" => {
                            ros_msgs::compressed_image(data, wire).map(compressed_depth)
                        }
                        "sensor_msgs/CameraInfo" => ros_msgs::camera_info(data, wire).map(drop),
                        "nav_msgs/Odometry" => ros_msgs::odometry(data, wire)
                            .map(drop)
                            .and(ros_msgs::odometry_speed(data, wire).map(drop)),
                        "geometry_msgs/PoseStamped" => ros_msgs::pose_stamped(data, wire).map(drop),
                        "geometry_msgs/TwistStamped" => ros_msgs::twist_speed(data, wire).map(drop),
                        "sensor_msgs/BatteryState" => ros_msgs::battery_state(data, wire).map(drop),
                        "sensor_msgs/PointCloud2" => ros_msgs::point_cloud2(data, wire).map(drop),
                        STATUS => status.as_ref().map_or(Ok(()), |d| {
                            fields.iter().try_for_each(|f| {
                                ros_msgs::numeric_field(data, wire, d, f).map(drop)
                            })
                        }),
                        _ => Ok(()),
                    };
                    Ok(())
                })
                .map_err(|e| err(&e))
        });
    }
    let tum = dir.path().join("tum");
    std::fs::create_dir_all(&tum).unwrap();
    let list = tum.join("rgb.txt");
    std::fs::write(
        &list,
        "# color images\n# timestamp filename\n1305031102.175304 rgb/1305031102.175304.png\n1305031102.211214 rgb/1305031102.211214.png\n",
    )
    .unwrap();
    run("TUM rgb.txt", &list, &|| {
        cotnav_ingest::tum::read_list(&list)
            .map(drop)
            .map_err(|e| err(&e))
    });
    let groundtruth = tum.join("groundtruth.txt");
    std::fs::write(
        &groundtruth,
        "# timestamp tx ty tz qx qy qz qw\n1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986\n1305031098.6758 1.3543 0.6345 1.6354 0.6129 0.5966 -0.3316 -0.3980\n",
    )
    .unwrap();
    run("TUM groundtruth.txt", &groundtruth, &|| {
        cotnav_ingest::keyframes::read_tum(&groundtruth)
            .map(drop)
            .map_err(|e| err(&e))
    });

    let mut total = 0;
    let mut failures = Vec::new();
    for (label, found) in &results {
        eprintln!(
            "{label}: {} cases, {} refused, {} panics, slowest {:.1} ms",
            found.cases,
            found.errors,
            found.panics.len(),
            found.slowest.as_secs_f64() * 1e3
        );
        total += found.cases;
        failures.extend(found.panics.iter().map(|p| format!("panic: {p}")));
        failures.extend(found.unnamed.iter().map(|u| format!("no file named: {u}")));
        if found.slowest > Duration::from_secs(5) {
            failures.push(format!("{label}: a case took {:?}", found.slowest));
        }
    }
    eprintln!("{total} cases in all");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
