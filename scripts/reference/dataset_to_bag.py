"""Writes a cotnav dataset v1 folder as a ROS1 bag (noetic typestore) or a ROS2 bag (humble
typestore; SQLite 3 or MCAP storage) with the `rosbags` library.

The independent writer behind the `cotnav ingest bag` tests: every keyframe's RGB (rgb8, or any encoding below)
and depth (16UC1 millimetres or 32FC1 metres) as sensor_msgs/Image, a CameraInfo per frame,
the trajectory as nav_msgs/Odometry (or geometry_msgs/PoseStamped), the battery log as
sensor_msgs/BatteryState, its speed_mps as geometry_msgs/TwistStamped on /wheel_speed, and
cloud.ply as one sensor_msgs/PointCloud2 on /cloud_map.

Usage: dataset_to_bag.py DATASET OUT [--format ros1|ros2-sqlite3|ros2-mcap]
       [--compression none|lz4|bz2] [--rgb-encoding ENCODING [--opencv-rgb DIR]]
       [--depth-encoding 16UC1|32FC1] [--poses odometry|pose] [--depth-delay S] [--odom-twist]
       [--compressed-rgb jpeg|png] [--compressed-depth [png|rvl]] [--plain-power N [--negate-current]]
       [--distort K1,K2,P1,P2,K3 [--opencv-rect DIR]] [--tf] [--depth-frame NAME] [--unstamped-images] [--float64-points] [--truncate BYTES] [--unindexed] [--layout rellis] [--husky-status] [--mode-topic string|uint8]

--rgb-encoding writes the colour images as sensor_msgs/Image of rgb8 (the default), bgr8, rgba8,
bgra8, mono8 (BT.601 luma), bayer_rggb8, bayer_bggr8, bayer_gbrg8, bayer_grbg8 (each pixel's
colour of the pattern), yuv422 (UYVY) or yuv422_yuy2 (YUYV), both BT.601 video range with each
pair's chroma their mean, rgb16, bgr16, rgba16, bgra16 or mono16 (257 times the 8-bit value
plus an offset within +-128); --opencv-rgb DIR also writes DIR/<id>.png, the RGB that OpenCV
(opencv-python-headless) decodes from the same bytes with the conversion cv_bridge uses, as the
independent reference of the ingest tests.

--mode-topic string|uint8 announces power.csv's mode on /locomotion_mode (std_msgs/String with
the name, or std_msgs/UInt8 with its index in dataset.toml's [modes] names) whenever it changes.
--plain-power N also writes the battery log as N motor drivers would (a Warthog has two):
std_msgs/Float64 on /drive{k}/battery_voltage and /drive{k}/battery_current (the current split
evenly, negated with --negate-current), headerless, stamped by their record time.
--compressed-rgb writes the colour images as sensor_msgs/CompressedImage on
/camera/color/image_raw/compressed instead, as compressed_image_transport does: the image
converted to bgr8 and encoded by OpenCV's imencode (JPEG at quality 95, or PNG), format
`<--rgb-encoding>; jpeg compressed bgr8` (or `png compressed bgr8`); --compressed-depth the depth as
compressed_depth_image_transport does, on /camera/depth/image_rect_raw/compressedDepth: a
12-byte header (int32 format 0, two float32 quantisation parameters), then the 16-bit values as
a PNG (`--compressed-depth` or `--compressed-depth png`) or RVL (`--compressed-depth rvl`: the
image's columns and rows as uint32, then Wilson's run-length and variable-length nibble code,
written here from its description); format `<encoding>; compressedDepth <png|rvl>`. With
--depth-encoding 16UC1 the values are millimetres (parameters 0.0); with 32FC1 they are inverse
depth quantised with the transport's defaults (depth_max 10 m, depth_quantization 100):
a = 100 * 101, b = 1 - a / 10, v = a / d + b truncated, 0 where there is no return or d >= 10 m. --depth-delay stamps each depth image S seconds after its colour image; --odom-twist fills the
Odometry twist with power.csv's speed_mps, linearly interpolated at each pose stamp and split
0.6 / 0.8 over x and y (zero twist otherwise).

--layout rellis writes the topics and types of RELLIS-3D's full-stack bags (a Clearpath Warthog):
the colour camera on /pylon_camera_node/image_raw and camera_info, the poses as nav_msgs/Odometry on
/odometry/filtered, no depth image, no BatteryState and no cloud map, the battery log as the two
drives' std_msgs/Float64 /left_drive/status/battery_voltage, battery_current and the same for
/right_drive (the current split evenly, headerless), and the synthetic LiDAR's scans (DATASET/lidar/,
`cotnav synth --lidar`) as organised sensor_msgs/PointCloud2 on /os1_cloud_node/points the way the
Ouster driver writes them: 48-byte points (x, y, z, intensity float32; t uint32; reflectivity,
ring, ambient uint16; range uint32), row 0 the highest beam, x = y = z = 0 where a beam returned
nothing.

--husky-status also writes the battery log as a Clearpath Husky reports it (ENAV's rover):
husky_msgs/HuskyStatus on /status, registered from its message definition (its fields as
husky_msgs declares them), with the current split evenly over left_driver_current and
right_driver_current, each driver's voltage the battery's, and the header stamped 50 ms before
the message is recorded.

--distort k1,k2,p1,p2,k3 writes the images a camera with the dataset's K and that plumb_bob
distortion takes (colour bilinear, depth nearest, OpenCV's undistortPointsIter finding where each
raw pixel looks) and the distortion in the CameraInfo's D; --opencv-rect DIR also writes, per
keyframe, DIR/<id>-raw.png (the raw colour image) and OpenCV's rectification of the raw images
(initUndistortRectifyMap with P = K, then remap) as DIR/<id>.png and DIR/<id>-depth.png.

--tf also writes the frame tree: /tf_static with base_link -> camera_link -> camera_color_optical_frame
(the mount split in its translation and its rotation) and, with --layout rellis, base_link ->
os1_lidar; /tf with odom -> base_link at every trajectory sample.

--depth-frame NAME stamps the depth images' header.frame_id NAME instead of the colour camera's
camera_color_optical_frame (a depth camera's own frame, as unregistered depth has).

--unstamped-images leaves the colour and depth images' header.stamp 0, as a driver that does not
stamp its images does (their record time in the bag is still their instant).

--float64-points writes the LiDAR scans' x, y, z as float64 fields (--layout rellis).

--uncalibrated writes the CameraInfo of a camera never calibrated (K and P all zeros, as ROS's
camera drivers publish it then). --unset-orientation N writes the first N poses with an all-zero
orientation quaternion, as a localisation that has no fix yet may publish them. --unmeasured-current
writes every BatteryState's current as NaN, as a battery that measures only its voltage does.

OUT is a bag file for ROS1 and a rosbag2 folder for ROS2 (--compression, --truncate and
--unindexed are ROS1's). --truncate keeps the first BYTES bytes (a copy cut short); --unindexed zeroes the header's
index_pos, as a recording interrupted before the bag was closed leaves it.
"""

import argparse
import csv
import io
import tomllib
from pathlib import Path

import numpy as np
from PIL import Image
from lens import Lens
from rosbags.rosbag1 import Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

ROS2 = False
TS = get_typestore(Stores.ROS1_NOETIC)
T = TS.types


HUSKY_STATUS = """std_msgs/Header header
uint64 uptime
float64 ros_control_loop_freq
float64 mcu_and_user_port_current
float64 left_driver_current
float64 right_driver_current
float64 battery_voltage
float64 left_driver_voltage
float64 right_driver_voltage
float64 left_driver_temp
float64 right_driver_temp
float64 left_motor_temp
float64 right_motor_temp
uint16 capacity_estimate
float64 charge_estimate
bool timeout
bool lockout
bool e_stop
bool ros_pause
bool no_battery
bool current_limit
"""


def register_husky_status():
    """Adds husky_msgs/msg/HuskyStatus to the typestore."""
    global T
    from rosbags.typesys import get_types_from_msg
    TS.register(get_types_from_msg(HUSKY_STATUS, "husky_msgs/msg/HuskyStatus"))
    T = TS.types


def husky_status(t: float, r: dict):
    volts, amps = float(r["voltage_v"]), float(r["current_a"])
    return T["husky_msgs/msg/HuskyStatus"](
        header=header(t, "base_link"), uptime=int(t * 1000) % 2**63, ros_control_loop_freq=10.0,
        mcu_and_user_port_current=0.5, left_driver_current=amps / 2, right_driver_current=amps / 2,
        battery_voltage=volts, left_driver_voltage=volts, right_driver_voltage=volts,
        left_driver_temp=30.0, right_driver_temp=31.0, left_motor_temp=35.0, right_motor_temp=36.0,
        capacity_estimate=80, charge_estimate=0.8, timeout=False, lockout=False, e_stop=False,
        ros_pause=False, no_battery=False, current_limit=False)


def use_ros2():
    """Switches the message types to ROS 2 Humble's (no Header.seq, lower-case CameraInfo)."""
    global ROS2, TS, T
    ROS2, TS = True, get_typestore(Stores.ROS2_HUMBLE)
    T = TS.types


def stamp(t: float):
    sec = int(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def header(t: float, frame: str):
    if ROS2:
        return T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=frame)
    return T["std_msgs/msg/Header"](seq=0, stamp=stamp(t), frame_id=frame)


def register_tf_message():
    """Adds tf2_msgs/msg/TFMessage to the typestore (its stores have geometry_msgs only)."""
    global T
    from rosbags.typesys import get_types_from_msg
    if "tf2_msgs/msg/TFMessage" not in TS.types:
        TS.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        T = TS.types


def transform(t: float, parent: str, child: str, translation, rotation):
    """geometry_msgs/TransformStamped parent_T_child."""
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(t, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(translation[0]), y=float(translation[1]), z=float(translation[2])),
            rotation=T["geometry_msgs/msg/Quaternion"](x=float(rotation[0]), y=float(rotation[1]), z=float(rotation[2]), w=float(rotation[3]))))


def tf_messages(root: Path, spec: dict, rellis: bool, writer):
    """The robot's frame tree as robot_state_publisher and a localisation publish it: on
    /tf_static (one message at the start) base_link -> camera_link (the camera's position,
    unturned) -> camera_color_optical_frame (the optical frame's rotation), and with --layout
    rellis base_link -> os1_lidar (lidar.toml's base_T_lidar); on /tf, odom -> base_link at
    every trajectory sample (a moving edge that no mount's chain crosses)."""
    register_tf_message()
    c_static = writer.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TS)
    c_tf = writer.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=TS)
    mount = spec["camera"]["base_T_camera"]
    trajectory = rows(root / "trajectory.csv")
    t0 = float(trajectory[0]["timestamp"])
    static = [
        transform(t0, "base_link", "camera_link", mount["translation"], [0, 0, 0, 1]),
        transform(t0, "camera_link", "camera_color_optical_frame", [0, 0, 0], mount["quaternion_xyzw"]),
    ]
    if rellis:
        lidar = tomllib.loads((root / "lidar" / "lidar.toml").read_text())["lidar"]["base_T_lidar"]
        static.append(transform(t0, "base_link", "os1_lidar", lidar["translation"], lidar["quaternion_xyzw"]))
    out = [(t0, c_static, T["tf2_msgs/msg/TFMessage"](transforms=static))]
    for r in trajectory:
        t = float(r["timestamp"])
        moving = transform(t, "odom", "base_link", [float(r[k]) for k in ("tx", "ty", "tz")],
                           [float(r[k]) for k in ("qx", "qy", "qz", "qw")])
        out.append((t, c_tf, T["tf2_msgs/msg/TFMessage"](transforms=[moving])))
    return out


def bayer(pattern: str):
    """The mosaic of an RGB image under a Bayer pattern (`rggb`: red at (0, 0), green at (1, 0)
    and (0, 1), blue at (1, 1))."""
    def mosaic(rgb: np.ndarray) -> np.ndarray:
        out = np.empty(rgb.shape[:2], dtype=np.uint8)
        for i, colour in enumerate(pattern):
            dy, dx = divmod(i, 2)
            out[dy::2, dx::2] = rgb[dy::2, dx::2, "rgb".index(colour)]
        return out
    return mosaic


def ycbcr422(order: str):
    """An RGB image as packed 4:2:2 Y'CbCr of ITU-R BT.601 in video range, each pair of pixels'
    chroma their mean, the bytes of a pair in `order` (`uyvy` or `yuyv`)."""
    def pack(rgb: np.ndarray) -> np.ndarray:
        r, g, b = (rgb[..., c].astype(np.float64) for c in range(3))
        y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255
        cb = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255
        cr = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255
        cb, cr = (0.5 * (c[:, 0::2] + c[:, 1::2]) for c in (cb, cr))
        planes = {"y0": y[:, 0::2], "y1": y[:, 1::2], "u": cb, "v": cr}
        names = ["u", "y0", "v", "y1"] if order == "uyvy" else ["y0", "u", "y1", "v"]
        pairs = np.stack([planes[n] for n in names], axis=-1)
        return np.clip(np.round(pairs), 0, 255).astype(np.uint8).reshape(rgb.shape[0], -1)
    return pack


def deep(channels):
    """A 16-bit colour encoding of an RGB image: the channels `channels` (indices into RGB, 3 for
    an opaque alpha, "grey" for mono16's BT.601 luma) of 8-bit value v as 257 v plus a
    deterministic offset within +-128 (so that cv_bridge's scaling by 255 / 65535 gives v back),
    little-endian."""
    def pack(rgb: np.ndarray) -> np.ndarray:
        h, w = rgb.shape[:2]
        opaque = np.full((h, w, 1), 255, np.uint8)
        grey = np.round(rgb @ np.array([0.299, 0.587, 0.114])).astype(np.uint8)[..., None]
        planes = np.concatenate([rgb, opaque], axis=2)
        picked = grey if channels == "grey" else planes[:, :, channels]
        y, x = np.mgrid[0:h, 0:w]
        offset = ((7 * x + 13 * y) % 257 - 128)[..., None]
        values = np.clip(picked.astype(np.int64) * 257 + offset, 0, 65535).astype("<u2")
        return values.reshape(h, -1).view(np.uint8)
    return pack


# The colour encodings of sensor_msgs/Image this writer makes from an RGB image: each gives
# the rows of pixel bytes (height x step).
COLOUR_ENCODINGS = {
    "rgb8": lambda rgb: rgb.reshape(rgb.shape[0], -1),
    "bgr8": lambda rgb: rgb[:, :, ::-1].reshape(rgb.shape[0], -1),
    "rgba8": lambda rgb: np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]).reshape(rgb.shape[0], -1),
    "bgra8": lambda rgb: np.dstack([rgb[:, :, ::-1], np.full(rgb.shape[:2], 255, np.uint8)]).reshape(rgb.shape[0], -1),
    "mono8": lambda rgb: np.round(rgb @ np.array([0.299, 0.587, 0.114])).astype(np.uint8),
    "bayer_rggb8": bayer("rggb"),
    "bayer_bggr8": bayer("bggr"),
    "bayer_gbrg8": bayer("gbrg"),
    "bayer_grbg8": bayer("grbg"),
    "yuv422": ycbcr422("uyvy"),
    "yuv422_yuy2": ycbcr422("yuyv"),
    "rgb16": deep([0, 1, 2]),
    "bgr16": deep([2, 1, 0]),
    "rgba16": deep([0, 1, 2, 3]),
    "bgra16": deep([2, 1, 0, 3]),
    "mono16": deep("grey"),
}


def opencv_rgb(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """The RGB image OpenCV decodes from the rows `pixels` of `encoding`, with the conversion
    cv_bridge picks for it (OpenCV names a Bayer pattern by its second row's first two pixels:
    bayer_rggb8 is its BayerBG)."""
    import cv2

    h = pixels.shape[0]
    code = {
        "bgr8": (3, cv2.COLOR_BGR2RGB), "rgba8": (4, cv2.COLOR_RGBA2RGB),
        "bgra8": (4, cv2.COLOR_BGRA2RGB), "mono8": (1, cv2.COLOR_GRAY2RGB),
        "bayer_rggb8": (1, cv2.COLOR_BayerBG2RGB), "bayer_bggr8": (1, cv2.COLOR_BayerRG2RGB),
        "bayer_gbrg8": (1, cv2.COLOR_BayerGR2RGB), "bayer_grbg8": (1, cv2.COLOR_BayerGB2RGB),
        "yuv422": (2, cv2.COLOR_YUV2RGB_UYVY), "yuv422_yuy2": (2, cv2.COLOR_YUV2RGB_YUYV),
    }
    if encoding == "rgb8":
        return pixels.reshape(h, -1, 3)
    if encoding.endswith("16"):
        # cv_bridge: the channel order by cvtColor, the depth by convertTo(CV_8U, 255 / 65535).
        channels = {"rgb16": 3, "bgr16": 3, "rgba16": 4, "bgra16": 4, "mono16": 1}[encoding]
        values = pixels.view("<u2").reshape(h, -1, channels)
        eight = cv2.convertScaleAbs(np.ascontiguousarray(values), alpha=255.0 / 65535.0)
        conversion = {"bgr16": cv2.COLOR_BGR2RGB, "rgba16": cv2.COLOR_RGBA2RGB,
                      "bgra16": cv2.COLOR_BGRA2RGB, "mono16": cv2.COLOR_GRAY2RGB}.get(encoding)
        return eight if conversion is None else cv2.cvtColor(eight, conversion)
    channels, conversion = code[encoding]
    image = pixels.reshape(h, -1, channels) if channels > 1 else pixels
    return cv2.cvtColor(np.ascontiguousarray(image), conversion)


def rvl(values: np.ndarray) -> bytes:
    """Wilson's RVL code of a sequence of uint16: for each run, the count of zeros, the count of
    non-zero values that follow, then each of those as the zigzag code of its difference from the
    previous non-zero value; every number in nibbles of 3 bits, least significant first, the
    fourth bit set where more follow; nibbles packed 8 to a little-endian uint32 from its most
    significant end, the last word padded with zero nibbles."""
    nibbles = []

    def number(n: int):
        while True:
            more = n >> 3
            nibbles.append((n & 7) | (8 if more else 0))
            n = more
            if not n:
                return

    flat = [int(v) for v in values.reshape(-1)]
    i, previous = 0, 0
    while i < len(flat):
        start = i
        while i < len(flat) and flat[i] == 0:
            i += 1
        number(i - start)
        start = i
        while i < len(flat) and flat[i] != 0:
            i += 1
        number(i - start)
        for v in flat[start:i]:
            delta = v - previous
            number(2 * delta if delta >= 0 else -2 * delta - 1)
            previous = v
    nibbles += [0] * (-len(nibbles) % 8)
    words = [int("".join(f"{n:x}" for n in nibbles[k:k + 8]), 16) for k in range(0, len(nibbles), 8)]
    return np.array(words, dtype="<u4").tobytes()


def compressed_depth(raw: np.ndarray, depth_scale: np.float32, encoding: str, coding: str):
    """The data of a compressedDepth CompressedImage of the 16-bit depth image `raw`."""
    if encoding == "16UC1":
        values, params = raw.astype(np.uint16), (0.0, 0.0)
    else:
        metres = raw.astype(np.float32) * depth_scale
        a = np.float32(100.0 * 101.0)
        b = np.float32(1.0) - a / np.float32(10.0)
        with np.errstate(divide="ignore"):
            inverse = a / metres + b
        values = np.where((metres > 0) & (metres < 10.0), inverse, 0).astype(np.uint16)
        params = (a, b)
    header = np.array([0], dtype="<i4").tobytes() + np.array(params, dtype="<f4").tobytes()
    if coding == "png":
        encoded = io.BytesIO()
        Image.fromarray(values).save(encoded, format="PNG")
        coded = encoded.getvalue()
    else:
        h, w = values.shape
        coded = np.array([w, h], dtype="<u4").tobytes() + rvl(values)
    return np.frombuffer(header + coded, dtype=np.uint8)


def read_ply(path: Path):
    """The vertices of a binary little-endian PLY (x, y, z float; optional red, green, blue uchar)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    count = next(int(l.split()[2]) for l in header if l.startswith("element vertex"))
    types = {"float": "<f4", "uchar": "u1", "double": "<f8"}
    props = [(l.split()[2], types[l.split()[1]]) for l in header if l.startswith("property")]
    return np.frombuffer(data, dtype=np.dtype(props), count=count, offset=end)


def rows(path: Path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("dataset", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--format", default="ros1", choices=["ros1", "ros2-sqlite3", "ros2-mcap"])
    parser.add_argument("--compression", default="none", choices=["none", "lz4", "bz2"])
    parser.add_argument("--rgb-encoding", default="rgb8", choices=list(COLOUR_ENCODINGS))
    parser.add_argument("--opencv-rgb", type=Path)
    parser.add_argument("--distort", type=lambda t: [float(v) for v in t.split(",")])
    parser.add_argument("--opencv-rect", type=Path)
    parser.add_argument("--tf", action="store_true")
    parser.add_argument("--depth-frame", default="camera_color_optical_frame")
    parser.add_argument("--unstamped-images", action="store_true")
    parser.add_argument("--float64-points", action="store_true")
    parser.add_argument("--depth-encoding", default="16UC1", choices=["16UC1", "32FC1"])
    parser.add_argument("--poses", default="odometry", choices=["odometry", "pose"])
    parser.add_argument("--depth-delay", type=float, default=0.0)
    parser.add_argument("--odom-twist", action="store_true")
    parser.add_argument("--compressed-rgb", choices=["jpeg", "png"])
    parser.add_argument("--compressed-depth", nargs="?", const="png", choices=["png", "rvl"])
    parser.add_argument("--plain-power", type=int, default=0)
    parser.add_argument("--negate-current", action="store_true")
    parser.add_argument("--truncate", type=int, default=0)
    parser.add_argument("--unindexed", action="store_true")
    parser.add_argument("--layout", default="realsense", choices=["realsense", "rellis"])
    parser.add_argument("--husky-status", action="store_true")
    parser.add_argument("--mode-topic", choices=["string", "uint8"])
    parser.add_argument("--uncalibrated", action="store_true")
    parser.add_argument("--unset-orientation", type=int, default=0)
    parser.add_argument("--unmeasured-current", action="store_true")
    args = parser.parse_args()
    root = args.dataset
    spec = tomllib.loads((root / "dataset.toml").read_text())
    cam = spec["camera"]
    if args.format == "ros1":
        writer = Writer(args.out)
        if args.compression != "none":
            writer.set_compression(Writer.CompressionFormat[args.compression.upper()])
    else:
        use_ros2()
        plugin = StoragePlugin.MCAP if args.format == "ros2-mcap" else StoragePlugin.SQLITE3
        writer = Writer2(args.out, version=9, storage_plugin=plugin)
    if args.husky_status:
        register_husky_status()
    rellis = args.layout == "rellis"
    if rellis:
        args.plain_power, args.compressed_rgb, args.compressed_depth = 2, None, None
    msgs = []
    with writer:
        if rellis:
            c_rgb = writer.add_connection("/pylon_camera_node/image_raw", "sensor_msgs/msg/Image", typestore=TS)
        elif args.compressed_rgb:
            c_rgb = writer.add_connection("/camera/color/image_raw/compressed", "sensor_msgs/msg/CompressedImage", typestore=TS)
        else:
            c_rgb = writer.add_connection("/camera/color/image_raw", "sensor_msgs/msg/Image", typestore=TS)
        if args.compressed_depth:
            c_depth = writer.add_connection("/camera/depth/image_rect_raw/compressedDepth", "sensor_msgs/msg/CompressedImage", typestore=TS)
        elif not rellis:
            c_depth = writer.add_connection("/camera/depth/image_rect_raw", "sensor_msgs/msg/Image", typestore=TS)
        info_topic = "/pylon_camera_node/camera_info" if rellis else "/camera/color/camera_info"
        c_info = writer.add_connection(info_topic, "sensor_msgs/msg/CameraInfo", typestore=TS)
        pose_type = "nav_msgs/msg/Odometry" if args.poses == "odometry" else "geometry_msgs/msg/PoseStamped"
        c_pose = writer.add_connection("/odometry/filtered" if rellis else "/odom", pose_type, typestore=TS)
        if not rellis:
            c_battery = writer.add_connection("/battery", "sensor_msgs/msg/BatteryState", typestore=TS)
            c_speed = writer.add_connection("/wheel_speed", "geometry_msgs/msg/TwistStamped", typestore=TS)
            c_cloud = writer.add_connection("/cloud_map", "sensor_msgs/msg/PointCloud2", typestore=TS)
        if args.husky_status:
            c_status = writer.add_connection("/status", "husky_msgs/msg/HuskyStatus", typestore=TS)
        if args.mode_topic:
            mode_type = "std_msgs/msg/String" if args.mode_topic == "string" else "std_msgs/msg/UInt8"
            c_mode = writer.add_connection("/locomotion_mode", mode_type, typestore=TS)
            mode_names = spec.get("modes", {}).get("names", ["drive"])
            last_mode = None
        prefixes = ["/left_drive/status", "/right_drive/status"] if rellis else [f"/drive{k}" for k in range(args.plain_power)]
        drives = [
            (writer.add_connection(f"{prefix}/battery_voltage", "std_msgs/msg/Float64", typestore=TS),
             writer.add_connection(f"{prefix}/battery_current", "std_msgs/msg/Float64", typestore=TS))
            for prefix in prefixes
        ]
        if args.tf:
            msgs += tf_messages(root, spec, rellis, writer)
        lens = None

        def image_stamp(t: float) -> float:
            return 0.0 if args.unstamped_images else t

        for k in rows(root / "keyframes.csv"):
            t = float(k["timestamp"])
            rgb = np.asarray(Image.open(root / k["rgb"]).convert("RGB"))
            if args.distort:
                lens = lens or Lens(cam, rgb.shape[:2], args.distort)
                rgb = lens.distort(rgb, k["id"], args.opencv_rect, np.asarray(Image.open(root / k["depth"])))
            if args.compressed_rgb:
                import cv2

                quality = [cv2.IMWRITE_JPEG_QUALITY, 95] if args.compressed_rgb == "jpeg" else []
                ok, encoded = cv2.imencode(".jpg" if args.compressed_rgb == "jpeg" else ".png",
                                           np.ascontiguousarray(rgb[:, :, ::-1]), quality)
                assert ok
                image = T["sensor_msgs/msg/CompressedImage"](
                    header=header(image_stamp(t), "camera_color_optical_frame"),
                    format=f"{args.rgb_encoding}; {args.compressed_rgb} compressed bgr8",
                    data=encoded.reshape(-1))
                msgs.append((t, c_rgb, image))
            h, w = rgb.shape[:2]
            pixels = COLOUR_ENCODINGS[args.rgb_encoding](rgb)
            if args.opencv_rgb:
                args.opencv_rgb.mkdir(parents=True, exist_ok=True)
                Image.fromarray(opencv_rgb(pixels, args.rgb_encoding)).save(args.opencv_rgb / f"{k['id']}.png")
            image = T["sensor_msgs/msg/Image"](
                header=header(image_stamp(t), "camera_color_optical_frame"), height=h, width=w,
                encoding=args.rgb_encoding, is_bigendian=0, step=pixels[0].size,
                data=np.ascontiguousarray(pixels).reshape(-1).astype(np.uint8))
            if not args.compressed_rgb:
                msgs.append((t, c_rgb, image))
            if rellis:
                msgs.append((t, c_info, camera_info(t, h, w, cam, args.uncalibrated, args.distort)))
                continue
            raw = np.asarray(Image.open(root / k["depth"])).astype(np.uint16)
            if args.distort:
                raw = lens.raw_depth
            if args.depth_encoding == "16UC1":
                data, step = raw.astype("<u2").view(np.uint8).reshape(-1), 2 * w
            else:
                metres = raw.astype(np.float32) * np.float32(cam["depth_scale"])
                data, step = metres.astype("<f4").view(np.uint8).reshape(-1), 4 * w
            td = t + args.depth_delay
            if args.compressed_depth:
                depth = T["sensor_msgs/msg/CompressedImage"](
                    header=header(image_stamp(td), args.depth_frame),
                    format=f"{args.depth_encoding}; compressedDepth {args.compressed_depth}",
                    data=compressed_depth(raw, np.float32(cam["depth_scale"]),
                                          args.depth_encoding, args.compressed_depth))
            else:
                depth = T["sensor_msgs/msg/Image"](
                    header=header(image_stamp(td), args.depth_frame), height=h, width=w,
                    encoding=args.depth_encoding, is_bigendian=0, step=step, data=data)
            msgs.append((td, c_depth, depth))
            msgs.append((t, c_info, camera_info(t, h, w, cam, args.uncalibrated, args.distort)))
        power = rows(root / "power.csv")
        power_t = np.array([float(r["timestamp"]) for r in power])
        power_v = np.array([float(r["speed_mps"] or "nan") for r in power])
        for i, r in enumerate(rows(root / "trajectory.csv")):
            t = float(r["timestamp"])
            v = float(np.interp(t, power_t, power_v)) if args.odom_twist else 0.0
            q = [0.0] * 4 if i < args.unset_orientation else [float(r[k]) for k in ("qx", "qy", "qz", "qw")]
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(r["tx"]), y=float(r["ty"]), z=float(r["tz"])),
                orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))
            if args.poses == "odometry":
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(t, "odom"), child_frame_id="base_link",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](
                            linear=T["geometry_msgs/msg/Vector3"](x=0.6 * v, y=0.8 * v, z=0.0),
                            angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36)))
            else:
                msg = T["geometry_msgs/msg/PoseStamped"](header=header(t, "map"), pose=pose)
            msgs.append((t, c_pose, msg))
        for r in power:
            t = float(r["timestamp"])
            if args.mode_topic:
                # Announce the mode when it changes, at the first sample in it.
                mode = r.get("mode") or mode_names[0]
                if mode != last_mode:
                    data = mode if args.mode_topic == "string" else mode_names.index(mode)
                    msgs.append((t, c_mode, T[mode_type](data=data)))
                    last_mode = mode
            sign = -1.0 if args.negate_current else 1.0
            for c_voltage, c_current in drives:
                msgs.append((t, c_voltage, T["std_msgs/msg/Float64"](data=float(r["voltage_v"]))))
                share = sign * float(r["current_a"]) / len(drives)
                msgs.append((t, c_current, T["std_msgs/msg/Float64"](data=share)))
            if args.husky_status:
                msgs.append((t + 0.05, c_status, husky_status(t, r)))
            if rellis:
                continue
            nan = float("nan")
            msg = T["sensor_msgs/msg/BatteryState"](
                header=header(t, "battery"), voltage=float(r["voltage_v"]), temperature=nan,
                current=nan if args.unmeasured_current else float(r["current_a"]), charge=nan, capacity=nan, design_capacity=nan,
                percentage=nan, power_supply_status=2, power_supply_health=0,
                power_supply_technology=3, present=True, cell_voltage=np.zeros(0, dtype=np.float32),
                cell_temperature=np.zeros(0, dtype=np.float32), location="", serial_number="")
            msgs.append((t, c_battery, msg))
            if r.get("speed_mps"):
                twist = T["geometry_msgs/msg/TwistStamped"](
                    header=header(t, "base_link"),
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=float(r["speed_mps"]), y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)))
                msgs.append((t, c_speed, twist))
        if rellis:
            c_lidar = writer.add_connection("/os1_cloud_node/points", "sensor_msgs/msg/PointCloud2", typestore=TS)
            for r in rows(root / "lidar" / "scans.csv"):
                t = float(r["timestamp"])
                msgs.append((t, c_lidar, ouster_cloud(t, np.load(root / "lidar" / r["file"]), args.float64_points)))
        else:
            msgs.append(cloud_map(root, msgs, c_cloud))
        msgs.sort(key=lambda m: m[0])
        serialize = TS.serialize_cdr if ROS2 else TS.serialize_ros1
        for t, conn, msg in msgs:
            writer.write(conn, int(round(t * 1e9)), serialize(msg, conn.msgtype))
    if ROS2:
        return
    data = bytearray(args.out.read_bytes())
    if args.unindexed:
        at = data.index(b"index_pos=") + len(b"index_pos=")
        data[at : at + 8] = bytes(8)
    if args.truncate:
        data = data[: args.truncate]
    args.out.write_bytes(bytes(data))


def camera_info(t: float, h: int, w: int, cam: dict, uncalibrated: bool, distort=None):
    k_matrix = np.array([cam["fx"], 0, cam["cx"], 0, cam["fy"], cam["cy"], 0, 0, 1], dtype=np.float64)
    p_matrix = np.array([cam["fx"], 0, cam["cx"], 0, 0, cam["fy"], cam["cy"], 0, 0, 0, 1, 0], dtype=np.float64)
    if uncalibrated:
        k_matrix, p_matrix = np.zeros(9), np.zeros(12)
    d = np.array(distort if distort else [0.0] * 5, dtype=np.float64)
    matrices = dict(d=d, k=k_matrix, r=np.eye(3).reshape(-1), p=p_matrix)
    if not ROS2:
        matrices = {name.upper(): value for name, value in matrices.items()}
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(t, "camera_color_optical_frame"), height=h, width=w,
        distortion_model="plumb_bob", **matrices, binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))


OUSTER = np.dtype({
    "names": ["x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"],
    "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2", "<u2", "<u2", "<u4"],
    "offsets": [0, 4, 8, 16, 20, 24, 26, 28, 32],
    "itemsize": 48,
})


# --float64-points: x, y, z as float64 (as some drivers and SLAM maps write them), the other
# fields after them, the point still 48 bytes.
OUSTER_FLOAT64 = np.dtype({
    "names": ["x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"],
    "formats": ["<f8", "<f8", "<f8", "<f4", "<u4", "<u2", "<u2", "<u2", "<u4"],
    "offsets": [0, 8, 16, 24, 28, 32, 34, 36, 40],
    "itemsize": 48,
})


def ouster_cloud(t: float, scan: np.ndarray, float64: bool = False):
    """A [beams, columns, 3] scan (beam 0 lowest, NaN for no return) as the Ouster driver's
    organised PointCloud2 (x, y, z float64 with `float64`)."""
    layout = OUSTER_FLOAT64 if float64 else OUSTER
    scan = scan[::-1]
    beams, columns = scan.shape[:2]
    points = np.zeros((beams, columns), dtype=layout)
    returned = ~np.isnan(scan[..., 0])
    for k, axis in enumerate("xyz"):
        points[axis] = np.where(returned, scan[..., k], 0.0)
    points["ring"] = np.arange(beams, dtype=np.uint16)[:, None]
    points["range"] = np.where(returned, np.linalg.norm(np.nan_to_num(scan), axis=2) * 1000.0, 0).astype(np.uint32)
    field = T["sensor_msgs/msg/PointField"]
    datatypes = {"<f4": 7, "<f8": 8, "<u4": 6, "<u2": 4}
    fields = [field(name=n, offset=layout.fields[n][1], datatype=datatypes[layout.fields[n][0].str], count=1) for n in layout.names]
    return T["sensor_msgs/msg/PointCloud2"](
        header=header(t, "os1_lidar"), height=beams, width=columns, fields=fields,
        is_bigendian=False, point_step=48, row_step=48 * columns,
        data=points.view(np.uint8).reshape(-1), is_dense=True)


def cloud_map(root: Path, msgs: list, c_cloud):
    """cloud.ply as one PointCloud2 (x, y, z float32, rgb uint32) stamped at the last message."""
    vertices = read_ply(root / "cloud.ply")
    packed = np.zeros(len(vertices), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    for axis in "xyz":
        packed[axis] = vertices[axis]
    if "red" in vertices.dtype.names:
        packed["rgb"] = (vertices["red"].astype(np.uint32) << 16) | (vertices["green"].astype(np.uint32) << 8) | vertices["blue"]
    field = T["sensor_msgs/msg/PointField"]
    last = max(m[0] for m in msgs)
    cloud = T["sensor_msgs/msg/PointCloud2"](
        header=header(last, "map"), height=1, width=len(packed),
        fields=[field(name=n, offset=4 * i, datatype=7 if n != "rgb" else 6, count=1) for i, n in enumerate(["x", "y", "z", "rgb"])],
        is_bigendian=False, point_step=16, row_step=16 * len(packed),
        data=packed.view(np.uint8).reshape(-1), is_dense=True)
    return (last, c_cloud, cloud)


if __name__ == "__main__":
    main()
