//! End-to-end: `cotnav map` and `cotnav plan` on a synthetic world.

use crate::common::*;

/// A tiny world of `seed` under `dir` and its map from `gt/`: (world, map folder).
fn gt_map(dir: &std::path::Path, seed: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let (world, maps, _) = gt_map_with(dir, seed, &[]);
    (world, maps)
}

/// [`gt_map`] of a world made with the `extra` synth flags, and what `cotnav map` printed.
fn gt_map_with(
    dir: &std::path::Path,
    seed: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf, String) {
    let world = dir.join("world");
    let made = synth(&world, seed, extra);
    assert!(made.status.success(), "{}", text(&made));
    let maps = dir.join("map");
    let made = cotnav(&[
        "map",
        world.to_str().unwrap(),
        "--gt",
        "--out",
        maps.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", text(&made));
    (world, maps, text(&made))
}

#[test]
fn map_and_plan_a_synthetic_world_and_refuse_bad_ends() {
    let dir = tempfile::tempdir().unwrap();
    let (world, maps) = gt_map(dir.path(), "2");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("map.json")).unwrap()).unwrap();
    let mae = info["truth"]["mae"].as_f64().unwrap();
    assert!(mae <= 0.05, "MAE against the true raster {mae}");
    let (numpy_mae, compared) = map_truth_mae(&maps, &world.join("world"));
    assert!(
        (mae - numpy_mae).abs() < 1e-6,
        "{mae} vs numpy's {numpy_mae}"
    );
    assert_eq!(info["truth"]["compared_cells"], compared);
    let (rows, cols) = (
        info["rows"].as_u64().unwrap(),
        info["cols"].as_u64().unwrap(),
    );
    let observed = info["observed_cells"].as_u64().unwrap();
    // numpy reads the 2 x rows x cols map: NaN COT exactly where the distance is infinite.
    let check = std::process::Command::new(python())
        .args([
            "-c",
            "import sys, numpy as np; m = np.load(sys.argv[1]); assert m.dtype == np.float32; print(m.shape[0], m.shape[1], m.shape[2], int(np.isfinite(m[0]).sum()), int((np.isnan(m[0]) == np.isinf(m[1])).all()))",
            maps.join("cot.npy").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(check.status.success(), "{}", text(&check));
    assert_eq!(
        String::from_utf8_lossy(&check.stdout).trim(),
        format!("2 {rows} {cols} {observed} 1")
    );
    // One block of pixels per cell, and the colour bar with its legend beside the map.
    let picture = image::open(maps.join("cot.png")).unwrap();
    assert!(
        picture.height() as u64 >= rows && picture.width() as u64 > cols + 60,
        "{:?} for {cols} x {rows} cells",
        (picture.width(), picture.height())
    );
    // Start and goal at the camera positions of the keyframes a quarter and three quarters in.
    let dataset = cotnav_data::Dataset::open(&world).unwrap();
    let at = |f: f64| {
        let k = &dataset.keyframes[(f * dataset.keyframes.len() as f64) as usize];
        let t = k.world_t_camera.translation();
        format!("{:.3},{:.3}", t.x, t.y)
    };
    let (start, goal) = (at(0.25), at(0.75));
    let planned = cotnav(&[
        "plan",
        maps.to_str().unwrap(),
        "--start",
        &start,
        "--goal",
        &goal,
        "--unknown-cost",
        "1.5",
        "--truth",
        world.join("world").to_str().unwrap(),
    ]);
    assert!(planned.status.success(), "{}", text(&planned));
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("plan.json")).unwrap()).unwrap();
    let figure = |path: &str, key: &str| plan[path][key].as_f64().unwrap();
    assert!(
        figure("energy_optimal", "energy_over_mg_m")
            <= figure("shortest", "energy_over_mg_m") + 1e-9
    );
    assert!(figure("shortest", "length_m") <= figure("energy_optimal", "length_m") + 1e-9);
    // Both paths run from the start's cell to the goal's: each end within half a cell
    // diagonal (0.1 m cells) of the point asked for.
    let xy = |p: &str| -> Vec<f64> { p.split(',').map(|v| v.parse().unwrap()).collect() };
    for path in ["energy_optimal", "shortest"] {
        let points = plan[path]["points_m"].as_array().unwrap();
        assert_eq!(points.len() as u64, plan[path]["cells"].as_u64().unwrap());
        for (end, asked) in [
            (&points[0], xy(&start)),
            (points.last().unwrap(), xy(&goal)),
        ] {
            let d =
                (end[0].as_f64().unwrap() - asked[0]).hypot(end[1].as_f64().unwrap() - asked[1]);
            assert!(d <= 0.0708, "{path}: an end {d} m from {asked:?}");
        }
    }
    assert!(
        plan["true_energy_over_mg_m"]["energy_optimal"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // plan.png marks the start (green) and the goal (white) with ringed discs.
    let plan_png = image::open(maps.join("plan.png")).unwrap().into_rgb8();
    for colour in [[40, 200, 60], [250, 250, 250], [230, 30, 30]] {
        assert!(
            plan_png.pixels().filter(|p| p.0 == colour).count() > 20,
            "{colour:?} missing from plan.png"
        );
    }
    let plan_from = |start: &str| {
        cotnav(&[
            "plan",
            maps.to_str().unwrap(),
            "--start",
            start,
            "--goal",
            &goal,
        ])
    };
    let outside = plan_from("1e4,0");
    assert!(!outside.status.success());
    says(&outside, "start (10000.00, 0.00) is outside the map");
    // --labels: a map of the SL-SAM labels, whose obstacles were given COT 3.0, holds cells of
    // 3.0 where the map of gt/ tops out at 2.0, and plans with 3.0 as its blocking COT.
    let params = dir.path().join("params.toml");
    std::fs::write(&params, "non_traversable_cot = 3.0\n").unwrap();
    let w = world.to_str().unwrap();
    let labelled = cotnav(&[
        "label",
        w,
        "--set",
        "sl-sam",
        "--masks",
        "builtin",
        "--params",
        params.to_str().unwrap(),
    ]);
    assert!(labelled.status.success(), "{}", text(&labelled));
    let from_labels = dir.path().join("labels-map");
    let l = from_labels.to_str().unwrap();
    let made = cotnav(&["map", w, "--labels", "sl-sam", "--out", l]);
    assert!(made.status.success(), "{}", text(&made));
    says(&made, "from labels/sl-sam");
    let tops = std::process::Command::new(python())
        .args([
            "-c",
            "import sys, numpy as np; print(*(float(np.nanmax(np.load(p)[0])) for p in sys.argv[1:]))",
            maps.join("cot.npy").to_str().unwrap(),
            from_labels.join("cot.npy").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(tops.status.success(), "{}", text(&tops));
    assert_eq!(String::from_utf8_lossy(&tops.stdout).trim(), "2.0 3.0");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(from_labels.join("map.json")).unwrap()).unwrap();
    assert_eq!(info["source"], "labels/sl-sam");
    assert_eq!(info["non_traversable_cot"], 3.0);
    let garbled = plan_from("abc");
    says(&garbled, "`abc`: expected x,y in metres");
    let missing = cotnav(&[
        "plan",
        dir.path().to_str().unwrap(),
        "--start",
        &start,
        "--goal",
        &goal,
    ]);
    assert!(text(&missing).contains("map.json"), "{}", text(&missing));
}

#[test]
fn plan_from_where_the_robot_stood_and_refuse_bad_costs_by_flag() {
    let dir = tempfile::tempdir().unwrap();
    let (world, maps) = gt_map(dir.path(), "5");
    // The first and last base positions of the drive: the robot stood there, so both are known
    // cells although no camera saw the ground under the robot at the start.
    let xy = base_positions(&world);
    let (start, goal) = (xy[0].as_str(), xy[xy.len() - 1].as_str());
    let m = maps.to_str().unwrap();
    let planned = cotnav(&["plan", m, "--start", start, "--goal", goal]);
    assert!(planned.status.success(), "{}", text(&planned));
    says(&planned, "energy-optimal: ");

    // In the map's corner, far from anything observed, the message says where the passable
    // cells are.
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("map.json")).unwrap()).unwrap();
    let origin = &info["origin_m"];
    let aside = format!(
        "{},{}",
        origin[0].as_f64().unwrap() + 0.05,
        origin[1].as_f64().unwrap() + 0.05
    );
    let blocked = cotnav(&["plan", m, "--start", &aside, "--goal", goal]);
    assert!(!blocked.status.success());
    says(&blocked, "passable cells span x ");
    for bad in ["0", "-1", "nan"] {
        let refused = cotnav(&[
            "plan",
            m,
            "--start",
            start,
            "--goal",
            goal,
            "--unknown-cost",
            bad,
        ]);
        assert!(!refused.status.success(), "{}", text(&refused));
        says(&refused, "--unknown-cost");
        says(&refused, "expected a COT above 0");
    }
    // --max-cot: at the energy-optimal path's highest COT, both paths keep below it (or the
    // goal is out of reach); far below every COT, no cell is passable, said by name.
    let highest = |m: &std::path::Path| -> Vec<f64> {
        let check = std::process::Command::new(python())
            .args([
                "-c",
                "import sys, json, numpy as np; m = np.load(sys.argv[1] + '/cot.npy')[0]; i = json.load(open(sys.argv[1] + '/map.json')); p = json.load(open(sys.argv[1] + '/plan.json')); o, r = i['origin_m'], i['resolution_m']\nfor k in ['energy_optimal', 'shortest']: print(max(float(m[int((y - o[1]) // r), int((x - o[0]) // r)]) for x, y in p[k]['points_m']))",
                m.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(check.status.success(), "{}", text(&check));
        String::from_utf8_lossy(&check.stdout)
            .lines()
            .map(|l| l.parse().unwrap())
            .collect()
    };
    let unbounded = highest(&maps);
    let limit = format!("{}", unbounded[0]);
    let capped = cotnav(&[
        "plan",
        m,
        "--start",
        start,
        "--goal",
        goal,
        "--max-cot",
        &limit,
    ]);
    if capped.status.success() {
        let below = highest(&maps);
        assert!(
            below.iter().all(|&c| c < unbounded[0]),
            "{below:?} with --max-cot {limit}"
        );
    } else {
        says(&capped, "the goal cannot be reached from the start");
    }
    let low = cotnav(&[
        "plan",
        m,
        "--start",
        start,
        "--goal",
        goal,
        "--max-cot",
        "0.01",
    ]);
    assert!(!low.status.success());
    says(
        &low,
        "not below --max-cot 0.01); the map has no passable cell",
    );
    let nomap = cotnav(&[
        "plan",
        world.to_str().unwrap(),
        "--start",
        start,
        "--goal",
        goal,
    ]);
    assert!(!nomap.status.success());
    says(&nomap, "make the map first with `cotnav map");
}

/// A map of two modes (0.1 m cells): a 10 m x 10 m tall-grass field inside a low curb and a
/// road ring, roads leading to it from the start on the left and on to the goal on the right.
/// Drive: road 0.55, grass 1.6, the curb blocked; crawl: road 0.9, grass 0.7, curb 1.0.
fn field_map(dir: &std::path::Path) -> std::path::PathBuf {
    use cotnav_map::cot_map::CotMap;
    let (cols, rows) = (180, 120);
    let (mut drive, mut crawl) = (vec![f32::NAN; cols * rows], vec![f32::NAN; cols * rows]);
    for r in 0..rows {
        for c in 0..cols {
            let field = (40..140).contains(&c) && (10..110).contains(&r);
            let curb = (39..=140).contains(&c) && (9..=110).contains(&r);
            let road = (29..=150).contains(&c) || (55..65).contains(&r);
            (drive[r * cols + c], crawl[r * cols + c]) = if field {
                (1.6, 0.7)
            } else if curb {
                (2.0, 1.0)
            } else if road {
                (0.55, 0.9)
            } else {
                (f32::NAN, f32::NAN)
            };
        }
    }
    let layer =
        |cot: Vec<f32>| CotMap::from_layers(0.1, (0, 0), cols, rows, cot, vec![1.0; cols * rows]);
    let out = dir.join("modes-map");
    let modes = cotnav_data::mode::parse_modes("drive,crawl").unwrap();
    cotnav_map::map_files::write_modes(
        &out,
        cotnav_data::atomic::Existing::Refuse,
        &[&layer(drive), &layer(crawl)],
        &modes,
        None,
        "test",
        0,
        2.0,
        None,
    )
    .unwrap();
    out
}

#[test]
fn plan_over_two_modes_crawls_the_field_drives_the_road_and_refuses_bad_modes() {
    let dir = tempfile::tempdir().unwrap();
    let map = field_map(dir.path());
    let plan = |extra: &[&str]| {
        let mut args = vec![
            "plan",
            map.to_str().unwrap(),
            "--start=1.05,6.05",
            "--goal=16.95,6.05",
        ];
        args.extend_from_slice(extra);
        cotnav(&args)
    };
    let planned = plan(&["--modes", "drive,crawl", "--switch-cost", "0.3"]);
    assert!(planned.status.success(), "{}", text(&planned));
    says(&planned, "(2 switches, 0.60 m of it)");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(map.join("plan.json")).unwrap()).unwrap();
    let both = report["multimodal"]["energy_over_mg_m"].as_f64().unwrap();
    let drive = report["single_mode"]["drive"]["energy_over_mg_m"]
        .as_f64()
        .unwrap();
    let crawl = report["single_mode"]["crawl"]["energy_over_mg_m"]
        .as_f64()
        .unwrap();
    assert!(
        both <= 0.85 * drive && both <= crawl,
        "{both} vs drive {drive}, crawl {crawl}"
    );
    let segments = report["multimodal"]["segments"].as_array().unwrap();
    let modes: Vec<&str> = segments
        .iter()
        .map(|s| s["mode"].as_str().unwrap())
        .collect();
    assert_eq!(modes, ["drive", "crawl", "drive"]);
    // The segments' energies and the switches add up to the plan's.
    let parts: f64 = segments
        .iter()
        .map(|s| s["energy_over_mg_m"].as_f64().unwrap())
        .sum();
    assert!((parts + 0.6 - both).abs() < 1e-9, "{parts} + 0.6 vs {both}");
    // Switches on the road beside the curb, x = 3.85 m and 14.15 m (cells 38 and 141).
    let at: Vec<f64> = report["multimodal"]["switches"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["at_m"][0].as_f64().unwrap())
        .collect();
    assert_eq!(at.len(), 2);
    assert!(
        (at[0] - 3.85).abs() < 1e-9 && (at[1] - 14.15).abs() < 1e-9,
        "{at:?}"
    );
    // plan.png shows both modes' colours (PIL reads it).
    let colours = std::process::Command::new(python())
        .args([
            "-c",
            "import sys\nfrom PIL import Image\nc = set(Image.open(sys.argv[1]).convert('RGB').getdata())\nprint(int((230, 30, 30) in c), int((40, 120, 255) in c), int((255, 255, 0) in c))",
            map.join("plan.png").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&colours.stdout).trim(),
        "1 1 1",
        "{}",
        text(&colours)
    );
    // One mode plans on its layer as a single-mode map does.
    let alone = plan(&["--modes", "crawl"]);
    assert!(alone.status.success(), "{}", text(&alone));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(map.join("plan.json")).unwrap()).unwrap();
    let energy = report["energy_optimal"]["energy_over_mg_m"]
        .as_f64()
        .unwrap();
    assert!((energy - crawl).abs() < 1e-9);
    // Bad requests are refused by name, the plan files untouched.
    let before = files(&map);
    for (extra, says_what) in [
        (
            &["--modes", "drive,fly", "--switch-cost", "1"][..],
            "no mode `fly`; the map has drive, crawl",
        ),
        (&["--modes", "drive,crawl"][..], "needs --switch-cost E"),
        (
            &["--modes", "drive,crawl", "--switch-cost", "-1"][..],
            "--switch-cost: switch energy -1",
        ),
        (
            &[
                "--modes",
                "drive,crawl",
                "--switch-cost",
                "1",
                "--start-mode",
                "fly",
            ][..],
            "--start-mode fly is not one of --modes",
        ),
        (
            &["--modes", "drive,Crawl"][..],
            "mode `Crawl`: expected a name of lowercase letters",
        ),
    ] {
        let refused = plan(extra);
        assert!(!refused.status.success(), "{extra:?}");
        says(&refused, says_what);
    }
    assert_eq!(files(&map), before);
}

#[test]
fn a_world_of_two_modes_maps_a_layer_per_mode_and_plans_on_their_true_rasters() {
    let dir = tempfile::tempdir().unwrap();
    let (world, maps, mapped) = gt_map_with(
        dir.path(),
        "3",
        &["--modes", "drive,crawl", "--mode-leg-m", "4"],
    );
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("map.json")).unwrap()).unwrap();
    assert_eq!(info["modes"], serde_json::json!(["drive", "crawl"]));
    assert_eq!(info["switch_energy_m"], 2.0);
    // Each layer against its own mode's raster (numpy), and not against the other's.
    let rasters = world.join("world");
    let (drive, _) = layer_truth_mae(&maps, "cot.npy", &rasters, "cot_drive.npy");
    let (crawl, cells) = layer_truth_mae(&maps, "cot_crawl.npy", &rasters, "cot_crawl.npy");
    let (crossed, _) = layer_truth_mae(&maps, "cot_crawl.npy", &rasters, "cot_drive.npy");
    assert!(
        drive < 0.05 && crawl < 0.05 && cells > 1000,
        "{drive} {crawl} {cells}"
    );
    assert!(
        crossed > 3.0 * crawl,
        "crawl layer vs drive raster {crossed}, vs its own {crawl}"
    );
    let line = format!("mode crawl: against world/cot_crawl.npy: MAE {crawl:.4}");
    assert!(mapped.contains(&line), "{mapped}");
    // The switch cost comes from the dataset through map.json; every path is priced on the
    // true rasters, and planning on a map this close to them finds the true best within 3 %.
    let positions = base_positions(&world);
    let (start, goal) = (
        &positions[positions.len() / 4],
        &positions[positions.len() * 3 / 4],
    );
    let planned = cotnav(&[
        "plan",
        maps.to_str().unwrap(),
        &format!("--start={start}"),
        &format!("--goal={goal}"),
        "--modes",
        "drive,crawl",
        "--truth",
        rasters.to_str().unwrap(),
    ]);
    assert!(planned.status.success(), "{}", text(&planned));
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(maps.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["switch_cost_m"], 2.0);
    let truth = &plan["true_energy_over_mg_m"];
    let multimodal = truth["multimodal"].as_f64().unwrap();
    let planned_energy = plan["multimodal"]["energy_over_mg_m"].as_f64().unwrap();
    assert!(
        (multimodal - planned_energy).abs() < 0.03 * planned_energy,
        "{multimodal} vs {planned_energy}"
    );
    for mode in ["drive", "crawl"] {
        let alone = truth["single_mode"][mode].as_f64().unwrap();
        assert!(
            multimodal <= alone * 1.03,
            "{mode} alone {alone}, over both {multimodal}"
        );
    }
}
