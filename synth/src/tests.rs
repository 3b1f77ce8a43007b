//! Unit tests of the synthetic world: determinism, the layout of the written dataset, gt.

use super::*;
use cotnav_data::gt::{Sunlight, NO_SURFACE};
use cotnav_data::images::{decode_cot, read_gray16, read_gray8, read_rgb};

fn tiny(seed: u64, frames: usize) -> SynthConfig {
    let mut config = SynthConfig::preset(Preset::Tiny, seed);
    config.set_keyframes(frames);
    config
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
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    SynthPlan::new(&config, None)
        .unwrap()
        .write(&out, false, &|| {})
        .unwrap();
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
