//! `cotnav ingest bag`: a ROS1 or ROS2 recording (RGB, depth or a LiDAR, camera info, odometry
//! or poses, battery) into a dataset v1 folder. Two passes over the bag: the first reads stamps,
//! poses, battery and camera info and picks keyframes (RTAB-Map style: every
//! `keyframe_distance` metres or `keyframe_angle` degrees of camera motion, with a depth image
//! or scan within `max_gap_s`); the second decodes only the keyframes' images (and, for depth
//! from a LiDAR, every scan, fused into the cloud). The folder is staged and renamed when
//! complete.

use super::colour::ColourEncoding;
use super::compressed_depth::{CompressedDepth, CompressedDepthError, CompressedDepthFormat};
use super::frames::{frame, FrameTree};
use super::keyframes::{
    none_chosen, pose_at, pose_of, read_tum, select, sort_by_stamp, KeyframeRules,
};
use super::lidar_depth::{project_scan, world_points};
use super::msg_def::{Definitions, FieldPath};
use super::output::{check_camera, commit_dataset, stage};
use super::recording::Recording;
use super::rectify::{CalibratedCamera, Distortion, Intrinsics, Rectification};
use super::ros_msgs::{self, DecodeError};
use cotnav_data::camera::{Camera, Mounting};
use cotnav_data::cloud::PointCloud;
use cotnav_data::dataset::Dataset;
use cotnav_data::error::{DataError, Result};
use cotnav_data::fusion::{keyframe_voxels, CloudFusion};
use cotnav_data::images::{write_gray16, write_rgb, Gray16Image, RgbImage};
use cotnav_data::names::UnknownName;
use cotnav_data::pose::Pose;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::{DatasetSpec, DepthInfo, Robot, FORMAT_VERSION};
use cotnav_data::trajectory::TrajectorySample;
use nalgebra::Matrix3;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Where the robot's poses come from.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseSource {
    /// nav_msgs/Odometry or geometry_msgs/PoseStamped messages on a topic (world_T_base).
    Topic(String),
    /// A TUM file `timestamp tx ty tz qx qy qz qw` of world_T_base (RTAB-Map's export).
    Tum(PathBuf),
}

/// Where a given cloud comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum CloudSource {
    /// A PLY file (RTAB-Map's export).
    File(PathBuf),
    /// The last sensor_msgs/PointCloud2 on a topic (e.g. RTAB-Map's `cloud_map`), in the world
    /// frame.
    Topic(String),
}

/// Where the keyframes' depth comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum DepthInput {
    /// sensor_msgs/Image (16UC1 millimetres or 32FC1 metres) or CompressedImage
    /// (compressedDepth or a 16-bit PNG) registered to the RGB.
    Image(String),
    /// sensor_msgs/PointCloud2 scans of a LiDAR, each keyframe's nearest in time projected into
    /// the camera ([`crate::lidar_depth`]); the scans, fused, make the cloud.
    Cloud {
        /// The scans' topic.
        topic: String,
        /// camera_T_lidar: the LiDAR's frame in the camera's optical frame; `None` takes it
        /// from the recording's frame tree (the scans' frame_id to the camera's).
        camera_t_lidar: Option<Pose>,
    },
}

impl DepthInput {
    /// The topic it is read from.
    pub fn topic(&self) -> &str {
        match self {
            DepthInput::Image(topic) | DepthInput::Cloud { topic, .. } => topic,
        }
    }
}

/// Voxel size of the cloud fused from LiDAR scans.
const LIDAR_VOXEL_M: f64 = 0.05;

/// Where the battery's voltage and current come from.
#[derive(Debug, Clone, PartialEq)]
pub enum PowerSource {
    /// sensor_msgs/BatteryState messages on a topic.
    Battery(String),
    /// Plain std_msgs/Float32 or Float64 topics, one (voltage, current) pair per motor driver
    /// (a Warthog's two drives): their powers V·I add. Samples are aligned on the first pair's
    /// current stamps by the nearest sample of each other topic; a message without a header is
    /// stamped with its record time in the bag.
    Topics(Vec<(String, String)>),
}

/// What to read from the bag and how to make keyframes.
#[derive(Debug, Clone)]
pub struct BagOptions {
    /// The colour camera: sensor_msgs/Image of any [`crate::colour::ColourEncoding`], or CompressedImage.
    pub rgb: String,
    /// The depth: registered images, or a LiDAR's scans.
    pub depth: DepthInput,
    /// sensor_msgs/CameraInfo of the RGB camera.
    pub camera_info: String,
    /// The robot's poses.
    pub poses: PoseSource,
    /// The battery's voltage and current.
    pub power: PowerSource,
    /// +1, or -1 for sources that report discharge as negative (ROS's BatteryState convention,
    /// many motor drivers): power.csv's current is positive while drawing power.
    pub current_sign: f64,
    /// Speed over ground for power.csv's speed_mps: nav_msgs/Odometry (its twist) or
    /// geometry_msgs/TwistStamped, interpolated to the battery stamps.
    pub speed: Option<String>,
    /// Keyframe choice.
    pub rules: KeyframeRules,
    /// The camera's optical frame on the base (base_T_camera); `None` takes it from the
    /// recording's frame tree (`/tf_static`, `/tf`): the chain from the base frame to the
    /// CameraInfo's frame_id.
    pub base_t_camera: Option<Mounting>,
    /// The robot's base frame in the frame tree; `None` takes the odometry's child_frame_id, or
    /// `base_link` (REP-105's name) for poses of another source.
    pub base_frame: Option<String>,
    /// The robot's body for `dataset.toml`.
    pub robot: Robot,
    /// Valid depth range (m).
    pub min_depth_m: f64,
    /// Valid depth range (m).
    pub max_depth_m: f64,
    /// A world-frame cloud to use instead of fusing the keyframes' depth.
    pub cloud: Option<CloudSource>,
    /// The topic announcing the locomotion mode, read through the robot's modes.
    pub mode: Option<ModeTopic>,
    /// What the images are where the camera info's calibration is not a pinhole camera's;
    /// `None` is refused for such a calibration.
    pub images: Option<CameraImages>,
    /// Whether depth images in another frame than the colour camera's are registered to it all
    /// the same (otherwise they are refused: the depth camera's own images).
    pub registered_depth: bool,
    /// Which clock stamps the images and scans.
    pub image_stamps: ImageStamps,
}

/// Where an image's (or a scan's) time comes from: `header` or `record`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ImageStamps {
    /// Its header.stamp: when the sensor took it.
    #[default]
    Header,
    /// Its record time in the bag, for drivers that do not stamp their images (every header
    /// stamp 0, or one value).
    Record,
}

/// What a recording's colour and depth images are, where its CameraInfo's calibration (lens
/// distortion, or a rectified camera P other than K) moves pixels: `raw` or `rectified`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraImages {
    /// As the camera took them (`image_raw`): cotnav rectifies them into P's pinhole camera, as
    /// image_proc does.
    Raw,
    /// Already rectified (`image_rect`, `image_rect_color`): taken as they are, with P's
    /// intrinsics.
    Rectified,
}

impl std::str::FromStr for CameraImages {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "raw" => Ok(CameraImages::Raw),
            "rectified" => Ok(CameraImages::Rectified),
            other => Err(UnknownName {
                what: "kind of images",
                given: other.into(),
                expected: "raw or rectified",
            }),
        }
    }
}

impl std::str::FromStr for ImageStamps {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "header" => Ok(ImageStamps::Header),
            "record" => Ok(ImageStamps::Record),
            other => Err(UnknownName {
                what: "image clock",
                given: other.into(),
                expected: "header or record",
            }),
        }
    }
}

/// How far, in pixels, a calibration may move pixels before its images must be said raw or
/// rectified: below it they are the pinhole camera's K as they are.
pub const PINHOLE_SHIFT_PX: f64 = 0.5;

/// Where a recording says which locomotion mode the robot is in: a std_msgs/String topic naming
/// the mode, or a std_msgs/UInt8 topic giving its index in `names`; each battery sample takes
/// the mode last announced (the first mode before any).
#[derive(Debug, Clone, PartialEq)]
pub struct ModeTopic {
    /// The topic.
    pub topic: String,
    /// The robot's modes in order, the first being the one before any message.
    pub names: Vec<cotnav_data::mode::Mode>,
}

/// What an ingest read, kept and skipped.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct IngestSummary {
    /// Messages per topic read.
    pub messages: BTreeMap<String, u64>,
    /// Keyframes written.
    pub keyframes: usize,
    /// RGB frames not made keyframes, by reason.
    pub skipped: BTreeMap<String, u64>,
    /// Samples dropped for repeating an earlier sample's stamp, by what they were (`poses`,
    /// `battery samples`); only those with some.
    pub repeated: BTreeMap<String, u64>,
    /// Bag size in bytes.
    pub bytes: u64,
    /// The largest shift in pixels of the rectification applied to raw images, if any.
    pub rectified_shift_px: Option<f64>,
    /// The frame-tree chains the mounts were taken from (`base_link -> camera_optical_frame`),
    /// where they were not given.
    pub mounts_from_tf: Vec<String>,
}

const IMAGE: &str = "sensor_msgs/Image";
const COMPRESSED_IMAGE: &str = "sensor_msgs/CompressedImage";
const CAMERA_INFO: &str = "sensor_msgs/CameraInfo";
const ODOMETRY: &str = "nav_msgs/Odometry";
const POSE_STAMPED: &str = "geometry_msgs/PoseStamped";
const BATTERY: &str = "sensor_msgs/BatteryState";
const FLOAT32: &str = "std_msgs/Float32";
const FLOAT64: &str = "std_msgs/Float64";
const TWIST_STAMPED: &str = "geometry_msgs/TwistStamped";
const POINT_CLOUD2: &str = "sensor_msgs/PointCloud2";
const STRING: &str = "std_msgs/String";
const UINT8: &str = "std_msgs/UInt8";
const TF_MESSAGE: &str = "tf2_msgs/TFMessage";
const TF_MESSAGE_ROS1: &str = "tf/tfMessage";

fn decode_error(path: &Path, topic: &str, e: DecodeError) -> DataError {
    DataError::format(path, format!("topic {topic}"), e.to_string())
}

/// First-pass findings.
#[derive(Default)]
struct Scan {
    rgb_stamps: Vec<f64>,
    depth_stamps: Vec<f64>,
    info: Option<ros_msgs::CameraInfoMsg>,
    trajectory: Vec<TrajectorySample>,
    power: Vec<PowerSample>,
    speeds: Vec<(f64, f64)>,
    cloud: Option<cotnav_data::cloud::PointCloud>,
    /// (record time, value) per plain voltage or current topic.
    plain: BTreeMap<String, Vec<(f64, f64)>>,
    /// (record time, index into the modes) per mode message.
    mode_changes: Vec<(f64, usize)>,
    /// BatteryState messages without a measured voltage or current (NaN: what the battery
    /// does not measure, by ROS's convention), left out of `power`.
    unmeasured_battery: u64,
    /// The transforms of every TFMessage topic.
    frames: FrameTree,
    /// The odometry's child_frame_id (its first message's).
    odometry_frame: Option<String>,
    /// The LiDAR scans' frame_id (the first scan's).
    lidar_frame: Option<String>,
    /// The depth images' frame_id (the first image's).
    depth_frame: Option<String>,
}

/// Ingests the bag at `path` into a dataset folder `out` (replacing it only if `replace`).
pub fn ingest_bag(
    path: &Path,
    out: &Path,
    options: &BagOptions,
    replace: bool,
    tick: &dyn Fn(&str),
) -> Result<IngestSummary> {
    let bag = Recording::open(path)?;
    let wire = bag.wire();
    let topics = bag.topics()?;
    let pose_topic = match &options.poses {
        PoseSource::Topic(t) => Some(t.clone()),
        PoseSource::Tum(_) => None,
    };
    // Each topic with the flag that named it, so a message points at the flag to change.
    let depth_topic = options.depth.topic().to_string();
    let lidar_depth = matches!(options.depth, DepthInput::Cloud { .. });
    let mut wanted = vec![
        ("--rgb", &options.rgb, vec![IMAGE, COMPRESSED_IMAGE]),
        if lidar_depth {
            ("--depth-from-cloud", &depth_topic, vec![POINT_CLOUD2])
        } else {
            ("--depth", &depth_topic, vec![IMAGE, COMPRESSED_IMAGE])
        },
        ("--camera-info", &options.camera_info, vec![CAMERA_INFO]),
    ];
    let pairs: &[(String, String)] = match &options.power {
        PowerSource::Battery(topic) => {
            wanted.push(("--battery", topic, vec![BATTERY]));
            &[]
        }
        PowerSource::Topics(pairs) => pairs,
    };
    let selectors: Vec<Selector> = pairs
        .iter()
        .flat_map(|(v, i)| [Selector::new("--voltage", v), Selector::new("--current", i)])
        .collect();
    for s in &selectors {
        // A field of a message may be of any type; its definition says below.
        let types = match s.field {
            None => vec![FLOAT64, FLOAT32],
            Some(_) => vec![],
        };
        wanted.push((s.flag, &s.topic, types));
    }
    if let Some(t) = &pose_topic {
        wanted.push(("--odom", t, vec![ODOMETRY, POSE_STAMPED]));
    }
    if let Some(t) = &options.speed {
        wanted.push(("--speed", t, vec![ODOMETRY, TWIST_STAMPED]));
    }
    if let Some(m) = &options.mode {
        wanted.push(("--mode-topic", &m.topic, vec![STRING, UINT8]));
    }
    let cloud_topic = match &options.cloud {
        Some(CloudSource::Topic(t)) => Some(t.clone()),
        _ => None,
    };
    if let Some(t) = &cloud_topic {
        wanted.push(("--cloud", t, vec![POINT_CLOUD2]));
    }
    for (flag, topic, types) in &wanted {
        match topics.get(topic.as_str()) {
            None => {
                let have: Vec<String> = topics
                    .iter()
                    .map(|(t, v)| format!("{t} ({})", v.msgtype))
                    .collect();
                return Err(DataError::format(
                    path,
                    format!("{flag} {topic}"),
                    format!("no such topic in the bag; it has {}", have.join(", ")),
                ));
            }
            Some(found) if !types.is_empty() && !types.contains(&found.msgtype.as_str()) => {
                return Err(DataError::format(
                    path,
                    format!("{flag} {topic}"),
                    format!(
                        "the topic is a {}; {flag} expects a {} topic",
                        found.msgtype,
                        types.join(" or ")
                    ),
                ));
            }
            Some(_) => {}
        }
    }
    let fields = field_decoders(path, &bag, &topics, &selectors)?;
    let mut summary = IngestSummary {
        messages: topics
            .iter()
            .map(|(t, v)| (t.clone(), v.messages))
            .collect(),
        bytes: bag.bytes(),
        ..IngestSummary::default()
    };
    tick("scanning");
    let mut scan = Scan::default();
    for (voltage, current) in pairs {
        scan.plain.insert(voltage.clone(), Vec::new());
        scan.plain.insert(current.clone(), Vec::new());
    }
    bag.for_each(&mut |topic, msgtype, time, data| {
        let fail = |e| decode_error(path, topic, e);
        let stamp_of = |data| -> Result<f64> {
            Ok(if msgtype == COMPRESSED_IMAGE {
                ros_msgs::compressed_image(data, wire).map_err(fail)?.stamp
            } else {
                ros_msgs::image(data, wire).map_err(fail)?.stamp
            })
        };
        let by_record = options.image_stamps == ImageStamps::Record;
        if topic == options.rgb {
            scan.rgb_stamps.push(if by_record { time } else { stamp_of(data)? });
        } else if topic == depth_topic {
            scan.depth_stamps.push(if lidar_depth {
                if scan.lidar_frame.is_none() {
                    scan.lidar_frame =
                        Some(ros_msgs::header_frame_id(data, POINT_CLOUD2, wire).map_err(fail)?);
                }
                if by_record {
                    time
                } else {
                    ros_msgs::cloud_stamp(data, wire).map_err(fail)?
                }
            } else {
                if scan.depth_frame.is_none() {
                    let kind = if msgtype == COMPRESSED_IMAGE {
                        COMPRESSED_IMAGE
                    } else {
                        IMAGE
                    };
                    scan.depth_frame =
                        Some(ros_msgs::header_frame_id(data, kind, wire).map_err(fail)?);
                }
                if by_record {
                    time
                } else {
                    stamp_of(data)?
                }
            });
        } else if msgtype == TF_MESSAGE || msgtype == TF_MESSAGE_ROS1 {
            let fixed = topic.ends_with("tf_static");
            for t in ros_msgs::tf_message(data, wire).map_err(fail)? {
                let pose = pose_of(t.translation, t.rotation).map_err(|why| {
                    DataError::format(
                        path,
                        format!("topic {topic}: transform {} -> {}", t.parent, t.child),
                        why,
                    )
                })?;
                scan.frames.add(&t.parent, &t.child, pose, fixed);
            }
        } else if topic == options.camera_info && scan.info.is_none() {
            scan.info = Some(ros_msgs::camera_info(data, wire).map_err(fail)?);
        } else if Some(topic) == pose_topic.as_deref() {
            if msgtype == ODOMETRY && scan.odometry_frame.is_none() {
                scan.odometry_frame =
                    Some(ros_msgs::odometry_child_frame(data, wire).map_err(fail)?);
            }
            let msg = if msgtype == ODOMETRY {
                ros_msgs::odometry(data, wire)
            } else {
                ros_msgs::pose_stamped(data, wire)
            }
            .map_err(fail)?;
            let world_t_base = pose_of(msg.position, msg.orientation).map_err(|why| {
                DataError::format(
                    path,
                    format!("topic {topic}, message stamped {} s", msg.stamp),
                    why,
                )
            })?;
            scan.trajectory.push(TrajectorySample {
                timestamp: msg.stamp,
                world_t_base,
            });
        }
        if Some(topic) == cloud_topic.as_deref() {
            scan.cloud = Some(ros_msgs::point_cloud2(data, wire).map_err(fail)?);
        }
        if Some(topic) == options.speed.as_deref() {
            let msg = if msgtype == ODOMETRY {
                ros_msgs::odometry_speed(data, wire)
            } else {
                ros_msgs::twist_speed(data, wire)
            }
            .map_err(fail)?;
            scan.speeds.push((msg.stamp, msg.speed));
        }
        if let Some(m) = options.mode.as_ref().filter(|m| m.topic == topic) {
            let message = ros_msgs::mode_message(data, wire, msgtype == STRING).map_err(fail)?;
            let index = match &message {
                ros_msgs::ModeMsg::Name(name) => m.names.iter().position(|n| n.as_str() == name),
                ros_msgs::ModeMsg::Index(i) => Some(usize::from(*i)).filter(|&i| i < m.names.len()),
            };
            let Some(index) = index else {
                return Err(DataError::format(
                    path,
                    format!("--mode-topic {topic} at {time} s"),
                    format!(
                        "{message:?} is no mode of --mode-names ({}); expected one of their names (String) or an index below {} (UInt8)",
                        crate::modes::join(&m.names),
                        m.names.len()
                    ),
                ));
            };
            scan.mode_changes.push((time, index));
        }
        if let PowerSource::Battery(battery) = &options.power {
            if topic == battery {
                let msg = ros_msgs::battery_state(data, wire).map_err(fail)?;
                if msg.voltage.is_finite() && msg.current.is_finite() {
                    scan.power.push(PowerSample {
                        timestamp: msg.stamp,
                        voltage_v: msg.voltage as f64,
                        current_a: options.current_sign * msg.current as f64,
                        speed_mps: None,
                        mode: None,
                    });
                } else {
                    scan.unmeasured_battery += 1;
                }
            }
        }
        for (s, field) in selectors.iter().zip(&fields) {
            if s.topic != topic {
                continue;
            }
            let (value, at) = match field {
                Some((defs, at)) => {
                    let (value, stamp) =
                        ros_msgs::numeric_field(data, wire, defs, at).map_err(fail)?;
                    (value, stamp.unwrap_or(time))
                }
                None => (
                    ros_msgs::float(data, wire, msgtype == FLOAT64).map_err(fail)?,
                    time,
                ),
            };
            if value.is_finite() {
                scan.plain
                    .get_mut(&s.given)
                    .expect("one series per selector")
                    .push((at, value));
            }
        }
        Ok(())
    })?;
    if let PoseSource::Tum(file) = &options.poses {
        scan.trajectory = read_tum(file)?;
    }
    let repeated_poses = sort_by_stamp(&mut scan.trajectory, |s| s.timestamp);
    match &options.power {
        PowerSource::Topics(pairs) => {
            scan.power = plain_power(path, pairs, options.current_sign, &mut scan.plain)?;
        }
        PowerSource::Battery(topic) if scan.power.is_empty() => {
            let unmeasured = scan.unmeasured_battery;
            let read = scan.power.len() as u64 + unmeasured;
            return Err(DataError::format(
                path,
                format!("topic {topic}"),
                format!(
                    "BatteryState messages with a measured voltage and current; {unmeasured} of \
                     {read} have a NaN voltage or current (what the battery does not measure): \
                     give the motor drivers' or power monitor's --voltage and --current topics"
                ),
            ));
        }
        PowerSource::Battery(_) => {}
    }
    let drawing_negative = scan.power.iter().filter(|p| p.current_a < 0.0).count();
    if drawing_negative > 0 {
        let topics = match &options.power {
            PowerSource::Battery(topic) => topic.clone(),
            PowerSource::Topics(pairs) => pairs
                .iter()
                .map(|p| p.1.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        };
        return Err(DataError::format(
            path,
            format!("topic {topics}"),
            format!(
                "currents >= 0 while drawing power; {drawing_negative} of {} samples are negative (with --current-sign {}): pass --current-sign {} if the source reports discharge as negative, as ROS's BatteryState does",
                scan.power.len(),
                options.current_sign,
                -options.current_sign
            ),
        ));
    }
    let repeated_power = sort_by_stamp(&mut scan.power, |p| p.timestamp);
    summary.repeated = repeated_counts(repeated_poses, repeated_power);
    if let Some(topic) = &options.speed {
        scan.speeds.sort_by(|a, b| a.0.total_cmp(&b.0));
        if scan.speeds.is_empty() {
            return Err(DataError::format(
                path,
                format!("topic {topic}"),
                "at least one speed message",
            ));
        }
        for p in &mut scan.power {
            p.speed_mps = Some(speed_at(&scan.speeds, p.timestamp));
        }
    }
    if let Some(m) = &options.mode {
        scan.mode_changes.sort_by(|a, b| a.0.total_cmp(&b.0));
        crate::modes::apply_mode_changes(&mut scan.power, &scan.mode_changes, &m.names);
    }
    let info = scan.info.take().ok_or_else(|| {
        DataError::format(
            path,
            format!("topic {}", options.camera_info),
            "at least one CameraInfo message",
        )
    })?;
    let info_field = format!("topic {}", options.camera_info);
    let calibrated = calibrated_camera(path, &info_field, &info)?;
    let shift = calibrated.largest_shift_px();
    let (intrinsics, rectification) = match options.images {
        // A K of zeros (uncalibrated) gives NaN, and is refused by check_camera below.
        None if shift.is_nan() || shift <= PINHOLE_SHIFT_PX => (calibrated.k, None),
        None => {
            return Err(DataError::format(
                path,
                info_field,
                format!(
                    "a pinhole calibration, or --images raw|rectified: its calibration \
                     (distortion_model `{}`, D = {:?}, P {}) moves pixels by up to {shift:.1} \
                     px; pass --images raw if the images are as the camera took them \
                     (image_raw: cotnav rectifies them into P's pinhole camera, as image_proc \
                     does) or --images rectified if they are rectified already (image_rect, \
                     image_rect_color: P's intrinsics)",
                    info.distortion_model,
                    info.d,
                    if calibrated.p == calibrated.k {
                        "= K"
                    } else {
                        "other than K"
                    },
                ),
            ));
        }
        Some(CameraImages::Raw) => (calibrated.p, Some(Rectification::new(&calibrated))),
        Some(CameraImages::Rectified) => (calibrated.p, None),
    };
    check_registered(path, options, &info, &scan)?;
    if options.image_stamps == ImageStamps::Header {
        for (flag, topic, stamps) in [
            ("--rgb", &options.rgb, &scan.rgb_stamps),
            (
                if lidar_depth {
                    "--depth-from-cloud"
                } else {
                    "--depth"
                },
                &depth_topic,
                &scan.depth_stamps,
            ),
        ] {
            if stamps.len() > 1 && stamps.iter().all(|&t| t == stamps[0]) {
                return Err(DataError::format(
                    path,
                    format!("{flag} {topic}"),
                    format!(
                        "header stamps that tell its {} messages apart, found every one {} s (a \
                         driver that does not stamp them): pass --image-stamps record to stamp \
                         them by their record time in the bag",
                        stamps.len(),
                        stamps[0]
                    ),
                ));
            }
        }
    }
    let mounts = mounts(path, options, &info, &scan)?;
    summary.mounts_from_tf = mounts.from_tf.clone();
    let camera = Camera {
        width: info.width,
        height: info.height,
        fx: intrinsics.fx,
        fy: intrinsics.fy,
        cx: intrinsics.cx,
        cy: intrinsics.cy,
        depth_scale: 0.001,
        min_depth_m: options.min_depth_m,
        max_depth_m: options.max_depth_m,
        base_t_camera: mounts.base_t_camera,
    };
    check_camera(
        path,
        &format!("topic {}", options.camera_info),
        "K = [fx 0 cx; 0 fy cy; 0 0 1] and the image size of its CameraInfo: a camera never \
         calibrated publishes K all zeros; calibrate it (ROS's camera_calibration) first",
        &camera,
    )?;
    let mount = camera.base_t_camera.pose();
    let (chosen, skipped) = select(
        &scan.rgb_stamps,
        &scan.depth_stamps,
        &scan.trajectory,
        &mount,
        &options.rules,
    );
    summary.skipped = skipped;
    summary.rectified_shift_px = rectification.is_some().then_some(shift);
    if chosen.is_empty() {
        return Err(none_chosen(
            path,
            format!("topics {} and {}", options.rgb, depth_topic),
            &options.rules,
            &summary.skipped,
        ));
    }
    tick("writing keyframes");
    let (staged, keyframes) = stage(out, replace, &chosen)?;
    let root = staged.path().to_path_buf();
    let by_rgb: HashMap<usize, usize> =
        chosen.iter().enumerate().map(|(n, c)| (c.rgb, n)).collect();
    let mut by_depth: HashMap<usize, Vec<usize>> = HashMap::new();
    for (n, c) in chosen.iter().enumerate() {
        by_depth.entry(c.depth).or_default().push(n);
    }
    let mut rgb_images: Vec<Option<RgbImage>> = vec![None; chosen.len()];
    let mut depth_images: Vec<Option<Gray16Image>> = vec![None; chosen.len()];
    let (mut rgb_seen, mut depth_seen) = (0usize, 0usize);
    let mut fusion = CloudFusion::new();
    let mut lidar_fusion = CloudFusion::new();
    // camera_T_lidar and base_T_lidar of depth from a LiDAR.
    let lidar = mounts
        .camera_t_lidar
        .map(|camera_t_lidar| (camera_t_lidar, mount.compose(&camera_t_lidar)));
    let mut lidar_pixels = 0usize;
    let mut flush = |n: usize,
                     rgb: &mut Vec<Option<RgbImage>>,
                     depth: &mut Vec<Option<Gray16Image>>|
     -> Result<()> {
        if let (Some(c), Some(d)) = (rgb[n].as_ref(), depth[n].as_ref()) {
            let k = &keyframes[n];
            write_rgb(&root.join(&k.rgb), c)?;
            write_gray16(&root.join(&k.depth), d)?;
            if !lidar_depth {
                fusion.add(&keyframe_voxels(
                    &camera,
                    &k.world_t_camera,
                    d,
                    c,
                    0.05,
                    (camera.width / 160).max(1),
                ));
            }
            rgb[n] = None;
            depth[n] = None;
        }
        Ok(())
    };
    bag.for_each(&mut |topic, msgtype, _, data| {
        let fail = |e| decode_error(path, topic, e);
        let compressed = msgtype == COMPRESSED_IMAGE;
        if topic == options.rgb {
            let index = rgb_seen;
            rgb_seen += 1;
            if let Some(&n) = by_rgb.get(&index) {
                let image = if compressed {
                    let msg = ros_msgs::compressed_image(data, wire).map_err(fail)?;
                    compressed_rgb(path, topic, &msg, &camera)?
                } else {
                    let msg = ros_msgs::image(data, wire).map_err(fail)?;
                    rgb_image(path, topic, &msg, &camera)?
                };
                rgb_images[n] = Some(match &rectification {
                    Some(map) => map.rgb(&image),
                    None => image,
                });
                flush(n, &mut rgb_images, &mut depth_images)?;
            }
        } else if topic == depth_topic {
            let index = depth_seen;
            depth_seen += 1;
            if let Some((camera_t_lidar, base_t_lidar)) = lidar {
                let grid = ros_msgs::cloud_grid(data, wire).map_err(fail)?;
                // world_T_lidar at the scan's stamp (none where the pose log does not reach
                // it: the scan is then taken where each keyframe's camera is).
                let world_t_lidar =
                    pose_at(&scan.trajectory, grid.stamp).map(|base| base.compose(&base_t_lidar));
                if let Some(world_t_lidar) = &world_t_lidar {
                    lidar_fusion.add_points(world_points(&grid, world_t_lidar), LIDAR_VOXEL_M);
                }
                for &n in by_depth.get(&index).into_iter().flatten() {
                    let moved = match &world_t_lidar {
                        Some(w) => keyframes[n].world_t_camera.inverse().compose(w),
                        None => camera_t_lidar,
                    };
                    let (image, filled) = project_scan(&camera, &moved, &grid);
                    lidar_pixels += filled;
                    depth_images[n] = Some(image);
                    flush(n, &mut rgb_images, &mut depth_images)?;
                }
            } else if let Some(ns) = by_depth.get(&index) {
                let image = if compressed {
                    let msg = ros_msgs::compressed_image(data, wire).map_err(fail)?;
                    compressed_depth(path, topic, &msg, &camera)?
                } else {
                    let msg = ros_msgs::image(data, wire).map_err(fail)?;
                    depth_image(path, topic, &msg, &camera)?
                };
                let image = match &rectification {
                    Some(map) => map.depth(&image),
                    None => image,
                };
                for &n in ns {
                    depth_images[n] = Some(image.clone());
                    flush(n, &mut rgb_images, &mut depth_images)?;
                }
            }
        }
        Ok(())
    })?;
    if lidar_depth && lidar_pixels == 0 {
        return Err(DataError::format(
            path,
            format!("--depth-from-cloud {depth_topic}"),
            "LiDAR points in the camera's view of at least one keyframe; none fell inside the image within the depth range: check --cloud-frame-offset (camera_T_lidar: the LiDAR's frame in the camera's optical frame, x right, y down, z forward)",
        ));
    }
    let dataset = Dataset {
        root: root.clone(),
        spec: DatasetSpec {
            format_version: FORMAT_VERSION,
            robot: options.robot.clone(),
            camera: camera.clone(),
            depth: if lidar_depth {
                DepthInfo::lidar()
            } else {
                DepthInfo::default()
            },
            modes: crate::modes::modes_info(options.mode.as_ref().map_or(&[], |m| &m.names)),
        },
        keyframes,
        trajectory: scan.trajectory,
        power: scan.power,
    };
    let cloud = match (&options.cloud, scan.cloud) {
        (Some(CloudSource::File(file)), _) => PointCloud::read(file)?,
        (Some(CloudSource::Topic(_)), Some(cloud)) => cloud,
        _ if lidar_depth => lidar_fusion.into_cloud(),
        _ => fusion.into_cloud(),
    };
    commit_dataset(staged, &dataset, &cloud)?;
    summary.keyframes = dataset.keyframes.len();
    Ok(summary)
}

/// A `--voltage` or `--current` source: a whole std_msgs/Float32 or Float64 topic, or one
/// numeric field of a message of any type, `TOPIC:FIELD.PATH` (ROS topic names hold no `:`).
struct Selector {
    /// The flag that gave it.
    flag: &'static str,
    /// As given.
    given: String,
    /// The topic.
    topic: String,
    /// The dotted field path, if one.
    field: Option<String>,
}

impl Selector {
    fn new(flag: &'static str, given: &str) -> Self {
        let (topic, field) = match given.split_once(':') {
            Some((topic, field)) => (topic, Some(field.to_string())),
            None => (given, None),
        };
        Selector {
            flag,
            given: given.to_string(),
            topic: topic.to_string(),
            field,
        }
    }
}

/// Per selector, the definition and path of its field, where it names one: read from the
/// bag's message definitions, an error naming the flag where the bag holds none or the field
/// is no number.
fn field_decoders(
    path: &Path,
    bag: &Recording,
    topics: &BTreeMap<String, crate::bag::Topic>,
    selectors: &[Selector],
) -> Result<Vec<Option<(Definitions, FieldPath)>>> {
    let mut definitions = None;
    let mut decoders = Vec::new();
    for s in selectors {
        let Some(field) = &s.field else {
            decoders.push(None);
            continue;
        };
        let msgtype = &topics[&s.topic].msgtype;
        if definitions.is_none() {
            definitions = Some(bag.definitions()?);
        }
        let at = format!("{} {}", s.flag, s.given);
        let text = definitions
            .as_ref()
            .and_then(|d| d.get(msgtype))
            .ok_or_else(|| {
                DataError::format(
                    path,
                    &at,
                    format!("the message definition of {msgtype} to find the field in; the bag holds none (ROS1 bags, MCAP files and rosbag2 SQLite since Iron carry them)"),
                )
            })?;
        let defs = Definitions::parse(msgtype, text)
            .map_err(|e| DataError::format(path, &at, format!("a {msgtype} definition: {e}")))?;
        let located = defs
            .locate(field)
            .map_err(|e| DataError::format(path, &at, e))?;
        decoders.push(Some((defs, located)));
    }
    Ok(decoders)
}

/// Battery samples from plain voltage and current topics: at each stamp of the first pair's
/// current, the power of every pair (its voltage and current each the nearest sample in time,
/// the current times `sign`) added up; written as the first pair's voltage and the current that
/// gives the summed power at it.
fn plain_power(
    path: &Path,
    pairs: &[(String, String)],
    sign: f64,
    samples: &mut BTreeMap<String, Vec<(f64, f64)>>,
) -> Result<Vec<PowerSample>> {
    for (topic, values) in samples.iter_mut() {
        values.sort_by(|a, b| a.0.total_cmp(&b.0));
        if values.is_empty() {
            return Err(DataError::format(
                path,
                format!("topic {topic}"),
                "at least one finite Float32 or Float64 message",
            ));
        }
    }
    let nearest = |topic: &str, t: f64| -> f64 {
        let values = &samples[topic];
        let i = values.partition_point(|v| v.0 < t);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|k| values.get(k))
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .expect("not empty")
            .1
    };
    let (first_voltage, first_current) = &pairs[0];
    Ok(samples[first_current]
        .iter()
        .map(|&(t, _)| {
            let watts: f64 = pairs
                .iter()
                .map(|(v, i)| nearest(v, t) * sign * nearest(i, t))
                .sum();
            let voltage = nearest(first_voltage, t);
            PowerSample {
                timestamp: t,
                voltage_v: voltage,
                current_a: if voltage != 0.0 { watts / voltage } else { 0.0 },
                speed_mps: None,
                mode: None,
            }
        })
        .collect())
}

/// The speed at `t`, linearly interpolated in `speeds` (sorted, not empty), held at the ends.
fn speed_at(speeds: &[(f64, f64)], t: f64) -> f64 {
    let i = speeds.partition_point(|s| s.0 < t);
    match (i.checked_sub(1).map(|j| speeds[j]), speeds.get(i)) {
        (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0),
        (_, Some(b)) => b.1,
        (Some(a), None) => a.1,
        (None, None) => 0.0,
    }
}

/// [`IngestSummary::repeated`] of the poses and battery samples dropped for a repeated stamp.
pub fn repeated_counts(poses: u64, power: u64) -> BTreeMap<String, u64> {
    [("poses", poses), ("battery samples", power)]
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .map(|(what, n)| (what.to_string(), n))
        .collect()
}

/// Which stream an image is of, for what its size must match.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    /// The colour camera's, which the camera info describes.
    Colour,
    /// The depth camera's, which must be registered to the colour camera.
    Depth,
}

/// An error at `topic` of `path` when an image (raw or decoded) is not the camera's size.
fn check_size(
    path: &Path,
    topic: &str,
    stream: Stream,
    (w, h): (u32, u32),
    camera: &Camera,
) -> Result<()> {
    if (w, h) == (camera.width, camera.height) {
        return Ok(());
    }
    let hint = match stream {
        Stream::Colour => "",
        Stream::Depth => {
            ": depth registered to the colour camera, pixel for pixel, is needed (a RealSense \
             publishes it on /camera/aligned_depth_to_color/image_raw), or depth from a LiDAR \
             with --depth-from-cloud"
        }
    };
    Err(DataError::format(
        path,
        format!("topic {topic}"),
        format!(
            "{}x{} images as the camera info says, found {w}x{h}{hint}",
            camera.width, camera.height
        ),
    ))
}

/// A JPEG or PNG sensor_msgs/CompressedImage as RGB. Its colours are standard whatever its
/// format says (`bgr8; jpeg compressed bgr8`): compressed_image_transport converts every colour
/// image to bgr8 for OpenCV's imencode, which writes standard JPEG and PNG colour, so the
/// decoder's RGB is the camera's.
fn compressed_rgb(
    path: &Path,
    topic: &str,
    msg: &ros_msgs::CompressedImageMsg<'_>,
    camera: &Camera,
) -> Result<RgbImage> {
    let image = image::load_from_memory(msg.data).map_err(|e| {
        DataError::format(
            path,
            format!("topic {topic}"),
            format!("a JPEG or PNG image (format `{}`): {e}", msg.format),
        )
    })?;
    check_size(
        path,
        topic,
        Stream::Colour,
        (image.width(), image.height()),
        camera,
    )?;
    Ok(image.into_rgb8())
}

/// Refuses depth images whose frame_id is another camera's than the colour CameraInfo's: a
/// depth camera's own images (RealSense's /camera/depth/image_rect_raw, in
/// camera_depth_optical_frame) are the size of the colour images at some settings and would be
/// taken, pixel for pixel, as registered to them.
fn check_registered(
    path: &Path,
    options: &BagOptions,
    info: &ros_msgs::CameraInfoMsg,
    scan: &Scan,
) -> Result<()> {
    let (depth, colour) = match &scan.depth_frame {
        Some(depth) => (frame(depth), frame(&info.frame_id)),
        None => return Ok(()),
    };
    if options.registered_depth || depth.is_empty() || colour.is_empty() || depth == colour {
        return Ok(());
    }
    Err(DataError::format(
        path,
        format!("--depth {}", options.depth.topic()),
        format!(
            "depth registered to the colour camera (frame `{colour}` of {}), found images in \
             frame `{depth}`: a RealSense publishes registered depth on \
             /camera/aligned_depth_to_color/image_raw; pass --registered-depth if these are \
             registered all the same, or use --depth-from-cloud",
            options.camera_info
        ),
    ))
}

/// The camera's mount on the base and a LiDAR's in the camera, as given or from the frame tree.
struct Mounts {
    /// base_T_camera.
    base_t_camera: Mounting,
    /// camera_T_lidar of depth from a LiDAR.
    camera_t_lidar: Option<Pose>,
    /// The frame-tree chains taken (`from -> to`).
    from_tf: Vec<String>,
}

/// The mounts of `options`, those not given taken from the frame tree of `scan`: the camera's
/// from the base frame to the CameraInfo's frame_id, the LiDAR's from the camera's frame (or the
/// base's, where the camera's mount was given) to the scans' frame_id.
fn mounts(
    path: &Path,
    options: &BagOptions,
    info: &ros_msgs::CameraInfoMsg,
    scan: &Scan,
) -> Result<Mounts> {
    let base_frame = options
        .base_frame
        .clone()
        .or_else(|| scan.odometry_frame.clone().filter(|f| !f.is_empty()))
        .unwrap_or_else(|| "base_link".into());
    let chain = |flag: &str, from: &str, to: &str, what: &str| -> Result<Pose> {
        let bad = |why: String| DataError::format(path, flag, why);
        if scan.frames.is_empty() {
            return Err(bad(format!(
                "a tf2_msgs/TFMessage topic (/tf_static, /tf) in the bag to place {what} on the \
                 robot, found none: give {flag}"
            )));
        }
        if to.is_empty() {
            return Err(bad(format!(
                "{what}'s messages naming their frame (header.frame_id), found it empty: give \
                 {flag}"
            )));
        }
        scan.frames.between(from, to).ok_or_else(|| {
            let frames: Vec<&str> = scan.frames.frames().into_iter().collect();
            bad(format!(
                "a chain of /tf_static or /tf transforms from `{from}` to `{to}` ({what}); the \
                 bag's frame tree has {}: give --base-frame FRAME (the robot's base) or {flag}",
                frames.join(", ")
            ))
        })
    };
    let mut from_tf = Vec::new();
    let base_t_camera = match options.base_t_camera {
        Some(given) => given,
        None => {
            let camera = &info.frame_id;
            let pose = chain("--base-frame-offset", &base_frame, camera, "the camera")?;
            from_tf.push(format!("{base_frame} -> {camera}"));
            Mounting::from_pose(&pose)
        }
    };
    let camera_t_lidar = match &options.depth {
        DepthInput::Image(_) => None,
        DepthInput::Cloud {
            camera_t_lidar: Some(given),
            ..
        } => Some(*given),
        DepthInput::Cloud { .. } => {
            let lidar = scan.lidar_frame.clone().unwrap_or_default();
            // From the camera's frame, or from the base's where the camera's mount was given.
            let (from, camera_t_from) = match options.base_t_camera {
                None => (info.frame_id.as_str(), Pose::identity()),
                Some(given) => (base_frame.as_str(), given.pose().inverse()),
            };
            let from_t_lidar = chain("--cloud-frame-offset", from, &lidar, "the LiDAR")?;
            from_tf.push(format!("{from} -> {lidar}"));
            Some(camera_t_from.compose(&from_t_lidar))
        }
    };
    Ok(Mounts {
        base_t_camera,
        camera_t_lidar,
        from_tf,
    })
}

/// The calibration of a CameraInfo: K, its distortion, and R and P (a driver that leaves them
/// all zeros, as uncalibrated and some monocular ones do, means the identity and K).
fn calibrated_camera(
    path: &Path,
    field: &str,
    info: &ros_msgs::CameraInfoMsg,
) -> Result<CalibratedCamera> {
    let bad = |why: String| DataError::format(path, field, why);
    let distortion = Distortion::from_camera_info(&info.distortion_model, &info.d)
        .map_err(|e| bad(e.to_string()))?;
    let k = Intrinsics {
        fx: info.k[0],
        fy: info.k[4],
        cx: info.k[2],
        cy: info.k[5],
    };
    let r = if info.r.iter().all(|&v| v == 0.0) {
        Matrix3::identity()
    } else {
        Matrix3::from_row_slice(&info.r)
    };
    let orthonormal = (r * r.transpose() - Matrix3::identity()).abs().max() < 1e-6;
    if !(orthonormal && (r.determinant() - 1.0).abs() < 1e-6) {
        return Err(bad(format!(
            "R a rotation (orthonormal, determinant 1), found {:?}",
            info.r
        )));
    }
    let p = if info.p.iter().all(|&v| v == 0.0) {
        k
    } else {
        Intrinsics {
            fx: info.p[0],
            fy: info.p[5],
            cx: info.p[2],
            cy: info.p[6],
        }
    };
    Ok(CalibratedCamera {
        width: info.width,
        height: info.height,
        k,
        distortion,
        r,
        p,
    })
}

/// A compressed depth image as cotnav's 16-bit millimetres: compressed_depth_image_transport's
/// `compressedDepth` (16UC1 millimetres or 32FC1 inverse depth, as PNG or RVL; see
/// [`crate::compressed_depth`]), or a plain 16-bit PNG of millimetres (`png`).
fn compressed_depth(
    path: &Path,
    topic: &str,
    msg: &ros_msgs::CompressedImageMsg<'_>,
    camera: &Camera,
) -> Result<Gray16Image> {
    let bad = |why: String| DataError::format(path, format!("topic {topic}"), why);
    let refused = |e: CompressedDepthError| bad(format!("{e} (format `{}`)", msg.format));
    let Some(format) = CompressedDepthFormat::parse(msg.format).map_err(refused)? else {
        let image = image::load_from_memory_with_format(msg.data, image::ImageFormat::Png)
            .map_err(|e| {
                bad(format!(
                    "a 16-bit PNG depth image (format `{}`): {e}",
                    msg.format
                ))
            })?;
        check_size(
            path,
            topic,
            Stream::Depth,
            (image.width(), image.height()),
            camera,
        )?;
        return match image {
            image::DynamicImage::ImageLuma16(depth) => Ok(depth),
            other => Err(bad(format!(
                "16-bit depth in millimetres, found a {:?} PNG (format `{}`)",
                other.color(),
                msg.format
            ))),
        };
    };
    let depth = CompressedDepth::new(format, msg.data).map_err(refused)?;
    check_size(
        path,
        topic,
        Stream::Depth,
        depth.size().map_err(refused)?,
        camera,
    )?;
    depth.decode(|m| camera.depth_raw(m)).map_err(refused)
}

/// The bytes per row of a raw image, refused where its `step` is shorter than its `width` pixels
/// of `bytes_per_pixel` (ROS allows padding after them, not fewer).
fn row_step(
    path: &Path,
    topic: &str,
    msg: &ros_msgs::ImageMsg<'_>,
    bytes_per_pixel: usize,
) -> Result<usize> {
    let needs = msg.width as usize * bytes_per_pixel;
    let step = msg.step as usize;
    if step >= needs && step > 0 {
        Ok(step)
    } else {
        Err(DataError::format(
            path,
            format!("topic {topic}"),
            format!(
                "rows of at least {needs} bytes ({} {} pixels), found a step of {step}",
                msg.width, msg.encoding
            ),
        ))
    }
}

/// A colour image of any encoding [`ColourEncoding`] reads, as RGB.
fn rgb_image(
    path: &Path,
    topic: &str,
    msg: &ros_msgs::ImageMsg<'_>,
    camera: &Camera,
) -> Result<RgbImage> {
    check_size(path, topic, Stream::Colour, (msg.width, msg.height), camera)?;
    let bad = |why: String| DataError::format(path, format!("topic {topic}"), why);
    let encoding = ColourEncoding::parse(msg.encoding).ok_or_else(|| {
        bad(format!(
            "colour images of encoding {}, found `{}`",
            ColourEncoding::NAMES,
            msg.encoding
        ))
    })?;
    if encoding.needs_even_width() && msg.width % 2 == 1 {
        return Err(bad(format!(
            "an even width for {} (pixels in pairs), found {}",
            msg.encoding, msg.width
        )));
    }
    let step = row_step(path, topic, msg, encoding.bytes_per_pixel())?;
    let (w, h) = (msg.width as usize, msg.height as usize);
    let raw = encoding.to_rgb(w, h, msg.data, step, msg.big_endian);
    Ok(RgbImage::from_raw(msg.width, msg.height, raw).expect("image size"))
}

/// The pixels of a raw depth image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RawDepth {
    /// 16UC1 or mono16: unsigned 16-bit millimetres.
    Millimetres,
    /// 32FC1: 32-bit float metres.
    Metres,
}

impl RawDepth {
    /// Bytes of one pixel.
    fn bytes_per_pixel(self) -> usize {
        match self {
            RawDepth::Millimetres => 2,
            RawDepth::Metres => 4,
        }
    }
}

/// A 16UC1 (millimetres) or 32FC1 (metres) depth image as cotnav's 16-bit millimetres.
fn depth_image(
    path: &Path,
    topic: &str,
    msg: &ros_msgs::ImageMsg<'_>,
    camera: &Camera,
) -> Result<Gray16Image> {
    check_size(path, topic, Stream::Depth, (msg.width, msg.height), camera)?;
    let encoding = match msg.encoding {
        "16UC1" | "mono16" => RawDepth::Millimetres,
        "32FC1" => RawDepth::Metres,
        other => {
            return Err(DataError::format(
                path,
                format!("topic {topic}"),
                format!("16UC1 or 32FC1 depth, found `{other}`"),
            ))
        }
    };
    let (w, h) = (msg.width as usize, msg.height as usize);
    let bytes_per_pixel = encoding.bytes_per_pixel();
    let step = row_step(path, topic, msg, bytes_per_pixel)?;
    let mut raw = Vec::with_capacity(w * h);
    let read = |b: &[u8]| -> [u8; 4] {
        let mut a = [0u8; 4];
        a[..b.len()].copy_from_slice(b);
        if msg.big_endian {
            a[..b.len()].reverse();
        }
        a
    };
    for row in msg.data.chunks(step).take(h) {
        let pixels = row[..w * bytes_per_pixel].chunks_exact(bytes_per_pixel);
        match encoding {
            RawDepth::Millimetres => {
                raw.extend(pixels.map(|px| {
                    let a = read(px);
                    u16::from_le_bytes([a[0], a[1]])
                }));
            }
            RawDepth::Metres => {
                raw.extend(pixels.map(|px| {
                    let metres = f32::from_le_bytes(read(px));
                    if metres.is_finite() {
                        camera.depth_raw(metres as f64)
                    } else {
                        0
                    }
                }));
            }
        }
    }
    Ok(Gray16Image::from_raw(msg.width, msg.height, raw).expect("image size"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_data::camera::Mounting;

    fn camera() -> Camera {
        Camera {
            width: 3,
            height: 2,
            fx: 2.0,
            fy: 2.0,
            cx: 1.5,
            cy: 1.0,
            depth_scale: 0.001,
            min_depth_m: 0.1,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.0], 0.0),
        }
    }

    fn image<'a>(encoding: &'a str, step: u32, data: &'a [u8]) -> ros_msgs::ImageMsg<'a> {
        ros_msgs::ImageMsg {
            stamp: 1.0,
            height: 2,
            width: 3,
            encoding,
            big_endian: false,
            step,
            data,
        }
    }

    #[test]
    fn the_images_and_their_clock_are_read_by_name_and_other_names_refused() {
        assert_eq!("raw".parse(), Ok(CameraImages::Raw));
        assert_eq!("rectified".parse(), Ok(CameraImages::Rectified));
        assert_eq!("header".parse(), Ok(ImageStamps::Header));
        assert_eq!("record".parse(), Ok(ImageStamps::Record));
        let err = "fisheye".parse::<CameraImages>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown kind of images `fisheye`; expected raw or rectified"
        );
        let err = "wall".parse::<ImageStamps>().unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown image clock `wall`; expected header or record"
        );
    }

    #[test]
    fn padded_rows_are_read_and_rows_shorter_than_their_pixels_are_refused() {
        let path = Path::new("drive.bag");
        // bgr8 rows of 3 pixels padded to 10 bytes: the padding is skipped, blue and red swap.
        let mut bgr = Vec::new();
        for row in 0..2u8 {
            for px in 0..3u8 {
                bgr.extend([10 * row + px, 100, 200]);
            }
            bgr.extend([0xEE; 1]);
        }
        let rgb = rgb_image(path, "/cam", &image("bgr8", 10, &bgr), &camera()).unwrap();
        assert_eq!(rgb.get_pixel(2, 1).0, [200, 100, 12]);
        assert_eq!(rgb.get_pixel(0, 0).0, [200, 100, 0]);
        // 16UC1 millimetres, rows of 3 pixels padded to 8 bytes.
        let mut mm = Vec::new();
        for row in 0..2u16 {
            for px in 0..3u16 {
                mm.extend((1000 * row + px + 1).to_le_bytes());
            }
            mm.extend([0xEE; 2]);
        }
        let depth = depth_image(path, "/depth", &image("16UC1", 8, &mm), &camera()).unwrap();
        assert_eq!(depth.get_pixel(2, 1).0, [1003]);
        // A depth image of another size than the colour camera's says what is needed.
        let unaligned = ros_msgs::ImageMsg {
            width: 4,
            step: 8,
            ..image("16UC1", 8, &mm)
        };
        let err = depth_image(path, "/depth", &unaligned, &camera())
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("drive.bag: topic /depth: 3x2 images as the camera info says, found 4x2: depth registered to the colour camera")
                && err.contains("--depth-from-cloud"),
            "{err}"
        );
        let err = rgb_image(
            path,
            "/cam",
            &ros_msgs::ImageMsg {
                width: 4,
                step: 12,
                ..image("rgb8", 12, &[0; 24])
            },
            &camera(),
        )
        .unwrap_err()
        .to_string();
        assert!(err.ends_with("found 4x2"), "{err}");
        // A step below the row's pixels (0 included) is named, not read past.
        for step in [0, 5, 8] {
            let err = rgb_image(path, "/cam", &image("rgb8", step, &[0; 64]), &camera())
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("topic /cam")
                    && err.contains(&format!(
                        "rows of at least 9 bytes (3 rgb8 pixels), found a step of {step}"
                    )),
                "{err}"
            );
        }
        for (encoding, step, needs) in [
            ("16UC1", 5, "6 bytes (3 16UC1"),
            ("32FC1", 11, "12 bytes (3 32FC1"),
            ("32FC1", 0, "12 bytes (3 32FC1"),
        ] {
            let err = depth_image(path, "/depth", &image(encoding, step, &[0; 64]), &camera())
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!(
                    "rows of at least {needs} pixels), found a step of {step}"
                )),
                "{err}"
            );
        }
    }

    #[test]
    fn every_step_and_data_length_the_decoder_lets_through_is_read_or_refused() {
        // ros_msgs::image guarantees `step * height` bytes; every step from 0 to past the
        // widest pixel, with up to 3 bytes more, reads as a 3x2 image or is refused.
        let path = Path::new("drive.bag");
        for (encoding, bytes_per_pixel) in [
            ("rgb8", 3),
            ("bgr8", 3),
            ("16UC1", 2),
            ("mono16", 2),
            ("32FC1", 4),
        ] {
            for step in 0..=16u32 {
                for extra in 0..=3 {
                    let data = vec![7u8; 2 * step as usize + extra];
                    let msg = image(encoding, step, &data);
                    let (read, size) = if bytes_per_pixel == 3 {
                        let read = rgb_image(path, "/cam", &msg, &camera());
                        (read.is_ok(), read.map(|i| i.dimensions()).ok())
                    } else {
                        let read = depth_image(path, "/depth", &msg, &camera());
                        (read.is_ok(), read.map(|i| i.dimensions()).ok())
                    };
                    assert_eq!(read, step >= 3 * bytes_per_pixel, "{encoding} step {step}");
                    assert!(size.is_none_or(|s| s == (3, 2)), "{encoding} step {step}");
                }
            }
        }
    }
}
