//! Unit tests of the synthetic world: determinism, the layout of the written dataset, gt.

use super::*;
use cotnav_data::gt::{Sunlight, NO_SURFACE};
use cotnav_data::images::{decode_cot, read_gray16, read_gray8, read_rgb};
use locomotion::Locomotion;

fn tiny(seed: u64, frames: usize) -> SynthConfig {
    let mut config = SynthConfig::preset(Preset::Tiny, seed);
    config.set_keyframes(frames);
    config
}

/// `config` written into a temporary folder: the folder (removed when dropped) and the dataset.
fn written(config: &SynthConfig) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    SynthPlan::new(config, None)
        .unwrap()
        .write(&out, false, &|| {})
        .unwrap();
    (dir, out)
}

#[test]
fn gt_agrees_with_the_world_under_back_projected_pixels() {
    let config = tiny(4, 12);
    let plan = SynthPlan::new(&config, None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    plan.write(&out, false, &|| {}).unwrap();
    let dataset = Dataset::open(&out).unwrap();
    let camera = &dataset.spec.camera;
    let (mut ground, mut ground_ok, mut obstacle, mut obstacle_ok) = (0, 0, 0, 0);
    for k in &dataset.keyframes {
        let depth = dataset.read_depth(k).unwrap();
        let gt = dataset.read_gt(k).unwrap();
        for (u, v, d) in depth.enumerate_pixels() {
            let (Some(z), Some(cot)) =
                (camera.depth_m(d.0[0]), decode_cot(gt.get_pixel(u, v).0[0]))
            else {
                continue;
            };
            let p = k
                .world_t_camera
                .transform_point(&camera.back_project(u as f64, v as f64, z));
            if cot < config.non_traversable_cot {
                ground += 1;
                let truth = plan.world.terrain.layout.surface_at(p.x, p.y).cot(2.0);
                let height = p.z - plan.world.terrain.height(p.x, p.y);
                if (truth - cot).abs() < 1e-9 && height.abs() < 0.05 + 0.01 * z * z {
                    ground_ok += 1;
                }
            } else {
                obstacle += 1;
                let near = plan.world.primitives().iter().any(|prim| {
                    let (c, r) = prim.shape.bounding_sphere();
                    (p - c).norm() < r + 0.05 + 0.01 * z * z
                });
                if near {
                    obstacle_ok += 1;
                }
            }
        }
    }
    assert!(
        ground > 10_000 && obstacle > 200,
        "{ground} ground and {obstacle} obstacle pixels"
    );
    let g = ground_ok as f64 / ground as f64;
    let o = obstacle_ok as f64 / obstacle as f64;
    assert!(
        g > 0.97,
        "{:.2}% of ground pixels agree with the terrain under them",
        100.0 * g
    );
    assert!(
        o > 0.97,
        "{:.2}% of obstacle pixels lie on an obstacle",
        100.0 * o
    );
}

#[test]
fn the_shadow_layer_marks_sky_sun_and_shadow_and_shadowed_ground_is_darker() {
    let config = tiny(7, 10);
    let (_dir, out) = written(&config);
    // Per surface: sums of grey levels and counts in sun and in shadow.
    let mut grey = [[(0.0f64, 0u64); 2]; 256];
    for id in 1..=10 {
        let stem = format!("{id:06}.png");
        let class = read_gray8(&out.join("gt/class").join(&stem), None).unwrap();
        let shadow = read_gray8(&out.join("gt/shadow").join(&stem), None).unwrap();
        let rgb = read_rgb(&out.join("rgb").join(&stem), None).unwrap();
        for ((c, s), p) in class.pixels().zip(shadow.pixels()).zip(rgb.pixels()) {
            let light = Sunlight::from_index(s.0[0]).expect("0, 1 or 2");
            assert_eq!(
                light == Sunlight::Sky,
                c.0[0] == NO_SURFACE,
                "sky exactly where no surface is seen"
            );
            let Some(slot) = [Sunlight::Sun, Sunlight::Shadow]
                .iter()
                .position(|&l| l == light)
            else {
                continue;
            };
            let g = &mut grey[c.0[0] as usize][slot];
            g.0 += p.0.iter().map(|&v| v as f64).sum::<f64>() / 3.0;
            g.1 += 1;
        }
    }
    let mut compared = 0;
    for surface in Surface::ALL.iter().filter(|s| s.terrain_cot().is_some()) {
        let [(sun, n_sun), (shade, n_shade)] = grey[surface.index() as usize];
        if n_sun < 200 || n_shade < 200 {
            continue;
        }
        let (sun, shade) = (sun / n_sun as f64, shade / n_shade as f64);
        assert!(
            shade < 0.8 * sun,
            "{surface:?}: shadow {shade} vs sun {sun}"
        );
        compared += 1;
    }
    assert!(
        compared >= 2,
        "{compared} terrains seen in both sun and shadow"
    );
}

#[test]
fn the_unshadowed_twin_differs_from_the_recorded_rgb_only_in_cast_shadows_on_terrain() {
    let config = tiny(7, 10);
    let (_dir, out) = written(&config);
    let (mut same, mut shadowed_terrain) = (0u64, 0u64);
    let (mut recorded_grey, mut twin_grey) = (0.0f64, 0.0f64);
    for id in 1..=10 {
        let stem = format!("{id:06}.png");
        let class = read_gray8(&out.join(files::GT_CLASS).join(&stem), None).unwrap();
        let shadow = read_gray8(&out.join(files::GT_SHADOW).join(&stem), None).unwrap();
        let rgb = read_rgb(&out.join("rgb").join(&stem), None).unwrap();
        let twin = read_rgb(&out.join(files::GT_UNSHADOWED).join(&stem), None).unwrap();
        for (((c, s), p), t) in class
            .pixels()
            .zip(shadow.pixels())
            .zip(rgb.pixels())
            .zip(twin.pixels())
        {
            match Sunlight::from_index(s.0[0]).expect("0, 1 or 2") {
                // The same radiance and the same sensor noise: the same bytes.
                Sunlight::Sky | Sunlight::Sun => {
                    assert_eq!(p, t, "a sunlit or sky pixel differs in the twin");
                    same += 1;
                }
                Sunlight::Shadow => {
                    let terrain = Surface::from_index(c.0[0]).and_then(Surface::terrain_cot);
                    if terrain.is_some() {
                        recorded_grey += p.0.iter().map(|&v| v as f64).sum::<f64>();
                        twin_grey += t.0.iter().map(|&v| v as f64).sum::<f64>();
                        shadowed_terrain += 1;
                    }
                }
            }
        }
    }
    assert!(same > 10_000, "{same} sunlit or sky pixels compared");
    assert!(
        shadowed_terrain > 500,
        "{shadowed_terrain} shadowed terrain pixels"
    );
    // Ground faces the sun: in the twin its shadows are lit as in the shadow test above, where
    // a shadow is below 0.8 of the sunlit grey level.
    assert!(
        twin_grey > 1.25 * recorded_grey,
        "shadowed terrain: twin {twin_grey} against recorded {recorded_grey}"
    );
}

#[test]
fn the_drive_crosses_several_terrains_and_keyframes_follow_rtabmap_spacing() {
    let config = SynthConfig::preset(Preset::Demo, 2);
    let plan = SynthPlan::new(&config, None).unwrap();
    assert_eq!(plan.keyframes.len(), config.keyframes);
    let mut crossed = std::collections::BTreeSet::new();
    for s in &plan.trajectory {
        let t = s.world_t_base.translation();
        crossed.insert(plan.world.terrain.surface_at(t.x, t.y));
    }
    assert!(crossed.len() >= 3, "drive crosses only {crossed:?}");
    for pair in plan.keyframes.windows(2) {
        let (a, b) = (&pair[0].world_t_camera, &pair[1].world_t_camera);
        let moved = (a.translation() - b.translation()).norm();
        let turned = a.0.rotation.angle_to(&b.0.rotation).to_degrees();
        assert!(
            moved >= 0.3 - 1e-9 || turned >= 10.0 - 1e-9,
            "{moved} m, {turned} deg"
        );
    }
    let dt = plan.trajectory[1].timestamp - plan.trajectory[0].timestamp;
    assert!((dt - 1.0 / 30.0).abs() < 1e-6);
}

#[test]
fn obstacles_stand_above_the_robot_body() {
    let config = SynthConfig::preset(Preset::Demo, 5);
    let plan = SynthPlan::new(&config, None).unwrap();
    let top = config.robot.base_height_m + config.robot.height_m;
    assert!(plan.world.obstacles.len() > 20);
    for (kind, primitives) in &plan.world.obstacles {
        let highest = primitives
            .iter()
            .map(|p| {
                let (c, r) = p.shape.bounding_sphere();
                let ground = plan.world.terrain.height(c.x, c.y);
                match p.shape {
                    obstacle::Shape::Ellipsoid { centre, radii, .. } => {
                        centre[2] + radii[2] - ground
                    }
                    obstacle::Shape::Cylinder { z1, .. } => z1 - ground,
                    obstacle::Shape::Cuboid { centre, half, .. } => centre[2] + half[2] - ground,
                }
                .min(c.z + r - ground)
            })
            .fold(0.0, f64::max);
        assert!(highest > top + 0.2, "{kind:?} reaches only {highest} m");
    }
}

#[test]
fn textures_change_exactly_the_classes_they_are_named_after() {
    let config = tiny(6, 6);
    let dir = tempfile::tempdir().unwrap();
    let textures = dir.path().join("textures");
    std::fs::create_dir(&textures).unwrap();
    let checker = image::RgbImage::from_fn(32, 32, |x, y| {
        if (x / 4 + y / 4) % 2 == 0 {
            image::Rgb([250, 20, 200])
        } else {
            image::Rgb([10, 240, 30])
        }
    });
    let replaced = [Surface::ShortGrass, Surface::Asphalt];
    for s in replaced {
        checker
            .save(textures.join(format!("{}.png", s.name())))
            .unwrap();
    }
    let plain = dir.path().join("plain");
    let textured = dir.path().join("textured");
    SynthPlan::new(&config, None)
        .unwrap()
        .write(&plain, false, &|| {})
        .unwrap();
    SynthPlan::new(&config, Some(&textures))
        .unwrap()
        .write(&textured, false, &|| {})
        .unwrap();
    let (mut same, mut changed_replaced, mut replaced_pixels) = (true, 0, 0);
    for id in 1..=6 {
        let stem = format!("{id:06}.png");
        let class = read_gray8(&plain.join("gt/class").join(&stem), None).unwrap();
        let a = read_rgb(&plain.join("rgb").join(&stem), None).unwrap();
        let b = read_rgb(&textured.join("rgb").join(&stem), None).unwrap();
        for (u, v, c) in class.enumerate_pixels() {
            let is_replaced =
                c.0[0] != NO_SURFACE && replaced.contains(&Surface::from_index(c.0[0]).unwrap());
            let differs = a.get_pixel(u, v) != b.get_pixel(u, v);
            if is_replaced {
                replaced_pixels += 1;
                changed_replaced += differs as usize;
            } else if differs {
                same = false;
            }
        }
        assert_eq!(
            read_gray16(&plain.join("depth").join(&stem), None).unwrap(),
            read_gray16(&textured.join("depth").join(&stem), None).unwrap()
        );
    }
    assert!(same, "pixels of other classes changed");
    assert!(
        replaced_pixels > 1000,
        "{replaced_pixels} pixels of the replaced classes"
    );
    assert!(
        changed_replaced as f64 > 0.9 * replaced_pixels as f64,
        "{changed_replaced} of {replaced_pixels} changed"
    );
}

#[test]
fn a_texture_that_does_not_decode_is_an_error_naming_it_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let textures = dir.path().join("textures");
    std::fs::create_dir(&textures).unwrap();
    std::fs::write(textures.join("gravel.png"), b"\x89PNG\r\n\x1a\ngarbage").unwrap();
    let err = SynthPlan::new(&tiny(1, 3), Some(&textures))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("gravel.png") && err.contains("expected a decodable PNG texture"),
        "{err}"
    );
    std::fs::write(textures.join("gravel.png"), b"").unwrap();
    std::fs::rename(textures.join("gravel.png"), textures.join("gravl.png")).unwrap();
    let err = SynthPlan::new(&tiny(1, 3), Some(&textures))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`gravl` is no surface; expected one of asphalt"),
        "{err}"
    );
}

/// A straight route down the middle of a 5 m asphalt road through short grass.
fn road_world() -> (World, route::Route) {
    use terrain::{Band, Grid, Layout, Relief, Terrain};
    let mut layout = Layout::uniform(Surface::ShortGrass);
    layout.bands.push(Band {
        origin: [0.0, 0.0],
        direction: [1.0, 0.0],
        width_m: 5.0,
        surface: Surface::Asphalt,
        wiggles: Vec::new(),
        edge_noise_m: 0.0,
        seed: 1,
    });
    let terrain = Terrain::new(
        Relief::flat(),
        layout,
        Grid::covering([-5.0, -10.0], [65.0, 10.0], 0.05),
    );
    let route = route::Route::from_polyline(vec![[0.0, 0.0], [60.0, 0.0]]);
    (World::new(terrain, Vec::new()), route)
}

#[test]
fn curbs_line_the_road_edges_and_only_crawling_crosses_them() {
    let (world, route) = road_world();
    let params = SynthConfig::preset(Preset::Tiny, 1).world;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let world = world.with_curbs(&mut rng, &route, &params);
    let curbs: Vec<_> = world.primitives().to_vec();
    assert!(curbs.len() >= 4, "{} curbs on 60 m of road", curbs.len());
    for curb in &curbs {
        let obstacle::Shape::Cuboid { centre, half, yaw } = curb.shape else {
            panic!("a curb is a box: {curb:?}");
        };
        assert_eq!(curb.surface, Surface::Curb);
        // At the road's edge (2.5 m from its centre line), along it, 18 cm above the ground.
        assert!((centre[1].abs() - 2.5).abs() < 0.11, "{centre:?}");
        assert!(yaw.abs() < 1e-9 && (0.75..=1.75).contains(&half[0]));
        assert!((centre[2] + half[2] - 0.18).abs() < 1e-9);
    }
    let grid = terrain::Grid::covering([0.0, -4.0], [60.0, 4.0], 0.1);
    let top = 0.41;
    let (drive, classes) = world.true_rasters(&grid, top, 2.0, Locomotion::Drive);
    let (crawl, crawl_classes) = world.true_rasters(&grid, top, 2.0, Locomotion::Crawl);
    assert_eq!(classes, crawl_classes);
    let curb_cells = classes
        .iter()
        .filter(|&&c| c == Surface::Curb.index())
        .count();
    assert!(curb_cells > 40, "{curb_cells} curb cells");
    for ((&c, &d), &k) in classes.iter().zip(&drive).zip(&crawl) {
        let surface = Surface::from_index(c).unwrap();
        let expected = match surface {
            Surface::Curb => (2.0, 1.3),
            Surface::Asphalt => (0.55, 0.9),
            Surface::ShortGrass => (1.2, 1.05),
            other => panic!("{other:?} in a road world"),
        };
        assert_eq!(
            (d, k),
            (expected.0 as f32, expected.1 as f32),
            "{surface:?}"
        );
    }
}

#[test]
fn a_multimodal_world_writes_each_modes_power_rasters_and_gt() {
    let mut config = tiny(2, 16);
    config.modes = ModeSchedule {
        modes: vec![Locomotion::Crawl, Locomotion::Drive],
        leg_m: 4.0,
        ..ModeSchedule::default()
    };
    let (_dir, out) = written(&config);
    let dataset = Dataset::open(&out).unwrap();
    let (crawl, drive) = (Locomotion::Crawl.mode(), Locomotion::Drive.mode());
    assert_eq!(
        dataset.spec.mode_names(),
        vec![crawl.clone(), drive.clone()]
    );
    assert_eq!(dataset.spec.modes.switch_energy_m, Some(2.0));
    let in_mode = |m: &Mode| {
        dataset
            .power
            .iter()
            .filter(|p| p.mode.as_ref() == Some(m))
            .count()
    };
    assert_eq!(in_mode(&crawl) + in_mode(&drive), dataset.power.len());
    assert!(in_mode(&crawl) > 100 && in_mode(&drive) > 100);
    let world = out.join(files::WORLD);
    let first = std::fs::read(world.join("cot.npy")).unwrap();
    assert_eq!(first, std::fs::read(world.join("cot_crawl.npy")).unwrap());
    assert_ne!(first, std::fs::read(world.join("cot_drive.npy")).unwrap());
    // gt/ is the first mode's (crawl), gt/modes/drive/ the second's, both the mode's COT of
    // the class each pixel sees.
    let modes = dataset.spec.mode_names();
    assert_eq!(gt_dir(&drive, &modes), Path::new("gt/modes/drive"));
    let mut checked = 0;
    for k in dataset.keyframes.iter().take(4) {
        let stem = k.file_stem();
        let class =
            read_gray8(&out.join(files::GT_CLASS).join(format!("{stem}.png")), None).unwrap();
        for (mode, locomotion) in [(&crawl, Locomotion::Crawl), (&drive, Locomotion::Drive)] {
            let path = out.join(gt_dir(mode, &modes)).join(format!("{stem}.png"));
            let gt = read_gray16(&path, None).unwrap();
            for (c, g) in class.pixels().zip(gt.pixels()) {
                if let (Some(s), Some(cot)) = (Surface::from_index(c.0[0]), decode_cot(g.0[0])) {
                    assert!((cot - locomotion.cot(s, 2.0)).abs() < 1e-3, "{s:?} {cot}");
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked} pixels checked");
}

#[test]
fn a_single_mode_world_is_the_one_it_always_was() {
    let config = tiny(5, 6);
    assert!(config.spec().modes.is_single());
    let plan = SynthPlan::new(&config, None).unwrap();
    assert!(plan
        .world
        .obstacles
        .iter()
        .all(|(kind, _)| *kind != world::ObstacleKind::Curb));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    plan.write(&out, false, &|| {}).unwrap();
    assert!(!out.join(files::GT_MODES).exists());
    assert!(!out.join(files::WORLD).join("cot_drive.npy").exists());
    let power = std::fs::read_to_string(out.join(files::POWER)).unwrap();
    assert_eq!(
        power.lines().next(),
        Some("timestamp,voltage_v,current_a,speed_mps")
    );
}
