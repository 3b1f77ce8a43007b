//! Decoders of the ROS messages a recording holds, reading the serialised bytes in place: ROS1
//! serialisation (little-endian scalars, u32-length-prefixed strings and arrays) or ROS2's CDR
//! (an encapsulation header, scalars aligned to their size, NUL-terminated strings, no header
//! `seq`). An image's pixel data stays a slice of the bag: no copy, no per-field allocation
//! (serde decoding of a 640x480 image is about 10x slower).

use crate::msg_def::{Count, Definitions, Field, FieldPath, FieldType, Primitive};

/// How a recording serialises its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// ROS1 bags.
    Ros1,
    /// ROS2 bags: OMG CDR (XCDR1) with its 4-byte encapsulation header.
    Cdr,
}

/// A message that ended before its fields did, or holds a value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct DecodeError {
    /// Message type and field.
    pub what: String,
    /// What went wrong.
    pub reason: String,
}

/// Reads fields in order from a serialised message.
struct Fields<'a> {
    data: &'a [u8],
    at: usize,
    /// Where CDR's alignment counts from (after the encapsulation header).
    origin: usize,
    message: &'static str,
    wire: Wire,
    big_endian: bool,
}

impl<'a> Fields<'a> {
    fn new(data: &'a [u8], message: &'static str, wire: Wire) -> Result<Self, DecodeError> {
        let mut f = Fields {
            data,
            at: 0,
            origin: 0,
            message,
            wire,
            big_endian: false,
        };
        if wire == Wire::Cdr {
            let header = f.bytes(4, "CDR encapsulation header")?;
            f.big_endian = match header[1] {
                0 => true,
                1 => false,
                kind => {
                    return Err(f.error(
                        "CDR encapsulation header",
                        format!("plain CDR (kind 0 or 1), found kind {kind}"),
                    ))
                }
            };
            f.origin = 4;
        }
        Ok(f)
    }

    fn error(&self, field: &str, reason: String) -> DecodeError {
        DecodeError {
            what: format!("{} field `{field}`", self.message),
            reason,
        }
    }

    /// Skips CDR's padding before a `size`-byte scalar (nothing in ROS1).
    fn align(&mut self, size: usize) {
        if self.wire == Wire::Cdr && size > 1 {
            let offset = (self.at - self.origin) % size;
            if offset != 0 {
                self.at += size - offset;
            }
        }
    }

    fn bytes(&mut self, n: usize, field: &str) -> Result<&'a [u8], DecodeError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| {
                self.error(
                    field,
                    format!(
                        "needs {n} bytes at offset {}, the message has {}",
                        self.at,
                        self.data.len()
                    ),
                )
            })?;
        let slice = &self.data[self.at..end];
        self.at = end;
        Ok(slice)
    }

    fn u8(&mut self, field: &str) -> Result<u8, DecodeError> {
        Ok(self.bytes(1, field)?[0])
    }

    fn u32(&mut self, field: &str) -> Result<u32, DecodeError> {
        self.align(4);
        let b: [u8; 4] = self.bytes(4, field)?.try_into().expect("4 bytes");
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn f32(&mut self, field: &str) -> Result<f32, DecodeError> {
        Ok(f32::from_bits(self.u32(field)?))
    }

    fn f64(&mut self, field: &str) -> Result<f64, DecodeError> {
        self.align(8);
        let b: [u8; 8] = self.bytes(8, field)?.try_into().expect("8 bytes");
        Ok(if self.big_endian {
            f64::from_be_bytes(b)
        } else {
            f64::from_le_bytes(b)
        })
    }

    fn string(&mut self, field: &str) -> Result<&'a str, DecodeError> {
        let n = self.u32(field)? as usize;
        let mut b = self.bytes(n, field)?;
        if self.wire == Wire::Cdr {
            // CDR counts the terminating NUL.
            b = b.strip_suffix(&[0]).unwrap_or(b);
        }
        std::str::from_utf8(b).map_err(|e| self.error(field, format!("not UTF-8: {e}")))
    }

    /// A variable-length array of `size`-byte elements, as its raw bytes.
    fn array(&mut self, size: usize, field: &str) -> Result<&'a [u8], DecodeError> {
        let n = self.u32(field)? as usize;
        if n > 0 {
            self.align(size);
        }
        let bytes = n
            .checked_mul(size)
            .ok_or_else(|| self.error(field, format!("{n} elements overflow")))?;
        self.bytes(bytes, field)
    }

    /// A variable-length array of float64.
    fn f64_seq(&mut self, field: &str) -> Result<Vec<f64>, DecodeError> {
        let big_endian = self.big_endian;
        Ok(self
            .array(8, field)?
            .chunks_exact(8)
            .map(|b| {
                let b: [u8; 8] = b.try_into().expect("8 bytes");
                if big_endian {
                    f64::from_be_bytes(b)
                } else {
                    f64::from_le_bytes(b)
                }
            })
            .collect())
    }

    fn f64s<const N: usize>(&mut self, field: &str) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// std_msgs/Header: ROS1's seq, stamp (secs, nsecs), frame_id, or ROS2's stamp (sec,
    /// nanosec), frame_id; returns the stamp in seconds.
    fn header(&mut self) -> Result<f64, DecodeError> {
        Ok(self.header_frame()?.0)
    }

    /// std_msgs/Header's stamp in seconds and its frame_id.
    fn header_frame(&mut self) -> Result<(f64, &'a str), DecodeError> {
        if self.wire == Wire::Ros1 {
            self.u32("header.seq")?;
        }
        let sec = self.u32("header.stamp.sec")?;
        let nsec = self.u32("header.stamp.nanosec")?;
        let frame = self.string("header.frame_id")?;
        let sec = match self.wire {
            Wire::Ros1 => sec as f64,
            Wire::Cdr => sec as i32 as f64,
        };
        Ok((sec + nsec as f64 * 1e-9, frame))
    }

    /// geometry_msgs/Pose: position then orientation (x y z w).
    fn pose(&mut self) -> Result<([f64; 3], [f64; 4]), DecodeError> {
        Ok((
            self.f64s::<3>("pose.position")?,
            self.f64s::<4>("pose.orientation")?,
        ))
    }
}

/// sensor_msgs/Image with its pixel data borrowed from the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageMsg<'a> {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (rgb8, bgr8, 16UC1, 32FC1, ...).
    pub encoding: &'a str,
    /// Whether multi-byte pixels are big-endian.
    pub big_endian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

/// Decodes sensor_msgs/Image.
pub fn image(data: &[u8], wire: Wire) -> Result<ImageMsg<'_>, DecodeError> {
    let mut f = Fields::new(data, "sensor_msgs/Image", wire)?;
    let stamp = f.header()?;
    let height = f.u32("height")?;
    let width = f.u32("width")?;
    let encoding = f.string("encoding")?;
    let big_endian = f.u8("is_bigendian")? != 0;
    let step = f.u32("step")?;
    let data = f.array(1, "data")?;
    if (data.len() as u64) < step as u64 * height as u64 {
        return Err(f.error(
            "data",
            format!("{} bytes for {height} rows of {step}", data.len()),
        ));
    }
    Ok(ImageMsg {
        stamp,
        height,
        width,
        encoding,
        big_endian,
        step,
        data,
    })
}

/// sensor_msgs/CompressedImage with its encoded bytes borrowed from the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedImageMsg<'a> {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// `jpeg`, `png`, image_transport's `rgb8; jpeg compressed bgr8`, or
    /// compressed_depth_image_transport's `16UC1; compressedDepth png`.
    pub format: &'a str,
    /// The encoded image (for compressedDepth: a 12-byte configuration header, then the PNG).
    pub data: &'a [u8],
}

/// Decodes sensor_msgs/CompressedImage.
pub fn compressed_image(data: &[u8], wire: Wire) -> Result<CompressedImageMsg<'_>, DecodeError> {
    let mut f = Fields::new(data, "sensor_msgs/CompressedImage", wire)?;
    let stamp = f.header()?;
    let format = f.string("format")?;
    let data = f.array(1, "data")?;
    Ok(CompressedImageMsg {
        stamp,
        format,
        data,
    })
}

/// What cotnav takes of sensor_msgs/CameraInfo: size, the raw camera's intrinsics K and lens
/// distortion, and the rectified camera's rotation R and projection P.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfoMsg {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// header.frame_id: the camera's optical frame.
    pub frame_id: String,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// The distortion model's name (`plumb_bob`, `rational_polynomial`, `equidistant`).
    pub distortion_model: String,
    /// The distortion coefficients, in the model's order.
    pub d: Vec<f64>,
    /// K = [fx 0 cx; 0 fy cy; 0 0 1], row-major.
    pub k: [f64; 9],
    /// R: the rotation from the raw camera to the rectified one, row-major.
    pub r: [f64; 9],
    /// P = [fx' 0 cx' Tx; 0 fy' cy' Ty; 0 0 1 0], the rectified camera's projection, row-major.
    pub p: [f64; 12],
}

/// Decodes sensor_msgs/CameraInfo (up to P).
pub fn camera_info(data: &[u8], wire: Wire) -> Result<CameraInfoMsg, DecodeError> {
    let mut f = Fields::new(data, "sensor_msgs/CameraInfo", wire)?;
    let (stamp, frame_id) = f.header_frame()?;
    let frame_id = frame_id.to_owned();
    let height = f.u32("height")?;
    let width = f.u32("width")?;
    let distortion_model = f.string("distortion_model")?.to_owned();
    let d = f.f64_seq("D")?;
    let k = f.f64s::<9>("K")?;
    let r = f.f64s::<9>("R")?;
    let p = f.f64s::<12>("P")?;
    Ok(CameraInfoMsg {
        stamp,
        frame_id,
        height,
        width,
        distortion_model,
        d,
        k,
        r,
        p,
    })
}

/// A stamped pose (nav_msgs/Odometry's pose.pose or geometry_msgs/PoseStamped's pose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseMsg {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// Position x y z.
    pub position: [f64; 3],
    /// Orientation x y z w.
    pub orientation: [f64; 4],
}

/// Decodes nav_msgs/Odometry (header, child_frame_id, pose.pose; the rest is not read).
pub fn odometry(data: &[u8], wire: Wire) -> Result<PoseMsg, DecodeError> {
    let mut f = Fields::new(data, "nav_msgs/Odometry", wire)?;
    let stamp = f.header()?;
    f.string("child_frame_id")?;
    let (position, orientation) = f.pose()?;
    Ok(PoseMsg {
        stamp,
        position,
        orientation,
    })
}

/// Decodes geometry_msgs/PoseStamped.
pub fn pose_stamped(data: &[u8], wire: Wire) -> Result<PoseMsg, DecodeError> {
    let mut f = Fields::new(data, "geometry_msgs/PoseStamped", wire)?;
    let stamp = f.header()?;
    let (position, orientation) = f.pose()?;
    Ok(PoseMsg {
        stamp,
        position,
        orientation,
    })
}

/// A sensor_msgs/PointCloud2 as its grid of points: `height` rows of `width` (one row for an
/// unorganised cloud; a spinning LiDAR's beams x columns for an organised one).
#[derive(Debug, Clone, PartialEq)]
pub struct CloudGrid {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// Rows.
    pub height: usize,
    /// Points per row.
    pub width: usize,
    /// x, y, z (float32 fields) row-major, NaN where a coordinate is not finite.
    pub points: Vec<[f32; 3]>,
    /// The packed `rgb` field (float32 or uint32 0x00RRGGBB) per point, where the cloud has one.
    pub colors: Option<Vec<[u8; 3]>>,
}

/// The header's frame_id of a message of type `msgtype` that begins with a std_msgs/Header (a
/// PointCloud2, an Image), without decoding the rest.
pub fn header_frame_id(
    data: &[u8],
    msgtype: &'static str,
    wire: Wire,
) -> Result<String, DecodeError> {
    Ok(Fields::new(data, msgtype, wire)?
        .header_frame()?
        .1
        .to_owned())
}

/// nav_msgs/Odometry's child_frame_id: the frame whose pose it gives (the robot's base).
pub fn odometry_child_frame(data: &[u8], wire: Wire) -> Result<String, DecodeError> {
    let mut f = Fields::new(data, "nav_msgs/Odometry", wire)?;
    f.header()?;
    Ok(f.string("child_frame_id")?.to_owned())
}

/// One geometry_msgs/TransformStamped of a tf2_msgs/TFMessage: `parent_T_child`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformMsg {
    /// header.frame_id.
    pub parent: String,
    /// child_frame_id.
    pub child: String,
    /// transform.translation x y z.
    pub translation: [f64; 3],
    /// transform.rotation x y z w.
    pub rotation: [f64; 4],
}

/// Decodes tf2_msgs/TFMessage (ROS1's tf/tfMessage has the same layout): its transforms.
pub fn tf_message(data: &[u8], wire: Wire) -> Result<Vec<TransformMsg>, DecodeError> {
    let mut f = Fields::new(data, "tf2_msgs/TFMessage", wire)?;
    let n = f.u32("transforms")? as usize;
    // Each transform is at least a header and 7 float64: never reserve more than the data holds.
    let mut out = Vec::with_capacity(n.min(data.len() / 64));
    for _ in 0..n {
        let parent = f.header_frame()?.1.to_owned();
        let child = f.string("transforms.child_frame_id")?.to_owned();
        let translation = f.f64s::<3>("transforms.transform.translation")?;
        let rotation = f.f64s::<4>("transforms.transform.rotation")?;
        out.push(TransformMsg {
            parent,
            child,
            translation,
            rotation,
        });
    }
    Ok(out)
}

/// The header stamp of a sensor_msgs/PointCloud2, without decoding its points.
pub fn cloud_stamp(data: &[u8], wire: Wire) -> Result<f64, DecodeError> {
    Fields::new(data, "sensor_msgs/PointCloud2", wire)?.header()
}

/// Decodes a sensor_msgs/PointCloud2 into its grid.
pub fn cloud_grid(data: &[u8], wire: Wire) -> Result<CloudGrid, DecodeError> {
    let mut f = Fields::new(data, "sensor_msgs/PointCloud2", wire)?;
    let stamp = f.header()?;
    let height = f.u32("height")? as usize;
    let width = f.u32("width")? as usize;
    let count = f.u32("fields")? as usize;
    // A field takes at least 13 bytes (name length, offset, datatype, count): a damaged count
    // cannot reserve more than the message could hold.
    let mut offsets: Vec<(String, usize, u8)> = Vec::with_capacity(count.min(data.len() / 13));
    for _ in 0..count {
        let name = f.string("fields.name")?.to_string();
        let offset = f.u32("fields.offset")? as usize;
        let datatype = f.u8("fields.datatype")?;
        f.u32("fields.count")?;
        offsets.push((name, offset, datatype));
    }
    let big_endian = f.u8("is_bigendian")? != 0;
    let point_step = f.u32("point_step")? as usize;
    f.u32("row_step")?;
    let points = f.array(1, "data")?;
    const FLOAT32: u8 = 7;
    const FLOAT64: u8 = 8;
    const UINT32: u8 = 6;
    let field = |name: &str| offsets.iter().find(|o| o.0 == name).map(|o| (o.1, o.2));
    // Each coordinate's offset and whether it is a float64 (some drivers' and SLAM maps').
    let mut xyz = [(0usize, false); 3];
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        match field(name) {
            Some((offset, FLOAT32)) if offset + 4 <= point_step => xyz[k] = (offset, false),
            Some((offset, FLOAT64)) if offset + 8 <= point_step => xyz[k] = (offset, true),
            _ => {
                return Err(f.error(
                    "fields",
                    format!("a float32 or float64 `{name}` field within point_step {point_step}"),
                ))
            }
        }
    }
    let rgb = field("rgb").filter(|&(o, t)| (t == FLOAT32 || t == UINT32) && o + 4 <= point_step);
    let n = height.checked_mul(width);
    let needed = n.and_then(|n| n.checked_mul(point_step));
    let (Some(n), Some(bytes)) = (n, needed) else {
        return Err(f.error("data", format!("{height} x {width} points overflow")));
    };
    if point_step == 0 || points.len() < bytes {
        return Err(f.error(
            "data",
            format!("{} bytes for {n} points of {point_step}", points.len()),
        ));
    }
    let word = |p: &[u8], o: usize| {
        let b = [p[o], p[o + 1], p[o + 2], p[o + 3]];
        if big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    };
    let mut grid = CloudGrid {
        stamp,
        height,
        width,
        points: Vec::with_capacity(n),
        colors: rgb.map(|_| Vec::with_capacity(n)),
    };
    let coordinate = |p: &[u8], (o, wide): (usize, bool)| {
        if wide {
            let b: [u8; 8] = p[o..o + 8].try_into().expect("8 bytes");
            (if big_endian {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            }) as f32
        } else {
            f32::from_bits(word(p, o))
        }
    };
    for p in points.chunks_exact(point_step).take(n) {
        let point = xyz.map(|axis| coordinate(p, axis));
        grid.points.push(if point.iter().all(|v| v.is_finite()) {
            point
        } else {
            [f32::NAN; 3]
        });
        if let (Some(colors), Some((o, _))) = (grid.colors.as_mut(), rgb) {
            let c = word(p, o);
            colors.push([(c >> 16) as u8, (c >> 8) as u8, c as u8]);
        }
    }
    Ok(grid)
}

/// sensor_msgs/PointCloud2 as cotnav's cloud: x, y, z and the colours where the cloud has them
/// ([`cloud_grid`]). Points with a non-finite coordinate are left out.
pub fn point_cloud2(
    data: &[u8],
    wire: Wire,
) -> Result<cotnav_data::cloud::PointCloud, DecodeError> {
    let grid = cloud_grid(data, wire)?;
    let keep: Vec<bool> = grid.points.iter().map(|p| !p[0].is_nan()).collect();
    Ok(cotnav_data::cloud::PointCloud {
        points: grid
            .points
            .iter()
            .zip(&keep)
            .filter_map(|(p, &k)| k.then_some(*p))
            .collect(),
        colors: grid.colors.map(|c| {
            c.into_iter()
                .zip(&keep)
                .filter_map(|(c, &k)| k.then_some(c))
                .collect()
        }),
    })
}

/// A stamped speed over ground: the norm of a twist's linear velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedMsg {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// |linear velocity|, m/s.
    pub speed: f64,
}

fn speed_of(stamp: f64, linear: [f64; 3]) -> SpeedMsg {
    SpeedMsg {
        stamp,
        speed: linear.iter().map(|v| v * v).sum::<f64>().sqrt(),
    }
}

/// The speed of nav_msgs/Odometry's twist.twist.linear (wheel odometry).
pub fn odometry_speed(data: &[u8], wire: Wire) -> Result<SpeedMsg, DecodeError> {
    let mut f = Fields::new(data, "nav_msgs/Odometry", wire)?;
    let stamp = f.header()?;
    f.string("child_frame_id")?;
    f.pose()?;
    f.f64s::<36>("pose.covariance")?;
    Ok(speed_of(stamp, f.f64s::<3>("twist.twist.linear")?))
}

/// The speed of geometry_msgs/TwistStamped's twist.linear.
pub fn twist_speed(data: &[u8], wire: Wire) -> Result<SpeedMsg, DecodeError> {
    let mut f = Fields::new(data, "geometry_msgs/TwistStamped", wire)?;
    let stamp = f.header()?;
    Ok(speed_of(stamp, f.f64s::<3>("twist.linear")?))
}

/// The mode a message names: std_msgs/String's text (a mode's name) or std_msgs/UInt8's value
/// (a mode's index), both without a header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModeMsg {
    /// A mode's name.
    Name(String),
    /// A mode's index in `--mode-names`.
    Index(u8),
}

/// The mode of std_msgs/String (`text` true) or std_msgs/UInt8.
pub fn mode_message(data: &[u8], wire: Wire, text: bool) -> Result<ModeMsg, DecodeError> {
    if text {
        let mut f = Fields::new(data, "std_msgs/String", wire)?;
        Ok(ModeMsg::Name(f.string("data")?.trim().to_string()))
    } else {
        Ok(ModeMsg::Index(
            Fields::new(data, "std_msgs/UInt8", wire)?.u8("data")?,
        ))
    }
}

/// The value of std_msgs/Float64 (`double` true) or std_msgs/Float32, which have no header.
pub fn float(data: &[u8], wire: Wire, double: bool) -> Result<f64, DecodeError> {
    if double {
        Fields::new(data, "std_msgs/Float64", wire)?.f64("data")
    } else {
        Ok(Fields::new(data, "std_msgs/Float32", wire)?.f32("data")? as f64)
    }
}

/// A numeric field of a message of any type, read by its definition ([`Definitions`]): the value
/// at `path` as f64, and the header stamp where the message begins with a std_msgs/Header.
pub fn numeric_field(
    data: &[u8],
    wire: Wire,
    defs: &Definitions,
    path: &FieldPath,
) -> Result<(f64, Option<f64>), DecodeError> {
    let stamp = if defs.has_header() {
        Some(Fields::new(data, "selected message", wire)?.header()?)
    } else {
        None
    };
    let mut f = Fields::new(data, "selected message", wire)?;
    let mut ty = defs.root.as_str();
    for &index in &path.indices {
        let fields = &defs.types[ty];
        for field in &fields[..index] {
            f.skip(defs, field)?;
        }
        let field = &fields[index];
        match &field.ty {
            FieldType::Message(next) => ty = next,
            FieldType::Primitive(p) => return Ok((f.number(*p, &field.name)?, stamp)),
        }
    }
    Err(f.error("path", "a field path ending at a number".into()))
}

impl Fields<'_> {
    /// `N` bytes of a scalar after its CDR alignment, in little-endian order.
    fn word<const N: usize>(&mut self, field: &str) -> Result<[u8; N], DecodeError> {
        self.align(N);
        let mut b: [u8; N] = self.bytes(N, field)?.try_into().expect("N bytes");
        if self.big_endian {
            b.reverse();
        }
        Ok(b)
    }

    /// One number of primitive `p`.
    fn number(&mut self, p: Primitive, field: &str) -> Result<f64, DecodeError> {
        Ok(match p {
            Primitive::Byte { signed } => {
                let b = self.u8(field)?;
                if signed {
                    b as i8 as f64
                } else {
                    b as f64
                }
            }
            Primitive::Int16 { signed } => {
                let b = self.word::<2>(field)?;
                if signed {
                    i16::from_le_bytes(b) as f64
                } else {
                    u16::from_le_bytes(b) as f64
                }
            }
            Primitive::Int32 { signed } => {
                let b = self.word::<4>(field)?;
                if signed {
                    i32::from_le_bytes(b) as f64
                } else {
                    u32::from_le_bytes(b) as f64
                }
            }
            Primitive::Int64 { signed } => {
                let b = self.word::<8>(field)?;
                if signed {
                    i64::from_le_bytes(b) as f64
                } else {
                    u64::from_le_bytes(b) as f64
                }
            }
            Primitive::Float32 => f32::from_le_bytes(self.word::<4>(field)?) as f64,
            Primitive::Float64 => f64::from_le_bytes(self.word::<8>(field)?),
            Primitive::String | Primitive::Time => {
                return Err(self.error(field, "a number".into()));
            }
        })
    }

    /// Steps over `field` of a message `defs` describes.
    fn skip(&mut self, defs: &Definitions, field: &Field) -> Result<(), DecodeError> {
        let name = field.name.as_str();
        let n = match field.count {
            Count::One => 1,
            Count::Fixed(n) => n,
            Count::Sequence => {
                let n = self.u32(name)? as usize;
                // Every element takes at least one byte: a damaged length cannot loop longer
                // than the message is.
                if n > self.data.len() - self.at.min(self.data.len()) {
                    return Err(self.error(
                        name,
                        format!(
                            "{n} elements in the {} bytes left",
                            self.data.len() - self.at
                        ),
                    ));
                }
                n
            }
        };
        match &field.ty {
            FieldType::Primitive(Primitive::String) => {
                for _ in 0..n {
                    self.string(name)?;
                }
            }
            FieldType::Primitive(Primitive::Time) => {
                for _ in 0..2 * n {
                    self.u32(name)?;
                }
            }
            FieldType::Primitive(p) => {
                if n > 0 {
                    self.align(p.size());
                }
                let bytes = n
                    .checked_mul(p.size())
                    .ok_or_else(|| self.error(name, format!("{n} elements overflow")))?;
                self.bytes(bytes, name)?;
            }
            FieldType::Message(ty) => {
                let fields = defs.types.get(ty).ok_or_else(|| {
                    self.error(name, format!("the definition of {ty} in the bag"))
                })?;
                for _ in 0..n {
                    for sub in fields {
                        self.skip(defs, sub)?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// What cotnav takes of sensor_msgs/BatteryState (noetic): voltage and current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryMsg {
    /// header.stamp, seconds.
    pub stamp: f64,
    /// Volts.
    pub voltage: f32,
    /// Amperes (positive when discharging, as cotnav's power.csv).
    pub current: f32,
}

/// Decodes sensor_msgs/BatteryState of ROS noetic (voltage, temperature, current, ...).
pub fn battery_state(data: &[u8], wire: Wire) -> Result<BatteryMsg, DecodeError> {
    let mut f = Fields::new(data, "sensor_msgs/BatteryState", wire)?;
    let stamp = f.header()?;
    let voltage = f.f32("voltage")?;
    f.f32("temperature")?;
    let current = f.f32("current")?;
    Ok(BatteryMsg {
        stamp,
        voltage,
        current,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damaged_field_count_is_refused_without_reserving_it() {
        // Found by tests/fuzz.rs: 4 billion fields once reserved 146 GB and aborted.
        let mut data = Vec::new();
        header(&mut data, 1, 0, "map");
        for v in [1u32, 1, u32::MAX] {
            data.extend(v.to_le_bytes());
        }
        let err = point_cloud2(&data, Wire::Ros1).unwrap_err().to_string();
        assert!(err.contains("fields.name"), "{err}");
    }

    fn header(out: &mut Vec<u8>, sec: u32, nsec: u32, frame: &str) {
        out.extend(7u32.to_le_bytes());
        out.extend(sec.to_le_bytes());
        out.extend(nsec.to_le_bytes());
        out.extend((frame.len() as u32).to_le_bytes());
        out.extend(frame.as_bytes());
    }

    #[test]
    fn an_image_is_read_in_place_and_a_short_one_names_its_field() {
        let mut bytes = Vec::new();
        header(&mut bytes, 12, 500_000_000, "cam");
        bytes.extend(1u32.to_le_bytes());
        bytes.extend(2u32.to_le_bytes());
        bytes.extend(4u32.to_le_bytes());
        bytes.extend(b"mono");
        bytes.push(0);
        bytes.extend(2u32.to_le_bytes());
        bytes.extend(2u32.to_le_bytes());
        bytes.extend([9u8, 8]);
        let msg = image(&bytes, Wire::Ros1).unwrap();
        assert_eq!(
            (msg.stamp, msg.height, msg.width, msg.encoding),
            (12.5, 1, 2, "mono")
        );
        assert_eq!(msg.data, &[9, 8]);
        assert_eq!(
            msg.data.as_ptr(),
            bytes[bytes.len() - 2..].as_ptr(),
            "no copy"
        );
        let short = image(&bytes[..bytes.len() - 1], Wire::Ros1).unwrap_err();
        assert_eq!(
            short.to_string(),
            format!(
                "sensor_msgs/Image field `data`: needs 2 bytes at offset {}, the message has {}",
                bytes.len() - 2,
                bytes.len() - 1
            )
        );
    }

    #[test]
    fn cdr_aligns_scalars_after_the_encapsulation_header_and_drops_string_nuls() {
        // geometry_msgs/TwistStamped in CDR, little-endian, laid out by hand: encapsulation
        // header; stamp sec 5, nanosec 0.5 s; frame_id "ab" (length 3 with its NUL); 3 bytes
        // of padding to 8-byte alignment (counted from after the header); linear (3, 4, 12).
        let mut data = vec![0u8, 1, 0, 0];
        data.extend(5i32.to_le_bytes());
        data.extend(500_000_000u32.to_le_bytes());
        data.extend(3u32.to_le_bytes());
        data.extend(b"ab\0");
        assert_eq!(data.len() - 4, 15);
        data.push(0);
        for v in [3.0f64, 4.0, 12.0] {
            data.extend(v.to_le_bytes());
        }
        let msg = twist_speed(&data, Wire::Cdr).unwrap();
        assert_eq!((msg.stamp, msg.speed), (5.5, 13.0));
        // Read as ROS1 the same bytes do not decode to it.
        assert_ne!(
            twist_speed(&data, Wire::Ros1).map(|m| m.speed).ok(),
            Some(13.0)
        );
        // A big-endian encapsulation reads its scalars big-endian.
        let mut big = vec![0u8, 0, 0, 0];
        big.extend((-1i32).to_be_bytes());
        big.extend(0u32.to_be_bytes());
        big.extend(1u32.to_be_bytes());
        big.push(0);
        big.extend([0u8; 3]);
        for v in [0.0f64, 0.0, 2.0] {
            big.extend(v.to_be_bytes());
        }
        let msg = twist_speed(&big, Wire::Cdr).unwrap();
        assert_eq!((msg.stamp, msg.speed), (-1.0, 2.0));
        let odd = twist_speed(&[0u8, 7, 0, 0], Wire::Cdr)
            .unwrap_err()
            .to_string();
        assert!(odd.contains("found kind 7"), "{odd}");
    }

    #[test]
    fn a_nested_field_is_read_past_cdr_padding_sequences_and_strings() {
        let defs = Definitions::parse(
            "test/msg/Outer",
            "uint8 a\nInner inner\n===\nMSG: test/Inner\nfloat64 x\nfloat32[] ys\nstring name\nfloat64 voltage\n",
        )
        .unwrap();
        let path = defs.locate("inner.voltage").unwrap();
        // CDR, little-endian: a at 0, x aligned to 8, ys' length and two floats, the name
        // "ab" with its NUL, voltage aligned to 8 again (offsets after the 4-byte header).
        let mut cdr = vec![0, 1, 0, 0, 7];
        cdr.extend([0; 7]);
        cdr.extend(1.5f64.to_le_bytes());
        cdr.extend(2u32.to_le_bytes());
        cdr.extend(0.25f32.to_le_bytes());
        cdr.extend(0.5f32.to_le_bytes());
        cdr.extend(3u32.to_le_bytes());
        cdr.extend(b"ab\0");
        cdr.extend([0; 5]);
        cdr.extend(12.5f64.to_le_bytes());
        assert_eq!(cdr.len(), 4 + 48);
        let (value, stamp) = numeric_field(&cdr, Wire::Cdr, &defs, &path).unwrap();
        assert_eq!((value, stamp), (12.5, None));
        // ROS1: packed, no NUL.
        let mut ros1 = vec![7];
        ros1.extend(1.5f64.to_le_bytes());
        ros1.extend(2u32.to_le_bytes());
        ros1.extend(0.25f32.to_le_bytes());
        ros1.extend(0.5f32.to_le_bytes());
        ros1.extend(2u32.to_le_bytes());
        ros1.extend(b"ab");
        ros1.extend((-3.25f64).to_le_bytes());
        let (value, _) = numeric_field(&ros1, Wire::Ros1, &defs, &path).unwrap();
        assert_eq!(value, -3.25);
        // A sequence longer than the message is refused, not looped over.
        let mut long = ros1.clone();
        long[9..13].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = numeric_field(&long, Wire::Ros1, &defs, &path).unwrap_err();
        assert!(err.to_string().contains("elements in the"), "{err}");
    }
}
