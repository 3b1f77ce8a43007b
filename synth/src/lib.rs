//! The synthetic world (`cotnav synth`): a procedural campus with terrain classes of known COT,
//! obstacles, an M4-like robot driving a route, a physical power model, and RGB-D keyframes
//! rendered by ray casting. It is written as dataset v1 plus `gt/` (true COT per pixel),
//! `gt/class/` (surface per pixel), `gt/shadow/` (sun or cast shadow per pixel) and `world/`
//! (the true BEV COT raster).
//!
//! ```no_run
//! use cotnav_synth::{Preset, SynthConfig, SynthPlan};
//! let config = SynthConfig::preset(Preset::Tiny, 1);
//! let plan = SynthPlan::new(&config, None).unwrap();
//! plan.write(std::path::Path::new("/tmp/tiny"), false, &|| {}).unwrap();
//! ```

pub mod drive;
pub mod noise;
pub mod obstacle;
pub mod power_model;
pub mod render;
pub mod route;
pub mod sensor;
pub mod surface;
pub mod terrain;
pub mod texture;
pub mod world;
mod world_raster;

use cotnav_data::atomic::StagedDir;
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::dataset::{files, Dataset};
use cotnav_data::error::{DataError, Result};
use cotnav_data::fusion::{keyframe_voxels, CloudFusion};
use cotnav_data::images;
use cotnav_data::keyframe::Keyframe;
use cotnav_data::pose::Pose;
use cotnav_data::spec::{DatasetSpec, Robot, FORMAT_VERSION};
use cotnav_data::trajectory::TrajectorySample;
use drive::{select_keyframes, Drive};
use noise::hash;
use power_model::PowerParams;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use render::{Lighting, Renderer};
use sensor::DepthNoise;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;
use surface::Surface;
use texture::Texture;
use world::{World, WorldParams};

/// Size presets of the synthetic world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// 80x60 px, ~30 keyframes: tests, seconds.
    Tiny,
    /// 160x120 px, ~150 keyframes: the CPU demo.
    Demo,
    /// 640x480 px, ~750 keyframes, like the paper's 743.
    Paper,
}

impl FromStr for Preset {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "tiny" => Ok(Preset::Tiny),
            "demo" => Ok(Preset::Demo),
            "paper" => Ok(Preset::Paper),
            other => Err(format!(
                "unknown preset `{other}`; expected tiny, demo or paper"
            )),
        }
    }
}

/// Everything that defines a synthetic dataset; the same config gives the same bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Number of keyframes to record.
    pub keyframes: usize,
    /// Commanded speed.
    pub speed_mps: f64,
    /// Acceleration at departure and stop.
    pub accel_mps2: f64,
    /// Trajectory (and camera) rate.
    pub trajectory_hz: f64,
    /// Keyframe selection: distance since the last keyframe.
    pub keyframe_distance_m: f64,
    /// Keyframe selection: rotation since the last keyframe.
    pub keyframe_angle_deg: f64,
    /// Departure time (s).
    pub start_time: f64,
    /// The robot's body.
    pub robot: Robot,
    /// Camera mounting.
    pub mounting: Mounting,
    /// World layout.
    pub world: WorldParams,
    /// Battery log.
    pub power: PowerParams,
    /// Depth sensor.
    pub depth_noise: DepthNoise,
    /// RGB noise (8-bit levels).
    pub rgb_noise: f64,
    /// Voxel size of the fused cloud.
    pub cloud_voxel_m: f64,
    /// Pixel stride of the cloud fusion.
    pub cloud_stride: u32,
    /// Resolution of `world/cot.npy`.
    pub raster_resolution_m: f64,
    /// COT of non-traversable pixels in `gt/`.
    pub non_traversable_cot: f64,
}

impl SynthConfig {
    /// The config of a preset with `seed`.
    pub fn preset(preset: Preset, seed: u64) -> Self {
        let (width, height, keyframes) = match preset {
            Preset::Tiny => (80, 60, 30),
            Preset::Demo => (160, 120, 150),
            Preset::Paper => (640, 480, 750),
        };
        let robot = Robot {
            mass_kg: 3.0,
            width_m: 0.34,
            length_m: 0.70,
            height_m: 0.33,
            base_height_m: 0.08,
        };
        let mut config = SynthConfig {
            seed,
            width,
            height,
            keyframes,
            speed_mps: 0.8,
            accel_mps2: 0.8,
            trajectory_hz: 30.0,
            keyframe_distance_m: 0.3,
            keyframe_angle_deg: 10.0,
            start_time: 1_700_000_000.0,
            mounting: Mounting::looking_forward([0.2, 0.0, 0.63], 20f64.to_radians()),
            robot,
            world: WorldParams {
                route_length_m: 0.0,
                margin_m: 14.0,
                class_resolution_m: 0.05,
                obstacle_density: 0.03,
                clearance_m: 0.9,
                relief_m: 0.8,
            },
            power: PowerParams::default(),
            depth_noise: DepthNoise::default(),
            rgb_noise: 1.5,
            cloud_voxel_m: 0.05,
            cloud_stride: (width / 160).max(1),
            raster_resolution_m: 0.1,
            non_traversable_cot: 2.0,
        };
        config.set_keyframes(keyframes);
        config
    }

    /// Sets the number of keyframes and a route long enough for them.
    pub fn set_keyframes(&mut self, keyframes: usize) {
        self.keyframes = keyframes.max(1);
        // Frames come at the trajectory rate, so keyframes lie a little more than the distance apart.
        self.world.route_length_m = self.keyframes as f64 * self.keyframe_distance_m * 1.15 + 8.0;
    }

    /// The D455-like camera scaled to the image size.
    pub fn camera(&self) -> Camera {
        let f = 385.0 * self.width as f64 / 640.0;
        Camera {
            width: self.width,
            height: self.height,
            fx: f,
            fy: f,
            cx: (self.width as f64 - 1.0) / 2.0,
            cy: (self.height as f64 - 1.0) / 2.0,
            depth_scale: 0.001,
            min_depth_m: 0.3,
            max_depth_m: 10.0,
            base_t_camera: self.mounting,
        }
    }

    /// The `dataset.toml` of the synthetic dataset.
    pub fn spec(&self) -> DatasetSpec {
        DatasetSpec {
            format_version: FORMAT_VERSION,
            robot: self.robot.clone(),
            camera: self.camera(),
        }
    }
}

/// A generated world with its drive, ready to be rendered and written.
#[derive(Debug)]
pub struct SynthPlan {
    /// The config.
    pub config: SynthConfig,
    /// The world.
    pub world: World,
    /// The drive through it.
    pub drive: Drive,
    /// Trajectory samples.
    pub trajectory: Vec<TrajectorySample>,
    /// Keyframes (poses and times), images not yet rendered.
    pub keyframes: Vec<Keyframe>,
    textures: BTreeMap<Surface, Texture>,
}

/// Figures of a written synthetic dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSummary {
    /// Where it was written.
    pub path: PathBuf,
    /// Keyframes written.
    pub keyframes: usize,
    /// Route length driven.
    pub route_length_m: f64,
    /// Points in `cloud.ply`.
    pub cloud_points: usize,
    /// Obstacles in the world.
    pub obstacles: usize,
    /// Wall time of rendering, sensing and writing the keyframes.
    pub keyframe_seconds: f64,
    /// Wall time of the whole generation.
    pub total_seconds: f64,
}

impl SynthPlan {
    /// Generates the world and the drive; textures from `textures_dir` replace the procedural
    /// ones of the surfaces they are named after. Nothing is written.
    pub fn new(config: &SynthConfig, textures_dir: Option<&Path>) -> Result<Self> {
        let textures = texture::texture_set(config.seed, textures_dir)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let (world, route) = world::generate(&mut rng, &config.world);
        let mut drive = Drive {
            route,
            speed_mps: config.speed_mps,
            accel_mps2: config.accel_mps2,
            start_time: config.start_time,
        };
        let (mut trajectory, mut kept) = Self::sample(config, &world, &drive);
        if kept.len() > config.keyframes {
            let t_last = trajectory[kept[config.keyframes - 1]].timestamp;
            let s_end = (drive.arc_at(t_last) + 5.0).min(drive.route.length_m());
            drive.route = drive.route.truncated(s_end);
            (trajectory, kept) = Self::sample(config, &world, &drive);
            kept.truncate(config.keyframes);
        }
        let base_t_camera = config.mounting.pose();
        let keyframes = kept
            .iter()
            .enumerate()
            .map(|(i, &k)| {
                let s = &trajectory[k];
                Keyframe::with_default_paths(
                    i as u32 + 1,
                    s.timestamp,
                    s.world_t_base.compose(&base_t_camera),
                )
            })
            .collect();
        Ok(SynthPlan {
            config: config.clone(),
            world,
            drive,
            trajectory,
            keyframes,
            textures,
        })
    }

    fn sample(
        config: &SynthConfig,
        world: &World,
        drive: &Drive,
    ) -> (Vec<TrajectorySample>, Vec<usize>) {
        let base_t_camera = config.mounting.pose();
        let trajectory: Vec<TrajectorySample> = drive
            .sample_times(config.trajectory_hz)
            .into_iter()
            .map(|t| TrajectorySample {
                timestamp: t,
                world_t_base: drive.base_pose(&world.terrain, &config.robot, drive.arc_at(t)),
            })
            .collect();
        let cameras: Vec<Pose> = trajectory
            .iter()
            .map(|s| s.world_t_base.compose(&base_t_camera))
            .collect();
        let kept = select_keyframes(
            &cameras,
            config.keyframe_distance_m,
            config.keyframe_angle_deg.to_radians(),
        );
        (trajectory, kept)
    }

    /// Renders every keyframe and writes the dataset to `out` through a temporary folder
    /// (`replace` allows an existing `out` to be replaced once the new one is complete);
    /// `tick` is called once per keyframe written.
    pub fn write(
        &self,
        out: &Path,
        replace: bool,
        tick: &(dyn Fn() + Sync),
    ) -> Result<SynthSummary> {
        let started = Instant::now();
        let staged = StagedDir::create(out, replace)?;
        let root = staged.path().to_path_buf();
        for dir in ["rgb", "depth", "gt/class", "gt/shadow", "world"] {
            let path = root.join(dir);
            std::fs::create_dir_all(&path).map_err(|e| DataError::io(&path, e))?;
        }
        let config = &self.config;
        let camera = config.camera();
        let renderer = Renderer {
            world: &self.world,
            textures: &self.textures,
            camera: &camera,
            seed: config.seed,
        };
        let keyframes_started = Instant::now();
        let mut fusion = CloudFusion::new();
        for chunk in self.keyframes.chunks(64) {
            let voxels: Vec<_> = chunk
                .par_iter()
                .map(|k| {
                    let result = self.write_keyframe(&renderer, &camera, &root, k);
                    tick();
                    result
                })
                .collect::<Result<_>>()?;
            for v in &voxels {
                fusion.add(v);
            }
        }
        let keyframe_seconds = keyframes_started.elapsed().as_secs_f64();
        let mut power_rng = ChaCha8Rng::seed_from_u64(hash(config.seed, 0x50, 0x57));
        let power = power_model::battery_log(
            &mut power_rng,
            &self.drive,
            &self.world.terrain,
            &config.robot,
            &config.power,
            config.non_traversable_cot,
        );
        let dataset = Dataset {
            root: root.clone(),
            spec: config.spec(),
            keyframes: self.keyframes.clone(),
            trajectory: self.trajectory.clone(),
            power,
        };
        dataset.write_tables(&root)?;
        let cloud = fusion.into_cloud();
        cloud.write(&root.join(files::CLOUD))?;
        world_raster::write(
            &root.join("world"),
            &self.world,
            config.raster_resolution_m,
            config.robot.base_height_m + config.robot.height_m,
            config.non_traversable_cot,
        )?;
        let path = staged.commit()?;
        Ok(SynthSummary {
            path,
            keyframes: self.keyframes.len(),
            route_length_m: self.drive.route.length_m(),
            cloud_points: cloud.len(),
            obstacles: self.world.obstacles.len(),
            keyframe_seconds,
            total_seconds: started.elapsed().as_secs_f64(),
        })
    }

    fn write_keyframe(
        &self,
        renderer: &Renderer<'_>,
        camera: &Camera,
        root: &Path,
        keyframe: &Keyframe,
    ) -> Result<cotnav_data::fusion::KeyframeVoxels> {
        let config = &self.config;
        let lighting = Lighting::at(config.seed, keyframe.timestamp - config.start_time);
        let frame = renderer.render(&keyframe.world_t_camera, &lighting);
        let mut rng = ChaCha8Rng::seed_from_u64(hash(config.seed, keyframe.id as i64, 0x4B46));
        let rgb = sensor::sense_rgb(&frame, &mut rng, config.rgb_noise);
        let depth = sensor::sense_depth(&frame, camera, &mut rng, &config.depth_noise);
        let (gt, class) = sensor::ground_truth(&frame, camera, config.non_traversable_cot);
        let stem = keyframe.file_stem();
        images::write_rgb(&root.join(&keyframe.rgb), &rgb)?;
        images::write_gray16(&root.join(&keyframe.depth), &depth)?;
        images::write_gray16(&root.join(files::GT).join(format!("{stem}.png")), &gt)?;
        let gt_dir = root.join(files::GT);
        images::write_gray8(&gt_dir.join("class").join(format!("{stem}.png")), &class)?;
        images::write_gray8(
            &gt_dir.join("shadow").join(format!("{stem}.png")),
            &sensor::sunlight(&frame),
        )?;
        Ok(keyframe_voxels(
            camera,
            &keyframe.world_t_camera,
            &depth,
            &rgb,
            config.cloud_voxel_m,
            config.cloud_stride,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_data::images::{decode_cot, read_gray16, read_gray8, read_rgb};
    use surface::NO_SURFACE;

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
                let light = render::Sunlight::from_index(s.0[0]).expect("0, 1 or 2");
                assert_eq!(
                    light == render::Sunlight::Sky,
                    c.0[0] == NO_SURFACE,
                    "sky exactly where no surface is seen"
                );
                let Some(slot) = [render::Sunlight::Sun, render::Sunlight::Shadow]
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
                        obstacle::Shape::Cuboid { centre, half, .. } => {
                            centre[2] + half[2] - ground
                        }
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
                let is_replaced = c.0[0] != NO_SURFACE
                    && replaced.contains(&Surface::from_index(c.0[0]).unwrap());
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
}
