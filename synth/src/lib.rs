//! The synthetic world (`cotnav synth`): a procedural campus with terrain classes of known COT,
//! obstacles, an M4-like robot driving a route, a physical power model, and RGB-D keyframes
//! rendered by ray casting. It is written as dataset v1 plus `gt/` (true COT per pixel),
//! `gt/class/` (surface per pixel), `gt/shadow/` (sun or cast shadow per pixel) and `world/`
//! (the true BEV COT raster).
//!
//! # Example
//!
//! ```
//! use cotnav_synth::{Preset, SynthConfig, SynthPlan};
//! let dir = tempfile::tempdir().unwrap();
//! let config = SynthConfig::preset(Preset::Tiny, 1);
//! let plan = SynthPlan::new(&config, None).unwrap();
//! let summary = plan.write(&dir.path().join("tiny"), false, &|| {}).unwrap();
//! let dataset = cotnav_data::Dataset::open(&summary.path).unwrap();
//! assert_eq!(dataset.keyframes.len(), summary.keyframes);
//! assert_eq!(dataset.image_size(), (80, 60));
//! ```

pub mod drive;
pub mod lidar;
pub mod locomotion;
pub mod noise;
pub mod obstacle;
pub mod power_model;
pub mod render;
pub mod route;
pub mod sensor;
pub mod terrain;
pub mod texture;
pub mod world;
mod world_raster;

use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::dataset::{files, Dataset};
use cotnav_data::error::{DataError, Result};
use cotnav_data::fusion::{keyframe_voxels, CloudFusion};
use cotnav_data::gt::{gt_dir, Surface};
use cotnav_data::images;
use cotnav_data::keyframe::Keyframe;
use cotnav_data::mode::Mode;
use cotnav_data::pose::Pose;
use cotnav_data::seed::hash;
use cotnav_data::spec::{DatasetSpec, ModesInfo, Robot, FORMAT_VERSION};
use cotnav_data::trajectory::TrajectorySample;
use cotnav_data::worlds::{WorldError, WorldLook, WorldRequest, WorldSource};
use drive::{select_keyframes, Drive};
use lidar::LidarParams;
use locomotion::ModeSchedule;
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
    type Err = cotnav_data::names::UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "tiny" => Ok(Preset::Tiny),
            "demo" => Ok(Preset::Demo),
            "paper" => Ok(Preset::Paper),
            other => Err(cotnav_data::names::UnknownName {
                what: "preset",
                given: other.into(),
                expected: "tiny, demo or paper",
            }),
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
    /// A LiDAR whose scans are written to `lidar/` (none by default).
    pub lidar: Option<LidarParams>,
    /// The locomotion modes of the drive and the legs each is driven on (one mode, drive, by
    /// default; with a crawl mode the world also has low curbs).
    pub modes: ModeSchedule,
}

impl SynthConfig {
    /// The config of a preset with `seed` and, where given, `keyframes` instead of the preset's
    /// count ([`SynthConfig::set_keyframes`]).
    pub fn preset_with(preset: Preset, seed: u64, keyframes: Option<usize>) -> Self {
        let mut config = Self::preset(preset, seed);
        if let Some(keyframes) = keyframes {
            config.set_keyframes(keyframes);
        }
        config
    }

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
            lidar: None,
            modes: ModeSchedule::default(),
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
            depth: Default::default(),
            modes: if self.modes.is_multimodal() {
                ModesInfo {
                    names: self.mode_names(),
                    switch_energy_m: Some(self.modes.switch_energy_m),
                    climb_m: self
                        .modes
                        .modes
                        .iter()
                        .map(|m| (m.mode(), m.climb_m()))
                        .collect(),
                }
            } else {
                ModesInfo::default()
            },
        }
    }

    /// The names of the drive's modes, the first being the dataset's first.
    pub fn mode_names(&self) -> Vec<Mode> {
        self.modes.modes.iter().map(|m| m.mode()).collect()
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
    /// LiDAR scans in `lidar/` (0 without a LiDAR).
    pub lidar_scans: usize,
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
        let (mut world, route) = world::generate(&mut rng, &config.world);
        if config.modes.climbs(Surface::Curb) {
            let mut curb_rng = ChaCha8Rng::seed_from_u64(hash(config.seed, 0x43, 0x42));
            world = world.with_curbs(&mut curb_rng, &route, &config.world);
        }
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

    /// Generates the world and drive of `config` ([`SynthPlan::new`]) and writes it
    /// ([`SynthPlan::write`]); the summary's `total_seconds` includes the world's generation.
    pub fn generate(
        config: &SynthConfig,
        textures_dir: Option<&Path>,
        out: &Path,
        replace: bool,
        tick: &(dyn Fn() + Sync),
    ) -> Result<SynthSummary> {
        let started = Instant::now();
        let mut summary = Self::new(config, textures_dir)?.write(out, replace, tick)?;
        summary.total_seconds = started.elapsed().as_secs_f64();
        Ok(summary)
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
        let staged = StagedDir::create(out, Existing::from_force(replace), "cotnav synth")?;
        let root = staged.path().to_path_buf();
        let config = &self.config;
        let modes = config.mode_names();
        let mode_gt: Vec<PathBuf> = modes.iter().map(|m| gt_dir(m, &modes)).collect();
        let folders = [
            "rgb",
            "depth",
            files::GT_CLASS,
            files::GT_SHADOW,
            files::GT_UNSHADOWED,
            files::WORLD,
        ];
        for dir in folders
            .iter()
            .map(PathBuf::from)
            .chain(mode_gt.iter().cloned())
        {
            let path = root.join(dir);
            std::fs::create_dir_all(&path).map_err(|e| DataError::io(&path, e))?;
        }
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
                    let result = self.write_keyframe(&renderer, &camera, &root, &mode_gt, k);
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
            &config.modes,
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
            &root.join(files::WORLD),
            &self.world,
            &config.modes.modes,
            config.raster_resolution_m,
            config.robot.base_height_m + config.robot.height_m,
            config.non_traversable_cot,
        )?;
        let lidar_scans = match &config.lidar {
            Some(params) => self.write_lidar(&root.join(files::LIDAR), params)?,
            None => 0,
        };
        let path = staged.commit()?;
        Ok(SynthSummary {
            lidar_scans,
            path,
            keyframes: self.keyframes.len(),
            route_length_m: self.drive.route.length_m(),
            cloud_points: cloud.len(),
            obstacles: self.world.obstacles.len(),
            keyframe_seconds,
            total_seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// Scans the drive with the LiDAR at its rate into `dir` ([`lidar`]); returns the count.
    fn write_lidar(&self, dir: &Path, params: &LidarParams) -> Result<usize> {
        std::fs::create_dir_all(dir).map_err(|e| DataError::io(dir, e))?;
        let config = &self.config;
        let stamps = self.drive.sample_times(params.rate_hz);
        let base_t_lidar = params.base_t_lidar.pose();
        stamps
            .par_iter()
            .enumerate()
            .map(|(i, &t)| {
                let world_t_lidar = self
                    .drive
                    .base_pose(&self.world.terrain, &config.robot, self.drive.arc_at(t))
                    .compose(&base_t_lidar);
                let mut rng = ChaCha8Rng::seed_from_u64(hash(config.seed, i as i64, 0x4C44));
                let points = params.scan(&self.world, &world_t_lidar, &mut rng);
                lidar::write_scan(&dir.join(lidar::scan_file(i)), params, &points)
            })
            .collect::<Result<()>>()?;
        lidar::write_index(dir, params, &stamps)?;
        Ok(stamps.len())
    }

    /// The noise-free depth (optical z, m; 0 for sky) the camera sees from `world_t_camera`:
    /// the truth a depth sensor's image is compared against.
    pub fn true_depth(&self, world_t_camera: &Pose) -> Vec<f32> {
        let camera = self.config.camera();
        let renderer = Renderer {
            world: &self.world,
            textures: &self.textures,
            camera: &camera,
            seed: self.config.seed,
        };
        renderer
            .render(world_t_camera, &Lighting::at(self.config.seed, 0.0))
            .depth_m
    }

    fn write_keyframe(
        &self,
        renderer: &Renderer<'_>,
        camera: &Camera,
        root: &Path,
        mode_gt: &[PathBuf],
        keyframe: &Keyframe,
    ) -> Result<cotnav_data::fusion::KeyframeVoxels> {
        let config = &self.config;
        let lighting = Lighting::at(config.seed, keyframe.timestamp - config.start_time);
        let frame = renderer.render(&keyframe.world_t_camera, &lighting);
        let noise_seed = hash(config.seed, keyframe.id as i64, 0x4B46);
        let mut rng = ChaCha8Rng::seed_from_u64(noise_seed);
        let rgb = sensor::sense_rgb(&frame, &frame.color, &mut rng, config.rgb_noise);
        let depth = sensor::sense_depth(&frame, camera, &mut rng, &config.depth_noise);
        let unshadowed = sensor::sense_rgb(
            &frame,
            &frame.color_unshadowed,
            &mut ChaCha8Rng::seed_from_u64(noise_seed),
            config.rgb_noise,
        );
        let stem = keyframe.file_stem();
        images::write_rgb(&root.join(&keyframe.rgb), &rgb)?;
        images::write_rgb(
            &root.join(files::GT_UNSHADOWED).join(format!("{stem}.png")),
            &unshadowed,
        )?;
        images::write_gray16(&root.join(&keyframe.depth), &depth)?;
        for (&mode, dir) in config.modes.modes.iter().zip(mode_gt) {
            let gt = sensor::ground_truth(&frame, camera, config.non_traversable_cot, mode);
            images::write_gray16(&root.join(dir).join(format!("{stem}.png")), &gt)?;
        }
        images::write_gray8(
            &root.join(files::GT_CLASS).join(format!("{stem}.png")),
            &sensor::class_image(&frame),
        )?;
        images::write_gray8(
            &root.join(files::GT_SHADOW).join(format!("{stem}.png")),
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

/// The world generator as training and the suite ask for it ([`WorldSource`]): the preset by
/// name, variant texture sets written under the scratch folder.
#[derive(Debug, Clone, Copy, Default)]
pub struct SynthWorlds;

impl WorldSource for SynthWorlds {
    fn write_world(
        &self,
        request: &WorldRequest,
        out: &Path,
        scratch: &Path,
    ) -> std::result::Result<(), WorldError> {
        let preset: Preset = request.preset.parse()?;
        let textures = match &request.look {
            WorldLook::Procedural => None,
            WorldLook::Variant(n) => {
                let dir = scratch.join("textures").join(request.look.label());
                texture::write_variant_set(*n, &dir)?;
                Some(dir)
            }
            WorldLook::Folder(dir) => Some(dir.clone()),
        };
        let config = SynthConfig::preset(preset, request.seed);
        SynthPlan::new(&config, textures.as_deref())?.write(out, true, &|| {})?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
