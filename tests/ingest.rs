//! End-to-end: `cotnav ingest`: ROS1 bags written by rosbags and TUM folders back to the dataset
//! they came from; broken inputs refused by name.

mod common;

use common::*;
use std::path::Path;
use std::process::Output;

/// Writes `dataset` as a bag with the repo's `rosbags` script.
fn dataset_to_bag(dataset: &Path, bag: &Path, extra: &[&str]) {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/dataset_to_bag.py");
    let out = std::process::Command::new(python())
        .arg(script)
        .arg(dataset)
        .arg(bag)
        .args(extra)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}

/// `cotnav ingest bag` with the script's topics (`extra`: flag, topic pairs replacing them) and
/// `dataset`'s robot and camera mounting.
fn ingest(bag: &Path, out: &Path, dataset: &Path, extra: &[&str]) -> Output {
    let spec: toml::Value =
        toml::from_str(&std::fs::read_to_string(dataset.join("dataset.toml")).unwrap()).unwrap();
    let mount = &spec["camera"]["base_T_camera"];
    let numbers: Vec<String> = mount["translation"]
        .as_array()
        .unwrap()
        .iter()
        .chain(mount["quaternion_xyzw"].as_array().unwrap())
        .map(|v| v.as_float().unwrap().to_string())
        .collect();
    let offset = format!("--base-frame-offset={}", numbers.join(","));
    let robot = dataset.join("dataset.toml");
    let mut topics = vec![
        ("--rgb", "/camera/color/image_raw"),
        ("--depth", "/camera/depth/image_rect_raw"),
        ("--camera-info", "/camera/color/camera_info"),
        ("--odom", "/odom"),
        ("--battery", "/battery"),
    ];
    // `extra` pairs replace a topic of the same flag; other pairs are passed on.
    let mut passed = Vec::new();
    for pair in extra.chunks(2) {
        match topics.iter_mut().find(|t| t.0 == pair[0]) {
            Some(t) => t.1 = pair[1],
            None => passed.extend_from_slice(pair),
        }
    }
    let mut args = vec![
        "ingest",
        "bag",
        bag.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    for (flag, topic) in &topics {
        args.extend([*flag, *topic]);
    }
    args.extend([
        "--robot",
        robot.to_str().unwrap(),
        &offset,
        "--keyframe-distance",
        "0",
        "--keyframe-angle",
        "0",
    ]);
    args.extend(passed);
    cotnav(&args)
}

#[test]
fn a_bag_written_by_rosbags_ingests_back_to_the_dataset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "4", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    for (name, extra) in [
        ("lz4", vec!["--compression", "lz4"]),
        (
            "bz2",
            vec![
                "--compression",
                "bz2",
                "--rgb-encoding",
                "bgr8",
                "--depth-encoding",
                "32FC1",
                "--poses",
                "pose",
            ],
        ),
        ("plain", vec![]),
    ] {
        let bag = dir.path().join(format!("{name}.bag"));
        dataset_to_bag(&world, &bag, &extra);
        let out = dir.path().join(name);
        let done = ingest(&bag, &out, &world, &[]);
        assert!(done.status.success(), "{name}: {}", text(&done));
        says(&done, "read 30 entries of /camera/color/image_raw");
        let back = cotnav_data::Dataset::open(&out).unwrap();
        assert_eq!(back.spec.robot, original.spec.robot);
        let (a, b) = (&original.spec.camera, &back.spec.camera);
        assert_eq!(
            (a.width, a.height, a.fx, a.fy, a.cx, a.cy),
            (b.width, b.height, b.fx, b.fy, b.cx, b.cy)
        );
        assert_eq!(back.keyframes.len(), original.keyframes.len(), "{name}");
        for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
            assert!(
                (k.timestamp - o.timestamp).abs() < 1e-6,
                "{name}: {} vs {}",
                k.timestamp,
                o.timestamp
            );
            let moved = (k.world_t_camera.translation() - o.world_t_camera.translation()).norm();
            let turned = k
                .world_t_camera
                .0
                .rotation
                .angle_to(&o.world_t_camera.0.rotation);
            assert!(
                moved < 1e-6 && turned < 1e-6,
                "{name} keyframe {}: {moved} m, {turned} rad",
                k.id
            );
            assert_eq!(
                back.read_rgb(k).unwrap(),
                original.read_rgb(o).unwrap(),
                "{name}: RGB of {}",
                k.id
            );
            let (d1, d0) = (back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
            assert!(
                d1.as_raw()
                    .iter()
                    .zip(d0.as_raw())
                    .all(|(x, y)| x.abs_diff(*y) <= 1),
                "{name}: depth of {}",
                k.id
            );
        }
        assert_eq!(back.trajectory.len(), original.trajectory.len());
        for (s, o) in back.trajectory.iter().zip(&original.trajectory) {
            assert!((s.world_t_base.translation() - o.world_t_base.translation()).norm() < 1e-9);
        }
        assert_eq!(back.power.len(), original.power.len());
        for (p, o) in back.power.iter().zip(&original.power) {
            assert!(
                (p.voltage_v - o.voltage_v).abs() <= 1e-6 * o.voltage_v.abs().max(1.0),
                "{name}: voltage"
            );
            assert!(
                (p.current_a - o.current_a).abs() <= 1e-6 * o.current_a.abs().max(1.0),
                "{name}: current"
            );
        }
    }
    // The wheel speed topic fills power.csv's speed_mps with the logged speeds.
    let with_speed = dir.path().join("with-speed");
    let done = ingest(
        &dir.path().join("plain.bag"),
        &with_speed,
        &world,
        &["--speed", "/wheel_speed"],
    );
    assert!(done.status.success(), "{}", text(&done));
    let power = cotnav_data::Dataset::open(&with_speed).unwrap().power;
    assert!(original.power.iter().any(|p| p.speed_mps.unwrap() > 0.1));
    assert_eq!(power.len(), original.power.len());
    for (p, o) in power.iter().zip(&original.power) {
        assert!((p.speed_mps.unwrap() - o.speed_mps.unwrap()).abs() < 1e-9);
    }
    // A given cloud is taken as it is, not fused again from the images: every third point of
    // the world's cloud (the fused cloud of the plain ingest is the world's own).
    let read = |p: &Path| cotnav_data::cloud::PointCloud::read(p).unwrap();
    let fused = read(&dir.path().join("plain/cloud.ply"));
    let mut thinned = read(&world.join("cloud.ply"));
    thinned.points = thinned.points.into_iter().step_by(3).collect();
    thinned.colors = thinned.colors.map(|c| c.into_iter().step_by(3).collect());
    assert!(thinned.len() < fused.len() / 2);
    let given = dir.path().join("thinned.ply");
    thinned.write(&given).unwrap();
    let with_cloud = dir.path().join("with-cloud");
    let done = ingest(
        &dir.path().join("plain.bag"),
        &with_cloud,
        &world,
        &["--cloud", given.to_str().unwrap()],
    );
    assert!(done.status.success(), "{}", text(&done));
    assert!(
        read(&with_cloud.join("cloud.ply")) == thinned,
        "the given cloud is kept"
    );
    // So is the cloud of a PointCloud2 topic: a bag whose /cloud_map holds the thinned cloud.
    let original_cloud = dir.path().join("world-cloud.ply");
    std::fs::rename(world.join("cloud.ply"), &original_cloud).unwrap();
    std::fs::copy(&given, world.join("cloud.ply")).unwrap();
    dataset_to_bag(&world, &dir.path().join("cloud.bag"), &[]);
    std::fs::rename(&original_cloud, world.join("cloud.ply")).unwrap();
    let from_topic = dir.path().join("cloud-topic");
    let done = ingest(
        &dir.path().join("cloud.bag"),
        &from_topic,
        &world,
        &["--cloud", "/cloud_map"],
    );
    assert!(done.status.success(), "{}", text(&done));
    let topic_cloud = read(&from_topic.join("cloud.ply"));
    assert_eq!(
        topic_cloud.points, thinned.points,
        "the topic's cloud is kept"
    );
    // The SL labels of the ingested dataset equal the original's.
    let plain = dir.path().join("plain");
    for root in [&world, &plain] {
        let labelled = cotnav(&["label", root.to_str().unwrap(), "--set", "sl"]);
        assert!(labelled.status.success(), "{}", text(&labelled));
    }
    let (mut same, mut total) = (0usize, 0usize);
    for k in &original.keyframes {
        let read = |root: &Path| {
            image::open(
                root.join("labels/sl")
                    .join(format!("{}.png", k.file_stem())),
            )
            .unwrap()
            .into_luma16()
            .into_raw()
        };
        let (a, b) = (read(&world), read(&plain));
        total += a.len();
        same += a.iter().zip(&b).filter(|(x, y)| x == y).count();
    }
    assert_eq!(
        same,
        total,
        "SL labels differ on {} of {total} pixels",
        total - same
    );
}

#[test]
fn a_broken_bag_or_a_wrong_topic_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "5", &[]).status.success());
    let unindexed = dir.path().join("unindexed.bag");
    dataset_to_bag(&world, &unindexed, &["--unindexed"]);
    let out = dir.path().join("out");
    let refused = ingest(&unindexed, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "index_pos is 0: the recording was interrupted");
    let truncated = dir.path().join("truncated.bag");
    dataset_to_bag(&world, &truncated, &["--truncate", "200000"]);
    let cut = ingest(&truncated, &out, &world, &[]);
    assert!(text(&cut).contains("it is truncated"), "{}", text(&cut));
    let bag = dir.path().join("ok.bag");
    dataset_to_bag(&world, &bag, &[]);
    let wrong = ingest(&bag, &out, &world, &["--battery", "/odom"]);
    says(
        &wrong,
        "--battery /odom: the topic is a nav_msgs/Odometry; --battery expects a sensor_msgs/BatteryState topic",
    );
    let missing = ingest(&bag, &out, &world, &["--rgb", "/nope"]);
    says(
        &missing,
        "--rgb /nope: no such topic in the bag; it has /battery",
    );
    assert!(!out.exists(), "nothing written on bad input");
}

#[test]
fn a_tum_folder_ingests_back_to_the_dataset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "6", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let tum = dir.path().join("tum");
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/reference/dataset_to_tum.py");
    let written = std::process::Command::new(python())
        .arg(script)
        .arg(&world)
        .arg(&tum)
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", text(&written));
    let c = &original.spec.camera;
    let m = &c.base_t_camera;
    let offset = format!(
        "--base-frame-offset={}",
        m.translation
            .iter()
            .chain(&m.quaternion_xyzw)
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    let intrinsics = format!("{},{},{},{}", c.fx, c.fy, c.cx, c.cy);
    let power = tum.join("power.csv");
    let robot = world.join("dataset.toml");
    let ingest_tum = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "ingest",
            "tum",
            tum.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--power",
            power.to_str().unwrap(),
            "--intrinsics",
            &intrinsics,
            "--robot",
            robot.to_str().unwrap(),
            &offset,
        ];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    let out = dir.path().join("back");
    let done = ingest_tum(&out, &["--keyframe-distance", "0", "--keyframe-angle", "0"]);
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
        assert!((k.timestamp - o.timestamp).abs() < 1e-6);
        assert!((k.world_t_camera.translation() - o.world_t_camera.translation()).norm() < 1e-6);
        let turned = k
            .world_t_camera
            .0
            .rotation
            .angle_to(&o.world_t_camera.0.rotation);
        assert!(turned < 1e-6, "keyframe {}: {turned} rad", k.id);
        assert_eq!(back.read_rgb(k).unwrap(), original.read_rgb(o).unwrap());
        let (d1, d0) = (back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
        assert!(d1
            .as_raw()
            .iter()
            .zip(d0.as_raw())
            .all(|(x, y)| x.abs_diff(*y) <= 1));
    }
    assert_eq!(back.trajectory.len(), original.trajectory.len());
    for (s, o) in back.trajectory.iter().zip(&original.trajectory) {
        let moved = (s.world_t_base.translation() - o.world_t_base.translation()).norm();
        let turned = s
            .world_t_base
            .0
            .rotation
            .angle_to(&o.world_t_base.0.rotation);
        assert!(moved < 1e-9 && turned < 1e-6, "{moved} m, {turned} rad");
    }
    assert_eq!(back.power, original.power);
    // Without --intrinsics, TUM's 640x480 default is refused for these 80x60 images.
    let guessed = dir.path().join("guessed");
    let refused = cotnav(&[
        "ingest",
        "tum",
        tum.to_str().unwrap(),
        "--out",
        guessed.to_str().unwrap(),
        "--power",
        power.to_str().unwrap(),
        "--robot",
        robot.to_str().unwrap(),
        &offset,
    ]);
    assert!(!refused.status.success());
    says(&refused, "found 80x60; the TUM default intrinsics");
    says(&refused, "give --intrinsics fx,fy,cx,cy");
    assert!(!guessed.exists());
    // A NaN in the battery log is refused with its line; nothing is written.
    let log = std::fs::read_to_string(tum.join("power.csv")).unwrap();
    let mut lines: Vec<String> = log.lines().map(String::from).collect();
    let fields: Vec<&str> = lines[3].split(',').collect();
    lines[3] = format!("{},NaN,{}", fields[0], fields[2..].join(","));
    std::fs::write(tum.join("power.csv"), lines.join("\n") + "\n").unwrap();
    let other = dir.path().join("nan");
    let refused = ingest_tum(&other, &[]);
    assert!(!refused.status.success());
    says(&refused, "power.csv: line 4");
    assert!(!other.exists());
}
