//! `cotnav ingest`: a recording into a dataset v1 folder.

use anyhow::{bail, Context, Result};
use cotnav_data::camera::Mounting;
use cotnav_data::spec::Robot;
use cotnav_ingest::bag_ingest::{
    ingest_bag, BagOptions, CameraImages, CloudSource, DepthInput, ImageStamps, ModeTopic,
    PoseSource, PowerSource,
};
use cotnav_ingest::keyframes::KeyframeRules;
use cotnav_ingest::rectify::Distortion;
use cotnav_ingest::tum::{ingest_tum, TumOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Recording formats.
#[derive(clap::Subcommand)]
pub enum Ingest {
    /// A ROS1 bag (uncompressed, LZ4 or BZ2 chunks) or a ROS2 bag (SQLite 3 or MCAP).
    Bag(Box<BagArgs>),
    /// A TUM RGB-D folder (rgb.txt, depth.txt, groundtruth.txt) plus a battery CSV.
    Tum(Box<TumArgs>),
}

/// What both recordings need: the robot, the camera mounting, keyframe choice and depth range.
#[derive(clap::Args)]
pub struct Common {
    /// The robot's body: a TOML file with a [robot] table (mass_kg, width_m, length_m,
    /// height_m, base_height_m), as in dataset.toml.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// base_T_camera of the optical frame: x,y,z,qx,qy,qz,qw (for a bag, taken from its
    /// /tf_static where not given).
    #[arg(long, allow_hyphen_values = true)]
    base_frame_offset: Option<String>,
    /// New keyframe after this much camera travel (m).
    #[arg(long, default_value_t = 0.3)]
    keyframe_distance: f64,
    /// New keyframe after this much camera rotation (degrees).
    #[arg(long, default_value_t = 10.0)]
    keyframe_angle: f64,
    /// Largest RGB-to-depth stamp difference (s); default 0.02, and 0.1 (one turn of a 10 Hz
    /// LiDAR, whose scan is moved to the image's instant) with --depth-from-cloud.
    #[arg(long)]
    max_gap: Option<f64>,
    /// Valid depth range (m).
    #[arg(long, default_value_t = 0.3)]
    min_depth: f64,
    /// Valid depth range (m).
    #[arg(long, default_value_t = 10.0)]
    max_depth: f64,
}

impl Common {
    /// The robot's body of `--robot`.
    fn robot(&self) -> Result<Robot> {
        Ok(Robot::read(self.robot.as_ref().context(
            "give --robot FILE.toml (the robot's [robot] table)",
        )?)?)
    }

    /// base_T_camera of `--base-frame-offset`.
    fn base_t_camera(&self) -> Result<Mounting> {
        let text = self
            .base_frame_offset
            .as_ref()
            .context("give --base-frame-offset x,y,z,qx,qy,qz,qw (base_T_camera)")?;
        mounting("--base-frame-offset", text)
    }

    /// The keyframe rules, `default_gap_s` where --max-gap is not given; a distance or angle
    /// that is negative or not a number, or a gap that is not positive, is refused.
    fn rules(&self, default_gap_s: f64) -> Result<KeyframeRules> {
        let rules = KeyframeRules {
            distance_m: self.keyframe_distance,
            angle_deg: self.keyframe_angle,
            max_gap_s: self.max_gap.unwrap_or(default_gap_s),
        };
        for (flag, value, expected) in [
            ("--keyframe-distance", rules.distance_m, "metres >= 0"),
            ("--keyframe-angle", rules.angle_deg, "degrees >= 0"),
        ] {
            if value.is_nan() || value < 0.0 {
                bail!("{flag} {value}; expected {expected}");
            }
        }
        if !(rules.max_gap_s > 0.0 && rules.max_gap_s.is_finite()) {
            bail!(
                "--max-gap {}; expected a positive number of seconds",
                rules.max_gap_s
            );
        }
        Ok(rules)
    }
}

/// The default --max-gap for depth images.
const IMAGE_GAP_S: f64 = 0.02;
/// The default --max-gap for LiDAR scans.
const SCAN_GAP_S: f64 = 0.1;

/// Arguments of `cotnav ingest tum`.
#[derive(clap::Args)]
pub struct TumArgs {
    /// The TUM folder.
    dir: PathBuf,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// Battery log CSV: timestamp,voltage_v,current_a[,speed_mps][,mode].
    #[arg(long)]
    power: PathBuf,
    /// The robot's locomotion modes, comma-separated (`drive,crawl`), the first being that of
    /// rows without a mode; every `mode` of --power must be one of them (default: drive).
    #[arg(long)]
    mode_names: Option<String>,
    /// fx,fy,cx,cy of the images (default: the TUM benchmark's ROS default 525,525,319.5,239.5,
    /// accepted for 640x480 images only).
    #[arg(long)]
    intrinsics: Option<String>,
    /// The lens distortion k1,k2,p1,p2,k3 (plumb_bob; TUM's d0-d4: the freiburg1 and
    /// freiburg2 images are not rectified): each image is rectified into the pinhole camera of
    /// --intrinsics.
    #[arg(long, allow_hyphen_values = true)]
    distortion: Option<String>,
    /// Depth PNG units per metre.
    #[arg(long, default_value_t = cotnav_ingest::tum::TUM_DEPTH_FACTOR)]
    depth_factor: f64,
    /// Robot, camera mounting and keyframe choice.
    #[command(flatten)]
    common: Common,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
}

/// Arguments of `cotnav ingest bag`.
#[derive(clap::Args)]
pub struct BagArgs {
    /// The bag.
    bag: PathBuf,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// What the bag holds and the robot that recorded it.
    #[command(flatten)]
    recording: BagRecording,
    /// Replace an existing output folder.
    #[arg(long)]
    force: bool,
}

/// A bag's topics, the robot that recorded it and how keyframes are chosen: what `cotnav
/// ingest bag` and `cotnav run` on a bag are told.
#[derive(clap::Args)]
pub struct BagRecording {
    /// sensor_msgs/Image topic of the colour camera (rgb8, bgr8, rgba8, bgra8, mono8,
    /// bayer_*8, yuv422, yuv422_yuy2, or their 16-bit rgb16, bgr16, rgba16, bgra16, mono16), or
    /// its CompressedImage (JPEG or PNG).
    #[arg(long)]
    rgb: Option<String>,
    /// sensor_msgs/Image topic of the depth registered to it (16UC1 mm or 32FC1 m), or a
    /// CompressedImage topic (compressedDepth or 16-bit PNG).
    #[arg(long, conflicts_with = "depth_from_cloud")]
    depth: Option<String>,
    /// sensor_msgs/PointCloud2 topic of a LiDAR instead of --depth: each keyframe's nearest
    /// scan is projected into the camera (sparse depth); the scans make the cloud.
    #[arg(long)]
    depth_from_cloud: Option<String>,
    /// camera_T_lidar of --depth-from-cloud, the LiDAR's frame in the camera's optical frame
    /// (x right, y down, z forward): x,y,z,qx,qy,qz,qw (taken from the bag's /tf_static where
    /// not given).
    #[arg(long, allow_hyphen_values = true, requires = "depth_from_cloud")]
    cloud_frame_offset: Option<String>,
    /// The robot's base frame in the bag's frame tree, where a mount is taken from it (default:
    /// the odometry's child_frame_id, or base_link).
    #[arg(long)]
    base_frame: Option<String>,
    /// sensor_msgs/CameraInfo topic of the colour camera.
    #[arg(long)]
    camera_info: Option<String>,
    /// What the images are where the camera info's calibration is not a pinhole camera's
    /// (lens distortion, or P other than K): `raw` as the camera took them (image_raw; rectified
    /// into P's pinhole camera as image_proc does), or `rectified` already (image_rect*; P's
    /// intrinsics).
    #[arg(long)]
    images: Option<CameraImages>,
    /// Take --depth images whose frame_id is not the colour camera's as registered to it all
    /// the same (otherwise refused as a depth camera's own images).
    #[arg(long)]
    registered_depth: bool,
    /// The clock of the images and scans: `header` (header.stamp, when the sensor took them) or
    /// `record` (their record time in the bag, for drivers that leave header.stamp 0).
    #[arg(long, default_value = "header")]
    image_stamps: ImageStamps,
    /// nav_msgs/Odometry or geometry_msgs/PoseStamped topic of the base pose.
    #[arg(long, conflicts_with = "poses")]
    odom: Option<String>,
    /// TUM pose file of the base (RTAB-Map export), instead of --odom.
    #[arg(long)]
    poses: Option<PathBuf>,
    /// sensor_msgs/BatteryState topic.
    #[arg(long, conflicts_with_all = ["voltage", "current"])]
    battery: Option<String>,
    /// std_msgs/Float64 or Float32 topic of a motor driver's voltage, instead of --battery
    /// (repeatable: one per --current, their powers add).
    #[arg(long)]
    voltage: Vec<String>,
    /// std_msgs/Float64 or Float32 topic of the current beside the --voltage of the same place.
    #[arg(long)]
    current: Vec<String>,
    /// Sign of the current of --battery or the --current topics: -1 for sources that report
    /// discharge as negative (ROS's BatteryState convention, many motor drivers).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    current_sign: f64,
    /// Speed over ground: nav_msgs/Odometry (wheel odometry twist) or
    /// geometry_msgs/TwistStamped topic, for power.csv's speed_mps.
    #[arg(long)]
    speed: Option<String>,
    /// Robot, camera mounting and keyframe choice.
    #[command(flatten)]
    common: Common,
    /// A world-frame cloud instead of one fused from the depth: a PLY file (RTAB-Map's
    /// export), or a sensor_msgs/PointCloud2 topic whose last message is taken.
    #[arg(long)]
    cloud: Option<String>,
    /// std_msgs/String (a mode's name) or std_msgs/UInt8 (its index in --mode-names) topic
    /// announcing the locomotion mode: each battery sample takes the last one announced.
    #[arg(long, requires = "mode_names")]
    mode_topic: Option<String>,
    /// The robot's locomotion modes, comma-separated (`drive,crawl`), the first being the one
    /// before any announcement; dataset.toml's [modes] names.
    #[arg(long)]
    mode_names: Option<String>,
}

/// The modes of `--mode-names`.
fn mode_names(list: &str) -> Result<Vec<cotnav_data::mode::Mode>> {
    cotnav_data::mode::parse_modes(list).map_err(|e| anyhow::anyhow!("--mode-names: {e}"))
}

/// The transform `x,y,z,qx,qy,qz,qw` given to `flag`.
fn mounting(flag: &str, text: &str) -> Result<Mounting> {
    let v: [f64; 7] = numbers(text, f64::is_finite)
        .with_context(|| format!("{flag} `{text}`: expected x,y,z,qx,qy,qz,qw"))?;
    let norm = v[3..].iter().map(|q| q * q).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        bail!("{flag}: the quaternion has norm {norm:.4}; expected a unit quaternion");
    }
    Ok(Mounting {
        translation: [v[0], v[1], v[2]],
        quaternion_xyzw: [v[3], v[4], v[5], v[6]],
    })
}

/// Runs `cotnav ingest`.
pub fn run(ingest: Ingest) -> Result<()> {
    match ingest {
        Ingest::Bag(args) => bag(*args),
        Ingest::Tum(args) => tum(*args),
    }
}

/// The five numbers of `--distortion`.
fn plumb_bob(text: &str) -> Result<Distortion> {
    numbers(text, f64::is_finite)
        .map(Distortion::PlumbBob)
        .with_context(|| {
            format!("--distortion `{text}`: expected five numbers k1,k2,p1,p2,k3 (plumb_bob)")
        })
}

/// The four numbers of `--intrinsics`.
fn intrinsics(text: &str) -> Result<[f64; 4]> {
    numbers(text, |x| x.is_finite() && x > 0.0).with_context(|| {
        format!("--intrinsics `{text}`: expected four positive numbers fx,fy,cx,cy (pixels)")
    })
}

/// The `N` comma-separated numbers of `text`, each passing `valid`.
fn numbers<const N: usize>(text: &str, valid: fn(f64) -> bool) -> Option<[f64; N]> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()?;
    let v: [f64; N] = v.try_into().ok()?;
    v.iter().all(|&x| valid(x)).then_some(v)
}

fn tum(args: TumArgs) -> Result<()> {
    if !(args.depth_factor.is_finite() && args.depth_factor > 0.0) {
        bail!(
            "--depth-factor {}; expected a positive number of depth PNG units per metre",
            args.depth_factor
        );
    }
    let options = TumOptions {
        power: args.power.clone(),
        intrinsics: args.intrinsics.as_deref().map(intrinsics).transpose()?,
        distortion: args.distortion.as_deref().map(plumb_bob).transpose()?,
        depth_factor: args.depth_factor,
        base_t_camera: args.common.base_t_camera()?,
        robot: args.common.robot()?,
        rules: args.common.rules(IMAGE_GAP_S)?,
        min_depth_m: args.common.min_depth,
        max_depth_m: args.common.max_depth,
        modes: args
            .mode_names
            .as_deref()
            .map(mode_names)
            .transpose()?
            .unwrap_or_default(),
    };
    let summary = ingest_tum(&args.dir, &args.out, &options, args.force)?;
    println!(
        "wrote {}: {} keyframes from {}",
        args.out.display(),
        summary.keyframes,
        args.dir.display()
    );
    report(&summary);
    Ok(())
}

fn report(summary: &cotnav_ingest::bag_ingest::IngestSummary) {
    for (source, n) in &summary.messages {
        println!("  read {n} entries of {source}");
    }
    for (why, n) in &summary.skipped {
        println!("  skipped {n} RGB frames: {why}");
    }
    for (what, n) in &summary.repeated {
        println!("  dropped {n} {what} repeating the stamp of the one before");
    }
    for chain in &summary.mounts_from_tf {
        println!("  mounted from the bag's frame tree: {chain}");
    }
    if let Some(shift) = summary.rectified_shift_px {
        println!("  rectified the images into a pinhole camera (pixels moved by up to {shift:.1})");
    }
}

/// The battery's source: `--battery`, or the `--voltage` / `--current` pairs.
fn power_source(args: &BagRecording) -> Result<PowerSource> {
    if args.current_sign != 1.0 && args.current_sign != -1.0 {
        bail!("--current-sign {}; expected 1 or -1", args.current_sign);
    }
    if let Some(topic) = &args.battery {
        return Ok(PowerSource::Battery(topic.clone()));
    }
    if args.voltage.len() != args.current.len() {
        bail!(
            "{} --voltage and {} --current topics; expected one --current beside each --voltage",
            args.voltage.len(),
            args.current.len()
        );
    }
    Ok(PowerSource::Topics(
        args.voltage
            .iter()
            .cloned()
            .zip(args.current.iter().cloned())
            .collect(),
    ))
}

/// The depth's source: `--depth`, or `--depth-from-cloud` with `--cloud-frame-offset`.
fn depth_input(args: &BagRecording) -> Result<DepthInput> {
    match (
        &args.depth,
        &args.depth_from_cloud,
        &args.cloud_frame_offset,
    ) {
        (Some(topic), _, _) => Ok(DepthInput::Image(topic.clone())),
        (None, Some(topic), offset) => Ok(DepthInput::Cloud {
            topic: topic.clone(),
            camera_t_lidar: offset
                .as_deref()
                .map(|o| mounting("--cloud-frame-offset", o).map(|m| m.pose()))
                .transpose()?,
        }),
        _ => bail!("give --depth TOPIC, or --depth-from-cloud TOPIC"),
    }
}

impl BagRecording {
    /// The ingest options these flags give.
    fn options(&self) -> Result<BagOptions> {
        let missing: Vec<&str> = [
            (self.rgb.is_none(), "--rgb TOPIC"),
            (self.camera_info.is_none(), "--camera-info TOPIC"),
            (
                self.depth.is_none() && self.depth_from_cloud.is_none(),
                "--depth TOPIC or --depth-from-cloud TOPIC",
            ),
            (
                self.odom.is_none() && self.poses.is_none(),
                "--odom TOPIC or --poses TUM.txt",
            ),
            (
                self.battery.is_none() && self.voltage.is_empty() && self.current.is_empty(),
                "--battery TOPIC or --voltage/--current TOPIC pairs",
            ),
            (self.common.robot.is_none(), "--robot FILE.toml"),
        ]
        .into_iter()
        .filter_map(|(absent, flag)| absent.then_some(flag))
        .collect();
        if !missing.is_empty() {
            bail!("a bag needs {}", missing.join(", "));
        }
        let depth = depth_input(self)?;
        let gap = match depth {
            DepthInput::Image(_) => IMAGE_GAP_S,
            DepthInput::Cloud { .. } => SCAN_GAP_S,
        };
        Ok(BagOptions {
            rgb: self.rgb.clone().unwrap_or_default(),
            depth,
            camera_info: self.camera_info.clone().unwrap_or_default(),
            poses: match (&self.odom, &self.poses) {
                (Some(topic), _) => PoseSource::Topic(topic.clone()),
                (None, Some(file)) => PoseSource::Tum(file.clone()),
                (None, None) => bail!("give --odom TOPIC or --poses TUM.txt"),
            },
            power: power_source(self)?,
            current_sign: self.current_sign,
            speed: self.speed.clone(),
            rules: self.common.rules(gap)?,
            base_t_camera: self
                .common
                .base_frame_offset
                .as_deref()
                .map(|o| mounting("--base-frame-offset", o))
                .transpose()?,
            base_frame: self.base_frame.clone(),
            robot: self.common.robot()?,
            min_depth_m: self.common.min_depth,
            max_depth_m: self.common.max_depth,
            cloud: self.cloud.as_ref().map(|c| {
                if c.starts_with('/') && !std::path::Path::new(c).is_file() {
                    CloudSource::Topic(c.clone())
                } else {
                    CloudSource::File(PathBuf::from(c))
                }
            }),
            mode: match (&self.mode_topic, &self.mode_names) {
                (Some(topic), Some(names)) => Some(ModeTopic {
                    topic: topic.clone(),
                    names: mode_names(names)?,
                }),
                (None, Some(_)) => {
                    bail!("--mode-names needs --mode-topic TOPIC to read the modes from")
                }
                _ => None,
            },
            registered_depth: self.registered_depth,
            image_stamps: self.image_stamps,
            images: self.images,
        })
    }

    /// Whether any topic or robot flag was given (a bag's flags on a command that also takes a
    /// dataset).
    pub fn given(&self) -> bool {
        self.rgb.is_some()
            || self.depth.is_some()
            || self.depth_from_cloud.is_some()
            || self.camera_info.is_some()
            || self.images.is_some()
            || self.registered_depth
            || self.image_stamps == ImageStamps::Record
            || self.odom.is_some()
            || self.poses.is_some()
            || self.battery.is_some()
            || !self.voltage.is_empty()
            || !self.current.is_empty()
            || self.speed.is_some()
            || self.cloud.is_some()
            || self.mode_topic.is_some()
            || self.common.robot.is_some()
            || self.common.base_frame_offset.is_some()
            || self.base_frame.is_some()
    }

    /// Ingests `bag` into the dataset folder `out` (replacing one cotnav wrote if `force`),
    /// with a spinner naming the stage; prints what was read.
    pub fn ingest(&self, bag: &Path, out: &Path, force: bool) -> Result<()> {
        let options = self.options()?;
        let bar = ProgressBar::new_spinner().with_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"),
        );
        let started = Instant::now();
        let summary = ingest_bag(bag, out, &options, force, &|stage| {
            bar.set_message(stage.to_string())
        })?;
        bar.finish_and_clear();
        let seconds = started.elapsed().as_secs_f64();
        println!(
            "read {}: {} keyframes ({:.1} MB in {seconds:.1} s = {:.1} MB/s)",
            bag.display(),
            summary.keyframes,
            summary.bytes as f64 / 1e6,
            summary.bytes as f64 / 1e6 / seconds
        );
        report(&summary);
        Ok(())
    }
}

fn bag(args: BagArgs) -> Result<()> {
    args.recording.ingest(&args.bag, &args.out, args.force)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
