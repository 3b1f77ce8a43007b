//! End-to-end: `cotnav ingest`: ROS1 bags written by rosbags and TUM folders back to the dataset
//! they came from; broken inputs refused by name.

use crate::common::*;
use std::path::Path;
use std::process::Output;

/// `cotnav ingest bag` with the script's topics (`extra`: flag, topic pairs replacing them) and
/// `dataset`'s robot and camera mounting.
fn ingest(bag: &Path, out: &Path, dataset: &Path, extra: &[&str]) -> Output {
    // The camera's mount of the dataset, unless `extra` gives `--base-frame-offset` (empty: none).
    let offset = match extra.chunks(2).find(|p| p[0] == "--base-frame-offset") {
        Some(pair) if pair[1].is_empty() => String::new(),
        Some(pair) => format!("--base-frame-offset={}", pair[1]),
        None => base_frame_offset(&cotnav_data::Dataset::open(dataset).unwrap().spec.camera),
    };
    let extra: Vec<&str> = extra
        .chunks(2)
        .filter(|p| p[0] != "--base-frame-offset")
        .flatten()
        .copied()
        .collect();
    let robot = dataset.join("dataset.toml");
    let mut topics = [
        ("--rgb", "/camera/color/image_raw"),
        ("--depth", "/camera/depth/image_rect_raw"),
        ("--camera-info", "/camera/color/camera_info"),
        ("--odom", "/odom"),
        ("--battery", "/battery"),
    ];
    // `extra` pairs replace a topic of the same flag (an empty topic drops the flag); other
    // pairs are passed on.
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
    for (flag, topic) in topics.iter().filter(|t| !t.1.is_empty()) {
        args.extend([*flag, *topic]);
    }
    args.extend([
        "--robot",
        robot.to_str().unwrap(),
        "--keyframe-distance",
        "0",
        "--keyframe-angle",
        "0",
    ]);
    if !offset.is_empty() {
        args.push(&offset);
    }
    args.extend(passed);
    cotnav(&args)
}

/// Asserts that `back`, ingested from a recording of `original` (`name`), holds its robot,
/// camera, keyframes (stamps, poses, RGB equal, depth within 1 mm), trajectory and power.
fn assert_same_recording(name: &str, original: &cotnav_data::Dataset, back: &cotnav_data::Dataset) {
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
        assert_same_recording(name, &original, &cotnav_data::Dataset::open(&out).unwrap());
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
    let no_gap = ingest(&bag, &out, &world, &["--max-gap", "0"]);
    says(
        &no_gap,
        "--max-gap 0; expected a positive number of seconds",
    );
    let no_range = ingest(&bag, &out, &world, &["--max-depth", "0"]);
    says(
        &no_range,
        "ok.bag: --min-depth 0.3 --max-depth 0: camera.max_depth_m: found 0, expected a positive number",
    );
    // A camera never calibrated (K all zeros) is refused naming its CameraInfo topic.
    let uncalibrated = dir.path().join("uncalibrated.bag");
    dataset_to_bag(&world, &uncalibrated, &["--uncalibrated"]);
    let refused = ingest(&uncalibrated, &out, &world, &[]);
    assert!(!refused.status.success());
    says(
        &refused,
        "uncalibrated.bag: topic /camera/color/camera_info: camera.fx: found 0, expected a positive number",
    );
    says(&refused, "a camera never calibrated publishes K all zeros");
    // A battery that does not measure its current (NaN in every BatteryState) is refused.
    let voltage_only = dir.path().join("voltage-only.bag");
    dataset_to_bag(&world, &voltage_only, &["--unmeasured-current"]);
    let refused = ingest(&voltage_only, &out, &world, &[]);
    assert!(!refused.status.success());
    let battery_messages = std::fs::read_to_string(world.join("power.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    says(
        &refused,
        &format!(
            "voltage-only.bag: topic /battery: BatteryState messages with a measured voltage and \
             current; {battery_messages} of {battery_messages} have a NaN voltage or current"
        ),
    );
    // A pose without an orientation (all-zero quaternion) is refused naming its message.
    let unset = dir.path().join("unset.bag");
    dataset_to_bag(&world, &unset, &["--unset-orientation", "1"]);
    let refused = ingest(&unset, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "unset.bag: topic /odom, message stamped ");
    says(
        &refused,
        "orientation [0.0, 0.0, 0.0, 0.0] (x, y, z, w); expected a rotation quaternion, not zero",
    );
    let missing = ingest(&bag, &out, &world, &["--rgb", "/nope"]);
    says(
        &missing,
        "--rgb /nope: no such topic in the bag; it has /battery",
    );
    assert!(!out.exists(), "nothing written on bad input");
}

/// `world` written as a TUM folder at `tum` by the repo's script (depth `factor` units per metre
/// when given).
fn tum_folder(world: &Path, tum: &Path, factor: Option<&str>) {
    let mut command = std::process::Command::new(python());
    command
        .arg(repo().join("scripts/reference/dataset_to_tum.py"))
        .arg(world)
        .arg(tum);
    command.args(factor);
    let written = command.output().unwrap();
    assert!(written.status.success(), "{}", text(&written));
}

/// `cotnav ingest tum` of the TUM folder `folder` made from `world` (its camera, robot and
/// power.csv from `power_dir`) into `out`, with `extra` flags.
fn ingest_tum_folder(
    folder: &Path,
    power_dir: &Path,
    world: &Path,
    out: &Path,
    extra: &[&str],
) -> Output {
    let c = cotnav_data::Dataset::open(world).unwrap().spec.camera;
    let intrinsics = format!("{},{},{},{}", c.fx, c.fy, c.cx, c.cy);
    let offset = base_frame_offset(&c);
    let power = power_dir.join("power.csv");
    let robot = world.join("dataset.toml");
    let mut args = vec![
        "ingest",
        "tum",
        folder.to_str().unwrap(),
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
}

#[test]
fn a_tum_folder_ingests_back_to_the_dataset_it_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "6", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let tum = dir.path().join("tum");
    tum_folder(&world, &tum, None);
    let ingest_from = |folder: &Path, out: &Path, extra: &[&str]| {
        ingest_tum_folder(folder, &tum, &world, out, extra)
    };
    let ingest_tum = |out: &Path, extra: &[&str]| ingest_from(&tum, out, extra);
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
    // Keyframe choice: a new keyframe after 2.5 median steps of travel or of turning since the
    // last one, chosen here from the original camera poses.
    let poses: Vec<_> = original
        .keyframes
        .iter()
        .map(|k| k.world_t_camera)
        .collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let steps = |f: &dyn Fn(usize) -> f64| median((1..poses.len()).map(f).collect());
    let distance = 2.5 * steps(&|i| (poses[i].translation() - poses[i - 1].translation()).norm());
    let angle = 2.5
        * steps(&|i| {
            poses[i]
                .0
                .rotation
                .angle_to(&poses[i - 1].0.rotation)
                .to_degrees()
        });
    let mut expected = vec![0usize];
    for i in 1..poses.len() {
        let last = &poses[*expected.last().unwrap()];
        let moved = (poses[i].translation() - last.translation()).norm();
        let turned = poses[i].0.rotation.angle_to(&last.0.rotation).to_degrees();
        if moved >= distance || turned >= angle {
            expected.push(i);
        }
    }
    assert!(
        expected.len() > 2 && expected.len() < poses.len() / 2,
        "{expected:?}"
    );
    let sparse = dir.path().join("sparse");
    let (d, a) = (distance.to_string(), angle.to_string());
    let done = ingest_tum(
        &sparse,
        &["--keyframe-distance", &d, "--keyframe-angle", &a],
    );
    assert!(done.status.success(), "{}", text(&done));
    let chosen: Vec<f64> = cotnav_data::Dataset::open(&sparse)
        .unwrap()
        .keyframes
        .iter()
        .map(|k| k.timestamp)
        .collect();
    let wanted: Vec<f64> = expected
        .iter()
        .map(|&i| original.keyframes[i].timestamp)
        .collect();
    assert_eq!(chosen, wanted);
    // --depth-factor: depth PNGs of 1000 units per metre read back to the same depth.
    let millimetres = dir.path().join("tum-mm");
    tum_folder(&world, &millimetres, Some("1000"));
    let from_mm = dir.path().join("from-mm");
    let every = ["--keyframe-distance", "0", "--keyframe-angle", "0"];
    let done = ingest_from(
        &millimetres,
        &from_mm,
        &[&every[..], &["--depth-factor", "1000"]].concat(),
    );
    assert!(done.status.success(), "{}", text(&done));
    assert_same_recording(
        "TUM at 1000 depth units per metre",
        &original,
        &cotnav_data::Dataset::open(&from_mm).unwrap(),
    );
    let tum_units = dir.path().join("tum-units");
    assert!(ingest_from(&millimetres, &tum_units, &every)
        .status
        .success());
    let fifth = cotnav_data::Dataset::open(&tum_units).unwrap();
    let (k, o) = (&fifth.keyframes[0], &original.keyframes[0]);
    let (d1, d0) = (
        fifth.read_depth(k).unwrap(),
        original.read_depth(o).unwrap(),
    );
    assert!(
        d1.as_raw()
            .iter()
            .zip(d0.as_raw())
            .filter(|(_, y)| **y > 2000)
            .all(|(x, y)| x.abs_diff(*y / 5) <= 1),
        "the default 5000 units per metre reads a fifth of the depth"
    );
    // Without --intrinsics, TUM's 640x480 default is refused for these 80x60 images.
    let guessed = dir.path().join("guessed");
    let (power, robot) = (tum.join("power.csv"), world.join("dataset.toml"));
    let offset = base_frame_offset(&original.spec.camera);
    let without_intrinsics = |extra: &[&str]| {
        let mut args = vec![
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
        ];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    let refused = without_intrinsics(&[]);
    assert!(!refused.status.success());
    says(&refused, "found 80x60; the TUM default intrinsics");
    says(&refused, "give --intrinsics fx,fy,cx,cy");
    // Intrinsics or a depth range a dataset could not be opened with are refused before
    // anything is written.
    let zero_fy = without_intrinsics(&["--intrinsics", "50,0,40,30"]);
    assert!(!zero_fy.status.success());
    says(
        &zero_fy,
        "--intrinsics `50,0,40,30`: expected four positive numbers fx,fy,cx,cy (pixels)",
    );
    let no_factor = ingest_tum(&guessed, &["--depth-factor", "0"]);
    says(
        &no_factor,
        "--depth-factor 0; expected a positive number of depth PNG units per metre",
    );
    let no_angle = ingest_tum(&guessed, &["--keyframe-angle", "nan"]);
    assert!(!no_angle.status.success());
    says(&no_angle, "--keyframe-angle NaN; expected degrees >= 0");
    let inverted = ingest_tum(&guessed, &["--min-depth", "12"]);
    assert!(!inverted.status.success());
    says(
        &inverted,
        "tum: --min-depth 12 --max-depth 10: camera.min_depth_m: found 12, expected 0 <= min_depth_m < max_depth_m (10)",
    );
    assert!(!guessed.exists());
    // A pose repeated with its stamp (a message recorded twice) is dropped and counted, so the
    // dataset's stamps increase strictly and `cotnav check` passes.
    let poses = std::fs::read_to_string(tum.join("groundtruth.txt")).unwrap();
    let mut lines: Vec<&str> = poses.lines().collect();
    lines.insert(6, lines[5]);
    std::fs::write(tum.join("groundtruth.txt"), lines.join("\n") + "\n").unwrap();
    let twice = dir.path().join("twice");
    let done = ingest_tum(&twice, &[]);
    assert!(done.status.success(), "{}", text(&done));
    says(
        &done,
        "dropped 1 poses repeating the stamp of the one before",
    );
    let checked = cotnav(&["check", twice.to_str().unwrap()]);
    assert!(checked.status.success(), "{}", text(&checked));
    assert_eq!(
        cotnav_data::Dataset::open(&twice).unwrap().trajectory.len(),
        original.trajectory.len()
    );
    // A NaN in the battery log is refused with its line; so is, by the check of the tables
    // before they are committed, a voltage of 0; nothing is written.
    let log = std::fs::read_to_string(tum.join("power.csv")).unwrap();
    let lines: Vec<String> = log.lines().map(String::from).collect();
    let fields: Vec<String> = lines[3].split(',').map(String::from).collect();
    let with_voltage = |voltage: &str| {
        let mut lines = lines.clone();
        lines[3] = format!("{},{voltage},{}", fields[0], fields[2..].join(","));
        std::fs::write(tum.join("power.csv"), lines.join("\n") + "\n").unwrap();
    };
    with_voltage("0");
    let other = dir.path().join("nan");
    let refused = ingest_tum(&other, &[]);
    assert!(!refused.status.success());
    says(
        &refused,
        "nan: the dataset it would write: tables that `cotnav check` accepts, found 1 problem(s), \
         so nothing was written: power.csv: line 4, field voltage_v: found 0; expected a \
         positive, finite voltage",
    );
    assert!(!other.exists());
    // A battery log of its header alone is named as that.
    std::fs::write(tum.join("power.csv"), format!("{}\n", lines[0])).unwrap();
    let refused = ingest_tum(&other, &[]);
    says(
        &refused,
        "power.csv: file: fewer than 2 rows; expected a battery log",
    );
    assert!(!other.exists());
    with_voltage("NaN");
    let refused = ingest_tum(&other, &[]);
    assert!(!refused.status.success());
    says(&refused, "power.csv: line 4");
    assert!(!other.exists());
}

/// `np.interp`: `ys` at `x` linearly between the samples `xs` (sorted), held at the ends.
fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let i = xs.iter().take_while(|&&t| t < x).count();
    if i == 0 {
        return ys[0];
    }
    if i == xs.len() {
        return ys[xs.len() - 1];
    }
    let f = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
    ys[i - 1] + f * (ys[i] - ys[i - 1])
}

#[test]
fn a_bag_ingest_follows_max_gap_a_tum_pose_file_and_the_odometry_twist() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "7", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    // Depth 30 ms after each colour image, and the speeds in the odometry's twist.
    let bag = dir.path().join("late-depth.bag");
    dataset_to_bag(&world, &bag, &["--depth-delay", "0.03", "--odom-twist"]);
    let out = dir.path().join("out");
    let refused = ingest(&bag, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "within --max-gap 0.02 s");
    says(&refused, "30 skipped: no depth image within the gap");
    assert!(!out.exists());
    let done = ingest(
        &bag,
        &out,
        &world,
        &["--max-gap", "0.04", "--speed", "/odom"],
    );
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    // speed_mps: the twist's norm (the script's power speed at each pose stamp), interpolated
    // again at each battery stamp.
    let (pt, pv): (Vec<f64>, Vec<f64>) = original
        .power
        .iter()
        .map(|p| (p.timestamp, p.speed_mps.unwrap()))
        .unzip();
    let tt: Vec<f64> = original.trajectory.iter().map(|s| s.timestamp).collect();
    let twist: Vec<f64> = tt.iter().map(|&t| interp(&pt, &pv, t)).collect();
    assert_eq!(back.power.len(), original.power.len());
    let mut moving = 0;
    for p in &back.power {
        let want = interp(&tt, &twist, p.timestamp);
        let got = p.speed_mps.unwrap();
        assert!(
            (got - want).abs() < 1e-6,
            "{got} vs {want} at {}",
            p.timestamp
        );
        moving += usize::from(want > 0.1);
    }
    assert!(moving > back.power.len() / 2, "the speeds are not all zero");

    // --poses: base poses from a TUM file instead of the odometry; here the drive moved 1 m
    // along x, so every camera moves 1 m along x.
    let poses = dir.path().join("poses.txt");
    let lines: Vec<String> = original
        .trajectory
        .iter()
        .map(|s| {
            let t = s.world_t_base.translation();
            let q = s.world_t_base.0.rotation.coords;
            format!(
                "{} {} {} {} {} {} {} {}",
                s.timestamp,
                t.x + 1.0,
                t.y,
                t.z,
                q.x,
                q.y,
                q.z,
                q.w
            )
        })
        .collect();
    std::fs::write(&poses, lines.join("\n") + "\n").unwrap();
    let moved = dir.path().join("moved");
    let done = ingest(
        &bag,
        &moved,
        &world,
        &[
            "--odom",
            "",
            "--poses",
            poses.to_str().unwrap(),
            "--max-gap",
            "0.04",
        ],
    );
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&moved).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
        let d = k.world_t_camera.translation() - o.world_t_camera.translation();
        assert!(
            (d.x - 1.0).hypot(d.y).hypot(d.z) < 1e-6,
            "keyframe {}: moved by {d:?}",
            k.id
        );
    }
}

#[test]
fn ros2_bags_in_sqlite_and_mcap_ingest_back_to_the_dataset_they_came_from() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "8", &[]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    for (format, extra) in [
        ("ros2-sqlite3", vec![]),
        (
            "ros2-mcap",
            vec![
                "--rgb-encoding",
                "bgr8",
                "--depth-encoding",
                "32FC1",
                "--odom-twist",
            ],
        ),
    ] {
        let bag = dir.path().join(format);
        dataset_to_bag(&world, &bag, &[&["--format", format][..], &extra].concat());
        let out = dir.path().join(format!("{format}-dataset"));
        let done = ingest(&bag, &out, &world, &["--speed", "/odom"]);
        assert!(done.status.success(), "{format}: {}", text(&done));
        says(&done, "read 30 entries of /camera/color/image_raw");
        let back = cotnav_data::Dataset::open(&out).unwrap();
        assert_same_recording(format, &original, &back);
        // The one storage file alone reads as the folder does.
        let storage = std::fs::read_dir(&bag)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|x| x == "db3" || x == "mcap"))
            .unwrap();
        let alone = dir.path().join(format!("{format}-file"));
        let done = ingest(&storage, &alone, &world, &[]);
        assert!(done.status.success(), "{format}: {}", text(&done));
        assert_eq!(
            cotnav_data::Dataset::open(&alone).unwrap().keyframes.len(),
            original.keyframes.len()
        );
        // The SL labels of the ingested dataset equal the original's.
        if format == "ros2-mcap" {
            for root in [&world, &out] {
                let labelled = cotnav(&["label", root.to_str().unwrap(), "--set", "sl"]);
                assert!(labelled.status.success(), "{}", text(&labelled));
            }
            for k in &original.keyframes {
                let read = |root: &Path| {
                    std::fs::read(
                        root.join("labels/sl")
                            .join(format!("{}.png", k.file_stem())),
                    )
                    .unwrap()
                };
                let (a, b) = (
                    image::load_from_memory(&read(&world))
                        .unwrap()
                        .into_luma16(),
                    image::load_from_memory(&read(&out)).unwrap().into_luma16(),
                );
                assert!(a == b, "SL labels of keyframe {}", k.id);
            }
        }
    }
    // A file that is no SQLite database, and an MCAP cut short: refused by name, nothing
    // written.
    let fake = dir.path().join("fake.db3");
    std::fs::write(
        &fake,
        b"this is not a database, only text that looks like none",
    )
    .unwrap();
    let out = dir.path().join("refused");
    let refused = ingest(&fake, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "fake.db3");
    says(&refused, "the file is not an SQLite database");
    // An SQLite database of something else.
    let other = dir.path().join("other.db3");
    let made = std::process::Command::new(python())
        .args([
            "-c",
            "import sqlite3, sys\ndb = sqlite3.connect(sys.argv[1])\ndb.execute('CREATE TABLE readings (t REAL, v REAL)')\ndb.commit()",
            other.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", text(&made));
    let refused = ingest(&other, &out, &world, &[]);
    assert!(!refused.status.success());
    says(
        &refused,
        "other.db3: rosbag2 storage: a rosbag2 SQLite database with tables `topics` and `messages` (no such table: topics)",
    );
    let db3 = dir.path().join("ros2-sqlite3/ros2-sqlite3.db3");
    let bytes = std::fs::read(&db3).unwrap();
    let half = dir.path().join("half.db3");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    let refused = ingest(&half, &out, &world, &[]);
    assert!(!refused.status.success());
    says(
        &refused,
        "half.db3: rosbag2 storage: a whole SQLite database; it is damaged or truncated",
    );
    // A database a recorder holds locked (SQLite's exclusive lock, taken by Python's sqlite3
    // and held while cotnav reads).
    let locked = dir.path().join("locked.db3");
    std::fs::write(&locked, &bytes).unwrap();
    let mut holder = std::process::Command::new(python())
        .args([
            "-c",
            "import sqlite3, sys, time\ndb = sqlite3.connect(sys.argv[1], isolation_level=None)\ndb.execute('BEGIN EXCLUSIVE')\nprint('locked', flush=True)\ntime.sleep(120)",
            locked.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(holder.stdout.as_mut().unwrap()),
        &mut line,
    )
    .unwrap();
    assert_eq!(line.trim(), "locked");
    let refused = ingest(&locked, &out, &world, &[]);
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert!(!refused.status.success());
    says(
        &refused,
        "locked.db3: rosbag2 storage: a database that is not locked (a recorder may still be writing it)",
    );
    let mcap = std::fs::read_dir(dir.path().join("ros2-mcap"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let refused = ingest(&cut, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "cut.mcap");
    says(&refused, "the file is damaged or truncated");
    assert!(!out.exists());
}

#[test]
fn compressed_colour_and_depth_images_ingest_like_raw_ones() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "9", &["--frames", "8"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let topics = [
        "--rgb",
        "/camera/color/image_raw/compressed",
        "--depth",
        "/camera/depth/image_rect_raw/compressedDepth",
    ];
    // PNG colour (lossless) and compressedDepth in a ROS1 bag: the same dataset back.
    let bag = dir.path().join("png.bag");
    dataset_to_bag(
        &world,
        &bag,
        &["--compressed-rgb", "png", "--compressed-depth"],
    );
    let out = dir.path().join("png");
    let done = ingest(&bag, &out, &world, &topics);
    assert!(done.status.success(), "{}", text(&done));
    assert_same_recording(
        "CompressedImage png",
        &original,
        &cotnav_data::Dataset::open(&out).unwrap(),
    );
    // A bgr8 camera's: `bgr8; png compressed bgr8` holds standard PNG colour, as every
    // compressed_image_transport image does (no channel to swap back).
    let bag = dir.path().join("bgr.bag");
    dataset_to_bag(
        &world,
        &bag,
        &["--rgb-encoding", "bgr8", "--compressed-rgb", "png"],
    );
    let out = dir.path().join("bgr");
    let done = ingest(&bag, &out, &world, &topics[..2]);
    assert!(done.status.success(), "{}", text(&done));
    assert_same_recording(
        "bgr8; png compressed bgr8",
        &original,
        &cotnav_data::Dataset::open(&out).unwrap(),
    );
    // JPEG colour in a ROS2 MCAP bag: depth exact, colour within JPEG's loss.
    let bag = dir.path().join("jpeg");
    dataset_to_bag(
        &world,
        &bag,
        &[
            "--format",
            "ros2-mcap",
            "--compressed-rgb",
            "jpeg",
            "--compressed-depth",
        ],
    );
    let out = dir.path().join("jpeg-dataset");
    let done = ingest(&bag, &out, &world, &topics);
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
        assert_eq!(back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
        let (a, b) = (back.read_rgb(k).unwrap(), original.read_rgb(o).unwrap());
        let mean = a
            .as_raw()
            .iter()
            .zip(b.as_raw())
            .map(|(x, y)| x.abs_diff(*y) as f64)
            .sum::<f64>()
            / a.as_raw().len() as f64;
        assert!(
            mean > 0.0 && mean < 4.0,
            "keyframe {}: mean |RGB error| {mean}",
            k.id
        );
    }
    // A raw Image topic named as compressed is still read by its type: no flag to change.
    let wrong = ingest(
        &bag,
        &dir.path().join("refused"),
        &world,
        &["--rgb", "/odom"],
    );
    says(
        &wrong,
        "expects a sensor_msgs/Image or sensor_msgs/CompressedImage topic",
    );
}

/// The RGB image `<id><suffix>.png` that a reference writer put in `dir`.
fn reference_rgb(dir: &Path, id: &impl std::fmt::Display, suffix: &str) -> image::RgbImage {
    image::open(dir.join(format!("{id}{suffix}.png")))
        .unwrap()
        .into_rgb8()
}

/// Every colour encoding a camera driver publishes, written from the synthetic RGB by the
/// rosbags script and decoded by OpenCV with cv_bridge's conversion as the reference: packed,
/// alpha, mono and 16-bit images exactly (16-bit scaled by 255 / 65535 as cv_bridge does);
/// 4:2:2 Y'CbCr within 1 of OpenCV's fixed-point BT.601; Bayer mosaics exactly but on the
/// one-pixel border, which OpenCV fills its own way (cotnav mirrors the missing neighbours);
/// and each near the original.
#[test]
fn every_colour_encoding_ingests_as_opencv_decodes_it() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "13", &["--frames", "3"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let (w, h) = (original.spec.camera.width, original.spec.camera.height);
    for (encoding, tolerance, ring, near) in [
        ("rgba8", 0, 0, 0.0),
        ("bgra8", 0, 0, 0.0),
        ("mono8", 0, 0, 40.0),
        ("yuv422", 1, 0, 6.0),
        ("yuv422_yuy2", 1, 0, 6.0),
        ("bayer_rggb8", 0, 1, 12.0),
        ("bayer_bggr8", 0, 1, 12.0),
        ("bayer_gbrg8", 0, 1, 12.0),
        ("bayer_grbg8", 0, 1, 12.0),
        ("rgb16", 0, 0, 0.0),
        ("bgr16", 0, 0, 0.0),
        ("rgba16", 0, 0, 0.0),
        ("bgra16", 0, 0, 0.0),
        ("mono16", 0, 0, 40.0),
    ] {
        let bag = dir.path().join(format!("{encoding}.bag"));
        let opencv = dir.path().join(format!("{encoding}-opencv"));
        dataset_to_bag(
            &world,
            &bag,
            &[
                "--rgb-encoding",
                encoding,
                "--opencv-rgb",
                opencv.to_str().unwrap(),
            ],
        );
        let out = dir.path().join(encoding);
        let done = ingest(&bag, &out, &world, &[]);
        assert!(done.status.success(), "{encoding}: {}", text(&done));
        let back = cotnav_data::Dataset::open(&out).unwrap();
        assert_eq!(back.keyframes.len(), original.keyframes.len(), "{encoding}");
        for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
            let ours = back.read_rgb(k).unwrap();
            let reference = reference_rgb(&opencv, &o.id, "");
            let truth = original.read_rgb(o).unwrap();
            let (mut worst, mut error) = (0, 0.0);
            for y in 0..h {
                for x in 0..w {
                    let (a, b, t) = (
                        ours.get_pixel(x, y),
                        reference.get_pixel(x, y),
                        truth.get_pixel(x, y),
                    );
                    error += (0..3).map(|c| a[c].abs_diff(t[c]) as f64).sum::<f64>();
                    if x >= ring && y >= ring && x + ring < w && y + ring < h {
                        worst = worst.max((0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap());
                    }
                }
            }
            assert!(
                worst <= tolerance,
                "{encoding}, keyframe {}: {worst} from OpenCV's decoding",
                k.id
            );
            let mean = error / (w * h * 3) as f64;
            assert!(
                mean <= near && (near == 0.0 || mean > 0.0),
                "{encoding}, keyframe {}: mean |error| {mean} against the original",
                k.id
            );
        }
    }
}

/// Checks that `back`, ingested from a recording of `original` through a distorting lens, is
/// rectified as OpenCV rectifies it (`opencv`: the reference writer's `<id>.png`,
/// `<id>-depth.png` and `<id>-raw.png`).
fn assert_rectified_like_opencv(
    name: &str,
    back: &cotnav_data::Dataset,
    original: &cotnav_data::Dataset,
    opencv: &Path,
) {
    assert_eq!(back.spec.camera, original.spec.camera);
    let (w, h) = (original.spec.camera.width, original.spec.camera.height);
    for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
        let ours = back.read_rgb(k).unwrap();
        let reference = reference_rgb(opencv, &o.id, "");
        let truth = original.read_rgb(o).unwrap();
        let raw = reference_rgb(opencv, &o.id, "-raw");
        // Where both rectifications see the raw image (OpenCV's border pixels blend with black).
        let (mut n, mut to_opencv, mut to_truth, mut worst) = (0, 0.0, 0.0, 0u8);
        let (mut raw_to_truth, mut centre, mut centre_n) = (0.0, 0.0, 0);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let near = (-1i32..=1).all(|dy| {
                    (-1i32..=1).all(|dx| {
                        let p = reference.get_pixel((x as i32 + dx) as u32, (y as i32 + dy) as u32);
                        p.0 != [0, 0, 0]
                    })
                });
                if !near {
                    continue;
                }
                let (a, b, t) = (
                    ours.get_pixel(x, y),
                    reference.get_pixel(x, y),
                    truth.get_pixel(x, y),
                );
                n += 1;
                let in_centre = x.abs_diff(w / 2) < w / 6 && y.abs_diff(h / 2) < h / 6;
                centre_n += in_centre as usize;
                for c in 0..3 {
                    to_opencv += a[c].abs_diff(b[c]) as f64;
                    to_truth += a[c].abs_diff(t[c]) as f64;
                    raw_to_truth += raw.get_pixel(x, y)[c].abs_diff(t[c]) as f64;
                    if in_centre {
                        centre += a[c].abs_diff(t[c]) as f64;
                    }
                    worst = worst.max(a[c].abs_diff(b[c]));
                }
            }
        }
        let mean = |sum: f64, n: usize| sum / (3 * n) as f64;
        let (to_opencv, to_truth) = (mean(to_opencv, n), mean(to_truth, n));
        let (raw_to_truth, centre) = (mean(raw_to_truth, n), mean(centre, centre_n));
        assert!(
            n > (w * h) as usize * 3 / 4,
            "{name}, keyframe {}: {n} pixels compared",
            k.id
        );
        assert!(
            to_opencv < 0.5 && worst <= 8,
            "{name}, keyframe {}: mean |RGB - OpenCV| {to_opencv}, worst {worst}",
            k.id
        );
        // The distortion undone: near the original where the lens shrinks the scene least (the
        // periphery, squeezed by the barrel lens, comes back blurred), and far nearer to it than
        // the raw image is.
        assert!(
            centre < 6.0 && to_truth < 0.5 * raw_to_truth,
            "{name}, keyframe {}: mean |RGB - original| {centre} in the centre, {to_truth} in all \
             (the raw image: {raw_to_truth})",
            k.id
        );
        // Depth at the nearest raw pixel: OpenCV's choice on all but rounding ties.
        let depth = back.read_depth(k).unwrap();
        let reference = image::open(opencv.join(format!("{}-depth.png", o.id)))
            .unwrap()
            .into_luma16();
        let same = depth
            .as_raw()
            .iter()
            .zip(reference.as_raw())
            .filter(|(a, b)| a == b)
            .count();
        assert!(
            same as f64 > 0.99 * depth.as_raw().len() as f64,
            "{name}, keyframe {}: {same} of {} depths as OpenCV's",
            k.id,
            depth.as_raw().len()
        );
    }
}

/// A camera with lens distortion: the rosbags script writes the images a plumb_bob lens in
/// front of the synthetic camera takes (OpenCV's undistortPointsIter) and the distortion in
/// the CameraInfo. cotnav refuses to guess whether they are raw or rectified; `--images raw`
/// rectifies them as OpenCV's initUndistortRectifyMap and remap do, `--images rectified` takes
/// them as they are.
#[test]
fn a_distorted_camera_is_rectified_as_opencv_does_or_taken_as_rectified() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "14", &["--frames", "4"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let bag = dir.path().join("distorted.bag");
    let opencv = dir.path().join("opencv");
    dataset_to_bag(
        &world,
        &bag,
        &[
            "--distort=-0.25,0.08,0.001,-0.002,0",
            "--opencv-rect",
            opencv.to_str().unwrap(),
        ],
    );
    let refused = ingest(&bag, &dir.path().join("refused"), &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "topic /camera/color/camera_info");
    says(&refused, "distortion_model `plumb_bob`");
    says(
        &refused,
        "pass --images raw if the images are as the camera took them",
    );
    assert!(!dir.path().join("refused").exists());

    let out = dir.path().join("raw");
    let done = ingest(&bag, &out, &world, &["--images", "raw"]);
    assert!(done.status.success(), "{}", text(&done));
    says(
        &done,
        "rectified the images into a pinhole camera (pixels moved by up to",
    );
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_rectified_like_opencv("bag", &back, &original, &opencv);

    let out = dir.path().join("rectified");
    let done = ingest(&bag, &out, &world, &["--images", "rectified"]);
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.spec.camera, original.spec.camera);
    for k in &back.keyframes {
        let raw = reference_rgb(&opencv, &k.id, "-raw");
        assert_eq!(back.read_rgb(k).unwrap(), raw, "keyframe {}", k.id);
    }
}

/// A TUM folder of a freiburg1-like camera, whose images are not rectified: `--distortion`
/// rectifies them into the pinhole camera of `--intrinsics`, as OpenCV does.
#[test]
fn a_tum_folder_of_distorted_images_is_rectified_as_opencv_does() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "15", &["--frames", "4"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let (tum, opencv) = (dir.path().join("tum"), dir.path().join("opencv"));
    let written = std::process::Command::new(python())
        .arg(repo().join("scripts/reference/dataset_to_tum.py"))
        .args([&world, &tum])
        .arg("--distort=-0.25,0.08,0.001,-0.002,0")
        .arg(&opencv)
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", text(&written));
    let out = dir.path().join("back");
    let keep_all = ["--keyframe-distance", "0", "--keyframe-angle", "0"];
    let done = ingest_tum_folder(
        &tum,
        &tum,
        &world,
        &out,
        &[&keep_all[..], &["--distortion=-0.25,0.08,0.001,-0.002,0"]].concat(),
    );
    assert!(done.status.success(), "{}", text(&done));
    says(&done, "rectified the images into a pinhole camera");
    let back = cotnav_data::Dataset::open(&out).unwrap();
    assert_eq!(back.keyframes.len(), original.keyframes.len());
    assert_rectified_like_opencv("TUM", &back, &original, &opencv);
    let refused = ingest_tum_folder(
        &tum,
        &tum,
        &world,
        &dir.path().join("refused"),
        &["--distortion", "0.1,0.2"],
    );
    assert!(!refused.status.success());
    says(
        &refused,
        "--distortion `0.1,0.2`: expected five numbers k1,k2,p1,p2,k3 (plumb_bob)",
    );
}

/// A robot whose URDF is published: the camera's mount comes from the bag's /tf_static (a
/// chain of two transforms, beside a moving odom -> base_link on /tf), and a LiDAR's too, where
/// no offset is given; the dataset is the one the offsets give. Without a frame tree, or without
/// a chain from the base frame, the flag to give is named.
#[test]
fn mounts_come_from_the_bag_s_frame_tree_where_no_offset_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "16", &["--frames", "4"]).status.success());
    for format in ["ros2-mcap", "ros1"] {
        let bag = dir.path().join(format!("tf-{format}"));
        dataset_to_bag(&world, &bag, &["--tf", "--format", format]);
        let given = dir.path().join(format!("{format}-given"));
        assert!(ingest(&bag, &given, &world, &[]).status.success());
        let from_tf = dir.path().join(format!("{format}-from-tf"));
        let done = ingest(&bag, &from_tf, &world, &["--base-frame-offset", ""]);
        assert!(done.status.success(), "{format}: {}", text(&done));
        says(
            &done,
            "mounted from the bag's frame tree: base_link -> camera_color_optical_frame",
        );
        let (a, b) = (
            cotnav_data::Dataset::open(&given).unwrap(),
            cotnav_data::Dataset::open(&from_tf).unwrap(),
        );
        let (ma, mb) = (
            a.spec.camera.base_t_camera.pose(),
            b.spec.camera.base_t_camera.pose(),
        );
        assert!(
            (ma.translation() - mb.translation()).norm() < 1e-12,
            "{format}"
        );
        assert!(ma.0.rotation.angle_to(&mb.0.rotation) < 1e-9, "{format}");
        assert_same_recording(format, &a, &b);
    }
    let bag = dir.path().join("tf-ros1");

    let bare = dir.path().join("bare.bag");
    dataset_to_bag(&world, &bare, &[]);
    let refused = ingest(
        &bare,
        &dir.path().join("r1"),
        &world,
        &["--base-frame-offset", ""],
    );
    assert!(!refused.status.success());
    says(&refused, "--base-frame-offset: a tf2_msgs/TFMessage topic (/tf_static, /tf) in the bag to place the camera on the robot, found none: give --base-frame-offset");
    let refused = ingest(
        &bag,
        &dir.path().join("r2"),
        &world,
        &["--base-frame-offset", "", "--base-frame", "chassis"],
    );
    assert!(!refused.status.success());
    says(&refused, "a chain of /tf_static or /tf transforms from `chassis` to `camera_color_optical_frame` (the camera); the bag's frame tree has base_link, camera_color_optical_frame, camera_link, odom: give --base-frame FRAME");

    // The LiDAR's mount too: RELLIS-3D's layout with its frame tree, neither offset given.
    let rellis = dir.path().join("rellis");
    let (world, bag) = rellis_world(&rellis, "4", &["--tf"]);
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let offset = cloud_frame_offset(&original.spec.camera, &base_t_lidar(&world));
    let topics: Vec<&str> = RELLIS_TOPICS
        .iter()
        .flat_map(|(f, t)| [*f, *t])
        .chain(["--depth-from-cloud", "/os1_cloud_node/points"])
        .collect();
    let given = rellis.join("given");
    let done = ingest(
        &bag,
        &given,
        &world,
        &[&topics[..], &[offset.as_str()][..]].concat(),
    );
    assert!(done.status.success(), "{}", text(&done));
    let from_tf = rellis.join("from-tf");
    let done = ingest(
        &bag,
        &from_tf,
        &world,
        &[&topics[..], &["--base-frame-offset", ""]].concat(),
    );
    assert!(done.status.success(), "{}", text(&done));
    says(
        &done,
        "mounted from the bag's frame tree: camera_color_optical_frame -> os1_lidar",
    );
    let (a, b) = (
        cotnav_data::Dataset::open(&given).unwrap(),
        cotnav_data::Dataset::open(&from_tf).unwrap(),
    );
    for (k, o) in b.keyframes.iter().zip(&a.keyframes) {
        assert_eq!(
            b.read_depth(k).unwrap(),
            a.read_depth(o).unwrap(),
            "keyframe {}",
            k.id
        );
    }
    // The same scans with float64 coordinates (some drivers' and SLAM maps'): the same depth
    // (the scans are float32 values, exact in either).
    let wide = rellis.join("float64.bag");
    dataset_to_bag(
        &world,
        &wide,
        &["--layout", "rellis", "--tf", "--float64-points"],
    );
    let from_wide = rellis.join("from-float64");
    let done = ingest(
        &wide,
        &from_wide,
        &world,
        &[&topics[..], &["--base-frame-offset", ""]].concat(),
    );
    assert!(done.status.success(), "{}", text(&done));
    let c = cotnav_data::Dataset::open(&from_wide).unwrap();
    for (k, o) in c.keyframes.iter().zip(&b.keyframes) {
        assert_eq!(
            c.read_depth(k).unwrap(),
            b.read_depth(o).unwrap(),
            "keyframe {}",
            k.id
        );
    }
}

/// Depth in another camera's frame than the colour CameraInfo's (a RealSense's unaligned
/// /camera/depth/image_rect_raw, as large as the colour images at some settings) is refused,
/// not taken pixel for pixel as registered; `--registered-depth` takes it all the same.
#[test]
fn depth_in_another_camera_s_frame_is_refused_unless_said_registered() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "17", &["--frames", "3"]).status.success());
    let bag = dir.path().join("unaligned.bag");
    dataset_to_bag(
        &world,
        &bag,
        &["--depth-frame", "/camera_depth_optical_frame"],
    );
    let out = dir.path().join("refused");
    let refused = ingest(&bag, &out, &world, &[]);
    assert!(!refused.status.success());
    says(&refused, "--depth /camera/depth/image_rect_raw: depth registered to the colour camera (frame `camera_color_optical_frame` of /camera/color/camera_info), found images in frame `camera_depth_optical_frame`");
    says(
        &refused,
        "pass --registered-depth if these are registered all the same",
    );
    assert!(!out.exists());
    let out = dir.path().join("taken");
    let done = ingest(&bag, &out, &world, &["--registered-depth"]);
    assert!(done.status.success(), "{}", text(&done));
    assert_same_recording(
        "--registered-depth",
        &cotnav_data::Dataset::open(&world).unwrap(),
        &cotnav_data::Dataset::open(&out).unwrap(),
    );
}

/// A driver that does not stamp its images (header.stamp 0 on every one): refused with the flag
/// that reads their record time instead, and with it the recording comes back whole.
#[test]
fn images_without_header_stamps_are_refused_or_stamped_by_record_time() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "18", &["--frames", "4"]).status.success());
    for format in ["ros1", "ros2-sqlite3"] {
        let bag = dir.path().join(format!("unstamped-{format}"));
        dataset_to_bag(&world, &bag, &["--unstamped-images", "--format", format]);
        let out = dir.path().join(format!("{format}-refused"));
        let refused = ingest(&bag, &out, &world, &[]);
        assert!(!refused.status.success());
        says(&refused, "--rgb /camera/color/image_raw: header stamps that tell its 4 messages apart, found every one 0 s (a driver that does not stamp them): pass --image-stamps record");
        assert!(!out.exists());
        let out = dir.path().join(format!("{format}-record"));
        let done = ingest(&bag, &out, &world, &["--image-stamps", "record"]);
        assert!(done.status.success(), "{format}: {}", text(&done));
        assert_same_recording(
            format,
            &cotnav_data::Dataset::open(&world).unwrap(),
            &cotnav_data::Dataset::open(&out).unwrap(),
        );
    }
}

/// compressed_depth_image_transport's other codings: RVL of millimetres is lossless; 32FC1
/// depth is quantised inverse depth (its defaults: v = a / d + b truncated, a = 10100, b = -1009,
/// 0 from 10 m on), so each depth comes back at or beyond the recorded one by less than one
/// quantisation step, d^2 / (a - d), plus the millimetre's rounding.
#[test]
fn rvl_and_inverse_depth_compressed_depth_ingest_within_their_quantisation() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "12", &["--frames", "6"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let topics = ["--depth", "/camera/depth/image_rect_raw/compressedDepth"];
    let read = |name: &str, args: &[&str]| {
        let bag = dir.path().join(name);
        dataset_to_bag(&world, &bag, args);
        let out = dir.path().join(format!("{name}-dataset"));
        let done = ingest(&bag, &out, &world, &topics);
        assert!(done.status.success(), "{name}: {}", text(&done));
        cotnav_data::Dataset::open(&out).unwrap()
    };
    let back = read("rvl.bag", &["--compressed-depth", "rvl"]);
    assert_same_recording("compressedDepth rvl", &original, &back);
    let a = 100.0 * 101.0;
    for (name, args) in [
        (
            "inverse-png.bag",
            &["--depth-encoding", "32FC1", "--compressed-depth"][..],
        ),
        (
            "inverse-rvl",
            &[
                "--format",
                "ros2-sqlite3",
                "--depth-encoding",
                "32FC1",
                "--compressed-depth",
                "rvl",
            ],
        ),
    ] {
        let back = read(name, args);
        assert_eq!(back.keyframes.len(), original.keyframes.len(), "{name}");
        let (mut returns, mut worst) = (0, 0.0f64);
        for (k, o) in back.keyframes.iter().zip(&original.keyframes) {
            let (b, o) = (back.read_depth(k).unwrap(), original.read_depth(o).unwrap());
            for (&b, &o) in b.as_raw().iter().zip(o.as_raw()) {
                let d = o as f64 / 1000.0;
                if o == 0 || d >= 10.0 {
                    assert_eq!(b, 0, "{name}: no return at {d} m");
                    continue;
                }
                let step_mm = d * d / (a - d) * 1000.0;
                let error = b as f64 - o as f64;
                // Beyond the camera's 10 m once quantised: no return.
                if b == 0 {
                    assert!(d + step_mm / 1000.0 > 9.9995, "{name}: {d} m read as none");
                    continue;
                }
                assert!(
                    (-1.0..=step_mm + 1.0).contains(&error),
                    "{name}: {o} mm read as {b} mm (step {step_mm:.2} mm)"
                );
                returns += 1;
                worst = worst.max(error / step_mm.max(1.0));
            }
        }
        assert!(returns > 1000, "{name}: {returns} depths compared");
        assert!(worst > 0.0, "{name}: quantisation must show");
    }
}

#[test]
fn power_from_plain_voltage_and_current_topics_of_two_drives_adds_up() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "10", &["--frames", "6"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    for format in ["ros1", "ros2-sqlite3"] {
        let bag = dir.path().join(format);
        dataset_to_bag(
            &world,
            &bag,
            &["--format", format, "--plain-power", "2", "--negate-current"],
        );
        let drives = [
            "--battery",
            "",
            "--voltage",
            "/drive0/battery_voltage",
            "--current",
            "/drive0/battery_current",
            "--voltage",
            "/drive1/battery_voltage",
            "--current",
            "/drive1/battery_current",
            "--current-sign",
            "-1",
        ];
        let out = dir.path().join(format!("{format}-dataset"));
        let done = ingest(&bag, &out, &world, &drives);
        assert!(done.status.success(), "{format}: {}", text(&done));
        let power = cotnav_data::Dataset::open(&out).unwrap().power;
        assert_eq!(power.len(), original.power.len());
        for (p, o) in power.iter().zip(&original.power) {
            assert!((p.timestamp - o.timestamp).abs() < 1e-6, "{format}");
            assert!((p.voltage_v - o.voltage_v).abs() < 1e-9, "{format}");
            assert!(
                (p.current_a - o.current_a).abs() < 1e-9,
                "{format}: {} A vs {} A",
                p.current_a,
                o.current_a
            );
        }
        // Without the sign the drives' discharge reads as charging: refused with the flag
        // that fixes it, nothing written.
        let unsigned = dir.path().join(format!("{format}-unsigned"));
        let refused = ingest(&bag, &unsigned, &world, &drives[..10]);
        assert!(!refused.status.success());
        says(
            &refused,
            "are negative (with --current-sign 1): pass --current-sign -1",
        );
        assert!(!unsigned.exists());
    }
    let bag = dir.path().join("ros1");
    let out = dir.path().join("refused");
    let lonely = ingest(
        &bag,
        &out,
        &world,
        &[
            "--battery",
            "",
            "--voltage",
            "/drive0/battery_voltage",
            "--current",
            "/drive0/battery_current",
            "--current",
            "/drive1/battery_current",
        ],
    );
    assert!(!lonely.status.success());
    says(&lonely, "1 --voltage and 2 --current topics");
    let no_voltage = ingest(
        &bag,
        &out,
        &world,
        &["--battery", "", "--current", "/drive0/battery_current"],
    );
    assert!(!no_voltage.status.success());
    says(
        &no_voltage,
        "0 --voltage and 1 --current topics; expected one --current beside each --voltage",
    );
    let wrong = ingest(
        &bag,
        &out,
        &world,
        &[
            "--battery",
            "",
            "--voltage",
            "/odom",
            "--current",
            "/drive0/battery_current",
        ],
    );
    says(
        &wrong,
        "--voltage /odom: the topic is a nav_msgs/Odometry; --voltage expects a std_msgs/Float64 or std_msgs/Float32 topic",
    );
    assert!(!out.exists());
}

/// `--cloud-frame-offset=x,y,z,qx,qy,qz,qw` of a LiDAR at `base_t_lidar` beside `camera`:
/// camera_T_lidar = (base_T_camera)⁻¹ · base_T_lidar.
fn cloud_frame_offset(camera: &cotnav_data::Camera, base_t_lidar: &cotnav_data::Pose) -> String {
    let t = camera
        .base_t_camera
        .pose()
        .inverse()
        .compose(base_t_lidar)
        .to_tum();
    format!(
        "--cloud-frame-offset={},{},{},{},{},{},{}",
        t.tx, t.ty, t.tz, t.qx, t.qy, t.qz, t.qw
    )
}

/// base_T_lidar as the synthetic world's `lidar/lidar.toml` gives it.
fn base_t_lidar(world: &Path) -> cotnav_data::Pose {
    let text = std::fs::read_to_string(world.join("lidar/lidar.toml")).unwrap();
    let toml: toml::Value = toml::from_str(&text).unwrap();
    let mount = &toml["lidar"]["base_T_lidar"];
    let numbers = |key: &str| -> Vec<f64> {
        mount[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let (t, q) = (numbers("translation"), numbers("quaternion_xyzw"));
    cotnav_data::pose::TumPose {
        tx: t[0],
        ty: t[1],
        tz: t[2],
        qx: q[0],
        qy: q[1],
        qz: q[2],
        qw: q[3],
    }
    .to_pose()
}

/// The median of `values` (not empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// The SL labels' path median |error| against gt/ from a `stats.json`.
fn path_median_error(dataset: &Path, set: &str) -> f64 {
    let stats = cotnav_labels::stats::LabelStats::read(
        &dataset.join("labels").join(set).join("stats.json"),
    )
    .unwrap();
    stats
        .ground_truth
        .and_then(|g| g.path_median_abs_error)
        .unwrap()
}

/// The ingest flags of `dataset_to_bag.py --layout rellis`'s topics (RELLIS-3D's full-stack
/// bags): the Basler camera, the filtered odometry, both drives' power, no depth image.
const RELLIS_TOPICS: [(&str, &str); 9] = [
    ("--rgb", "/pylon_camera_node/image_raw"),
    ("--camera-info", "/pylon_camera_node/camera_info"),
    ("--odom", "/odometry/filtered"),
    ("--depth", ""),
    ("--battery", ""),
    ("--voltage", "/left_drive/status/battery_voltage"),
    ("--current", "/left_drive/status/battery_current"),
    ("--voltage", "/right_drive/status/battery_voltage"),
    ("--current", "/right_drive/status/battery_current"),
];

/// A synthetic world of `frames` keyframes with a LiDAR under `dir`, written as a bag in
/// RELLIS-3D's layout (`extra`: more flags of the script); returns the world and the bag.
fn rellis_world(
    dir: &Path,
    frames: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf) {
    let world = dir.join("world");
    let made = synth(&world, "2", &["--frames", frames, "--lidar"]);
    assert!(made.status.success(), "{}", text(&made));
    let bag = dir.join("rellis.bag");
    dataset_to_bag(&world, &bag, &[&["--layout", "rellis"][..], extra].concat());
    (world, bag)
}

#[test]
fn a_rellis_layout_bag_with_lidar_depth_ingests_labels_trains_and_maps() {
    let dir = tempfile::tempdir().unwrap();
    let (world, bag) = rellis_world(dir.path(), "12", &["--odom-twist"]);
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let offset = cloud_frame_offset(&original.spec.camera, &base_t_lidar(&world));
    let back = dir.path().join("back");
    let flags: Vec<&str> = RELLIS_TOPICS
        .iter()
        .flat_map(|(f, t)| [*f, *t])
        .chain(["--depth-from-cloud", "/os1_cloud_node/points", &offset])
        .collect();
    let output = ingest(&bag, &back, &world, &flags);
    assert!(output.status.success(), "{}", text(&output));
    says(&output, "read 117 entries of /os1_cloud_node/points");
    let ingested = cotnav_data::Dataset::open(&back).unwrap();
    assert_eq!(ingested.spec.depth, cotnav_data::spec::DepthInfo::lidar());
    // The same layout as a ROS2 MCAP bag (CDR PointCloud2): the same depth images.
    let mcap = dir.path().join("rellis-mcap");
    dataset_to_bag(
        &world,
        &mcap,
        &[
            "--layout",
            "rellis",
            "--odom-twist",
            "--format",
            "ros2-mcap",
        ],
    );
    let back2 = dir.path().join("back-mcap");
    let output = ingest(&mcap, &back2, &world, &flags);
    assert!(output.status.success(), "{}", text(&output));
    let from_mcap = cotnav_data::Dataset::open(&back2).unwrap();
    for (a, b) in ingested.keyframes.iter().zip(&from_mcap.keyframes) {
        assert!(
            ingested.read_depth(a).unwrap() == from_mcap.read_depth(b).unwrap(),
            "keyframe {}: MCAP depth differs from ROS1's",
            a.id
        );
    }
    std::fs::remove_dir_all(&mcap).unwrap();
    let spec_text = std::fs::read_to_string(back.join("dataset.toml")).unwrap();
    assert!(
        spec_text.contains("[depth]\nsource = \"lidar\"\nsparse = true"),
        "{spec_text}"
    );
    assert_eq!(ingested.keyframes.len(), original.keyframes.len());
    // The two drives' powers add up to the battery's.
    for (a, b) in ingested.power.iter().zip(&original.power) {
        let (pa, pb) = (a.voltage_v * a.current_a, b.voltage_v * b.current_a);
        assert!(
            (pa - pb).abs() <= 1e-6 * pb.abs().max(1.0),
            "{pa} W vs {pb} W"
        );
    }
    // The projected depth against the world's noise-free depth, where both exist at <= 10 m.
    let mut config =
        cotnav_synth::SynthConfig::preset_with(cotnav_synth::Preset::Tiny, 2, Some(12));
    config.lidar = Some(Default::default());
    let plan = cotnav_synth::SynthPlan::new(&config, None).unwrap();
    let camera = &ingested.spec.camera;
    let (mut errors, mut filled) = (Vec::new(), 0usize);
    for k in &ingested.keyframes {
        let truth = plan.true_depth(&k.world_t_camera);
        let depth = ingested.read_depth(k).unwrap();
        for (raw, &z) in depth.as_raw().iter().zip(&truth) {
            let Some(measured) = camera.depth_m(*raw) else {
                continue;
            };
            filled += 1;
            if z > 0.0 && z <= 10.0 {
                errors.push((measured - z as f64).abs());
            }
        }
    }
    let pixels = ingested.keyframes.len() * (camera.width * camera.height) as usize;
    let share = filled as f64 / pixels as f64;
    assert!(
        (0.05..0.8).contains(&share),
        "{:.1} % of the pixels have LiDAR depth: sparse, not empty",
        100.0 * share
    );
    assert!(errors.len() > 2000, "{} pixels compared", errors.len());
    let depth_error = median(errors);
    assert!(depth_error <= 0.02, "median |depth error| {depth_error} m");
    // SL labels on the LiDAR depth agree with gt as on the dense depth.
    let gt = back.join("gt");
    std::fs::create_dir_all(&gt).unwrap();
    for k in &ingested.keyframes {
        let name = format!("{}.png", k.file_stem());
        std::fs::copy(world.join("gt").join(&name), gt.join(&name)).unwrap();
    }
    for dataset in [&world, &back] {
        let labelled = cotnav(&["label", dataset.to_str().unwrap(), "--set", "sl"]);
        assert!(labelled.status.success(), "{}", text(&labelled));
    }
    let (dense, sparse) = (
        path_median_error(&world, "sl"),
        path_median_error(&back, "sl"),
    );
    assert!(sparse <= 0.10, "SL on LiDAR depth: median error {sparse}");
    assert!(dense <= 0.10, "SL on dense depth: median error {dense}");
    eprintln!("depth median |error| {depth_error:.4} m on {share:.3} of the pixels; SL path median error {sparse:.3} (dense {dense:.3})");
    // The README's demo recipe trains on it (a few steps here), and the run maps.
    let labelled = cotnav(&[
        "label",
        back.to_str().unwrap(),
        "--set",
        "sl-sam",
        "--masks",
        "builtin",
    ]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    let demo = repo().join("configs/demo.toml");
    let runs = dir.path().join("runs");
    let trained = train_bin(&[
        "--config",
        demo.to_str().unwrap(),
        "--set",
        &format!("data.dataset=\"{}\"", back.display()),
        "--set",
        &format!("output_dir=\"{}\"", runs.display()),
        "--set",
        "optim.steps=4",
        "--set",
        "height=64",
        "--set",
        "width=96",
    ]);
    assert!(trained.status.success(), "{}", text(&trained));
    says(&trained, "4 steps");
    let map = dir.path().join("map");
    let mapped = cotnav(&[
        "map",
        back.to_str().unwrap(),
        "--run",
        runs.join("demo").to_str().unwrap(),
        "--out",
        map.to_str().unwrap(),
    ]);
    assert!(mapped.status.success(), "{}", text(&mapped));
    let (_, cells) = map_truth_mae(&map, &world.join("world"));
    assert!(cells > 500, "{cells} mapped cells");
}

#[test]
fn lidar_depth_with_an_offset_that_leaves_no_point_in_view_or_a_wrong_topic_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (world, bag) = rellis_world(dir.path(), "3", &[]);
    let run = |cloud: &str, offset: &str| {
        let back = dir.path().join("back");
        let mut flags: Vec<&str> = RELLIS_TOPICS.iter().flat_map(|(f, t)| [*f, *t]).collect();
        flags.extend(["--depth-from-cloud", cloud, offset]);
        let output = ingest(&bag, &back, &world, &flags);
        assert!(!output.status.success());
        assert!(!back.exists(), "nothing written");
        output
    };
    // The LiDAR placed 1 km behind the camera: every point is behind it.
    let behind = run(
        "/os1_cloud_node/points",
        "--cloud-frame-offset=0,0,-1000,0,0,0,1",
    );
    says(
        &behind,
        "rellis.bag: --depth-from-cloud /os1_cloud_node/points",
    );
    says(&behind, "none fell inside the image");
    says(&behind, "check --cloud-frame-offset");
    let wrong = run("/odometry/filtered", "--cloud-frame-offset=0,0,0,0,0,0,1");
    says(
        &wrong,
        "--depth-from-cloud /odometry/filtered: the topic is a nav_msgs/Odometry; --depth-from-cloud expects a sensor_msgs/PointCloud2 topic",
    );
}

#[test]
fn power_from_fields_of_a_husky_status_message_in_every_storage() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    assert!(synth(&world, "10", &["--frames", "6"]).status.success());
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let drivers = [
        "--battery",
        "",
        "--voltage",
        "/status:left_driver_voltage",
        "--current",
        "/status:left_driver_current",
        "--voltage",
        "/status:right_driver_voltage",
        "--current",
        "/status:right_driver_current",
    ];
    for format in ["ros1", "ros2-sqlite3", "ros2-mcap"] {
        let bag = dir.path().join(format);
        dataset_to_bag(&world, &bag, &["--format", format, "--husky-status"]);
        let out = dir.path().join(format!("{format}-dataset"));
        let done = ingest(&bag, &out, &world, &drivers);
        assert!(done.status.success(), "{format}: {}", text(&done));
        let power = cotnav_data::Dataset::open(&out).unwrap().power;
        assert_eq!(power.len(), original.power.len());
        // The header stamps time the samples (the script records each 50 ms later).
        for (p, o) in power.iter().zip(&original.power) {
            assert!((p.timestamp - o.timestamp).abs() < 1e-6, "{format}");
            assert!((p.voltage_v - o.voltage_v).abs() < 1e-9, "{format}");
            assert!((p.current_a - o.current_a).abs() < 1e-9, "{format}");
        }
    }
    // A field the message does not have, and one that is no number: refused naming the flag,
    // the message type and its fields; nothing written.
    let bag = dir.path().join("ros1");
    let out = dir.path().join("refused");
    let missing = ingest(
        &bag,
        &out,
        &world,
        &[
            &drivers[..8],
            &["--current", "/status:right_driver.current"],
        ]
        .concat(),
    );
    assert!(!missing.status.success());
    says(
        &missing,
        "--current /status:right_driver.current: a field `right_driver` in husky_msgs/HuskyStatus; it has header, uptime,",
    );
    let header = ingest(
        &bag,
        &out,
        &world,
        &[&drivers[..8], &["--current", "/status:header"]].concat(),
    );
    says(
        &header,
        "`header` of husky_msgs/HuskyStatus to be a number; it is a std_msgs/Header",
    );
    assert!(!out.exists());
}

#[test]
fn the_mode_of_each_battery_sample_comes_back_from_a_mode_topic_or_a_csv_column() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("world");
    let made = synth(
        &world,
        "12",
        &[
            "--frames",
            "8",
            "--modes",
            "drive,crawl",
            "--mode-leg-m",
            "2",
        ],
    );
    assert!(made.status.success(), "{}", text(&made));
    let original = cotnav_data::Dataset::open(&world).unwrap();
    let modes_of = |d: &cotnav_data::Dataset| -> Vec<String> {
        d.power
            .iter()
            .map(|p| p.mode.as_ref().map_or("-".into(), |m| m.to_string()))
            .collect()
    };
    let truth = modes_of(&original);
    assert!(truth.iter().any(|m| m == "crawl") && truth.iter().any(|m| m == "drive"));
    let names = [
        "--mode-topic",
        "/locomotion_mode",
        "--mode-names",
        "drive,crawl",
    ];
    for (format, message) in [("ros1", "string"), ("ros2-sqlite3", "uint8")] {
        let bag = dir.path().join(format!("{format}-{message}"));
        dataset_to_bag(&world, &bag, &["--format", format, "--mode-topic", message]);
        let out = dir.path().join(format!("{format}-{message}-dataset"));
        let done = ingest(&bag, &out, &world, &names);
        assert!(done.status.success(), "{format} {message}: {}", text(&done));
        let back = cotnav_data::Dataset::open(&out).unwrap();
        assert_eq!(back.spec.mode_names(), original.spec.mode_names());
        assert_eq!(modes_of(&back), truth, "{format} {message}");
    }
    // A name the robot does not have is refused, naming the topic and the modes.
    let bag = dir.path().join("ros1-string");
    let out = dir.path().join("unknown");
    let refused = ingest(
        &bag,
        &out,
        &world,
        &[
            "--mode-topic",
            "/locomotion_mode",
            "--mode-names",
            "drive,swim",
        ],
    );
    assert!(!refused.status.success());
    says(&refused, "--mode-topic /locomotion_mode");
    says(&refused, "is no mode of --mode-names (drive, swim)");
    assert!(!out.exists());
    // A TUM folder's power CSV keeps its mode column; its modes must be named.
    let tum = dir.path().join("tum");
    tum_folder(&world, &tum, None);
    let tum_ingest = |out: &Path, extra: &[&str]| ingest_tum_folder(&tum, &tum, &world, out, extra);
    let unnamed = tum_ingest(&dir.path().join("tum-unnamed"), &[]);
    assert!(!unnamed.status.success());
    says(
        &unnamed,
        "column mode: `crawl` is not one of the modes (drive)",
    );
    let back = dir.path().join("tum-back");
    let done = tum_ingest(&back, &["--mode-names", "drive,crawl"]);
    assert!(done.status.success(), "{}", text(&done));
    let back = cotnav_data::Dataset::open(&back).unwrap();
    assert_eq!(back.spec.mode_names(), original.spec.mode_names());
    assert_eq!(modes_of(&back), truth);
}
