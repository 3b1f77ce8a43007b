//! Depth images as compressed_depth_image_transport publishes them (the `compressedDepth`
//! topics of ROS1 and ROS2 recordings): a sensor_msgs/CompressedImage whose format reads
//! `<encoding>; compressedDepth [png|rvl]`, whose data is a 12-byte configuration header
//! (int32 compression format, two float32 quantisation parameters) and then the image's 16-bit
//! values, coded as a PNG or with RVL (Wilson, *Fast Lossless Depth Image Compression*, 2017).
//!
//! The values are millimetres for a 16UC1 (or mono16) image; for a 32FC1 image (depth in metres,
//! as stereo cameras publish it) they are quantised inverse depth `v = a / d + b` (0: no return,
//! or beyond the publisher's `depth_max`), decoded as `d = a / (v - b)` with the header's `a`, `b`.
//!
//! # Example
//!
//! An RVL stream of the five values 0, 0, 5, 7, 0 (one little-endian 32-bit word of nibbles):
//! ```
//! use cotnav_ingest::compressed_depth::decode_rvl;
//! assert_eq!(decode_rvl(&[0x00, 0x41, 0xa1, 0x22], 5).unwrap(), [0, 0, 5, 7, 0]);
//! assert!(decode_rvl(&[0x00, 0x41, 0xa1, 0x22], 6).is_err());
//! ```

use image::{DynamicImage, ImageFormat, ImageReader};
use std::io::Cursor;

/// Bytes of the configuration header before the coded image.
pub const CONFIG_HEADER_BYTES: usize = 12;

/// Bytes of an RVL image's size (columns, then rows, each a little-endian u32) before its stream.
const RVL_SIZE_BYTES: usize = 8;

/// What a compressedDepth image's 16-bit values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthValues {
    /// 16UC1 or mono16 images: millimetres (0 = no return).
    Millimetres,
    /// 32FC1 images: quantised inverse depth, `d = a / (v - b)` metres (0 = no return).
    InverseDepth,
}

/// How the 16-bit values are coded after the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthCoding {
    /// A 16-bit greyscale PNG.
    Png,
    /// RVL: the image's size, then run lengths of zeros and zigzag deltas of the others in
    /// variable-length nibbles.
    Rvl,
}

/// A compressedDepth format string, as typed values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompressedDepthFormat {
    /// What the values are.
    pub values: DepthValues,
    /// How they are coded.
    pub coding: DepthCoding,
}

/// Why a compressedDepth image cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompressedDepthError {
    /// The format names an encoding or a coding this reader does not know.
    #[error(
        "`16UC1`, `mono16` or `32FC1` before `; compressedDepth` and nothing, `png` or `rvl` \
         after it, found format `{0}`"
    )]
    Format(String),
    /// The data is shorter than the header (and, for RVL, the image size after it).
    #[error("a {needed}-byte compressedDepth header, found {found} bytes")]
    Header {
        /// Bytes the header needs.
        needed: usize,
        /// Bytes the message has.
        found: usize,
    },
    /// The inverse-depth parameters cannot give a depth.
    #[error(
        "inverse-depth parameters with a > 0 (compressed_depth_image_transport writes \
         a = q (q + 1), b = 1 - a / depth_max), found a = {a}, b = {b}"
    )]
    Quantisation {
        /// The header's first parameter.
        a: f32,
        /// The header's second parameter.
        b: f32,
    },
    /// The PNG cannot be decoded, or is not 16-bit greyscale.
    #[error("a 16-bit greyscale PNG after the header: {0}")]
    Png(String),
    /// The RVL stream ends early or codes more values than the image has.
    #[error("an RVL stream of {pixels} values: {why}")]
    Rvl {
        /// Values the image declares.
        pixels: usize,
        /// What is wrong with the stream.
        why: &'static str,
    },
}

impl CompressedDepthFormat {
    /// The format of a CompressedImage's `format` string, or `None` where it is not
    /// compressedDepth's (a plain `png` of 16-bit millimetres, say). A bare `compressedDepth`
    /// (ROS1 melodic, ROS2 humble) is PNG.
    pub fn parse(format: &str) -> Result<Option<Self>, CompressedDepthError> {
        let Some((encoding, rest)) = format.split_once(';') else {
            return Ok(None);
        };
        let Some(coding) = rest.trim().strip_prefix("compressedDepth") else {
            return Ok(None);
        };
        let refused = || CompressedDepthError::Format(format.to_owned());
        let values = match encoding.trim() {
            "16UC1" | "mono16" => DepthValues::Millimetres,
            "32FC1" => DepthValues::InverseDepth,
            _ => return Err(refused()),
        };
        let coding = match coding.trim() {
            "" | "png" => DepthCoding::Png,
            "rvl" => DepthCoding::Rvl,
            _ => return Err(refused()),
        };
        Ok(Some(Self { values, coding }))
    }
}

/// A compressedDepth image whose header is read and whose values are still coded.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedDepth<'a> {
    format: CompressedDepthFormat,
    /// The header's quantisation parameters `a`, `b` (used for inverse depth only).
    quantisation: (f32, f32),
    /// The coded values after the header (after RVL's size too).
    coded: &'a [u8],
    /// RVL's declared size (columns, rows).
    rvl_size: Option<(u32, u32)>,
}

impl<'a> CompressedDepth<'a> {
    /// Reads the header of `data`, a message of `format`.
    pub fn new(
        format: CompressedDepthFormat,
        data: &'a [u8],
    ) -> Result<Self, CompressedDepthError> {
        let needed = CONFIG_HEADER_BYTES
            + match format.coding {
                DepthCoding::Png => 0,
                DepthCoding::Rvl => RVL_SIZE_BYTES,
            };
        if data.len() < needed {
            return Err(CompressedDepthError::Header {
                needed,
                found: data.len(),
            });
        }
        let word = |at: usize| [data[at], data[at + 1], data[at + 2], data[at + 3]];
        let quantisation = (f32::from_le_bytes(word(4)), f32::from_le_bytes(word(8)));
        if format.values == DepthValues::InverseDepth {
            let (a, b) = quantisation;
            if !(a > 0.0 && a.is_finite() && b.is_finite()) {
                return Err(CompressedDepthError::Quantisation { a, b });
            }
        }
        let rvl_size = (format.coding == DepthCoding::Rvl).then(|| {
            (
                u32::from_le_bytes(word(CONFIG_HEADER_BYTES)),
                u32::from_le_bytes(word(CONFIG_HEADER_BYTES + 4)),
            )
        });
        Ok(Self {
            format,
            quantisation,
            coded: &data[needed..],
            rvl_size,
        })
    }

    /// The image's width and height as its coding declares them, before any value is decoded.
    pub fn size(&self) -> Result<(u32, u32), CompressedDepthError> {
        match self.rvl_size {
            Some(size) => Ok(size),
            None => ImageReader::with_format(Cursor::new(self.coded), ImageFormat::Png)
                .into_dimensions()
                .map_err(|e| CompressedDepthError::Png(e.to_string())),
        }
    }

    /// The image as cotnav's 16-bit depth: millimetres as they are; inverse depth through
    /// `metres_to_raw` (a camera's `depth_raw`), 0 where there is no return. Check [`Self::size`]
    /// against the camera first: an RVL header may declare any size, and its values are
    /// allocated for it.
    pub fn decode(
        &self,
        metres_to_raw: impl Fn(f64) -> u16,
    ) -> Result<image::ImageBuffer<image::Luma<u16>, Vec<u16>>, CompressedDepthError> {
        let (width, height, mut values) = match self.rvl_size {
            Some((w, h)) => (w, h, decode_rvl(self.coded, w as usize * h as usize)?),
            None => {
                let png = image::load_from_memory_with_format(self.coded, ImageFormat::Png)
                    .map_err(|e| CompressedDepthError::Png(e.to_string()))?;
                match png {
                    DynamicImage::ImageLuma16(image) => {
                        (image.width(), image.height(), image.into_raw())
                    }
                    other => {
                        return Err(CompressedDepthError::Png(format!(
                            "found a {:?} PNG",
                            other.color()
                        )))
                    }
                }
            }
        };
        if self.format.values == DepthValues::InverseDepth {
            let (a, b) = self.quantisation;
            for v in &mut values {
                if *v != 0 {
                    let metres = a / (*v as f32 - b);
                    *v = if metres.is_finite() && metres > 0.0 {
                        metres_to_raw(metres as f64)
                    } else {
                        0
                    };
                }
            }
        }
        Ok(image::ImageBuffer::from_raw(width, height, values).expect("decoded size"))
    }
}

/// Reads RVL's nibbles: 32-bit little-endian words, each read from its most significant
/// nibble down.
struct Nibbles<'a> {
    words: std::slice::ChunksExact<'a, u8>,
    word: u32,
    left: u32,
}

impl Nibbles<'_> {
    fn next(&mut self) -> Option<u32> {
        if self.left == 0 {
            let w = self.words.next()?;
            self.word = u32::from_le_bytes([w[0], w[1], w[2], w[3]]);
            self.left = 8;
        }
        let nibble = self.word >> 28;
        self.word <<= 4;
        self.left -= 1;
        Some(nibble)
    }

    /// One variable-length value: 3 bits a nibble, least significant first, while the nibble's
    /// high bit says more follow. `None` where the stream ends, or the value would pass 32 bits.
    fn value(&mut self) -> Option<u32> {
        let mut value = 0u64;
        for shift in (0..33).step_by(3) {
            let nibble = self.next()?;
            value |= u64::from(nibble & 0x7) << shift;
            if nibble & 0x8 == 0 {
                return u32::try_from(value).ok();
            }
        }
        None
    }
}

/// Decodes an RVL stream of `pixels` 16-bit values: alternating runs (a count of zeros, a count
/// of non-zero values, then each of those as the zigzag-coded difference from the previous
/// non-zero value), as compressed_depth_image_transport's `RvlCodec` writes them.
pub fn decode_rvl(stream: &[u8], pixels: usize) -> Result<Vec<u16>, CompressedDepthError> {
    let fail = |why| CompressedDepthError::Rvl { pixels, why };
    let mut nibbles = Nibbles {
        words: stream.chunks_exact(4),
        word: 0,
        left: 0,
    };
    let mut out = Vec::with_capacity(pixels);
    let mut previous = 0u16;
    const ENDS: &str = "it ends before the last value";
    while out.len() < pixels {
        let zeros = nibbles.value().ok_or_else(|| fail(ENDS))? as usize;
        let nonzeros = nibbles.value().ok_or_else(|| fail(ENDS))? as usize;
        if zeros.saturating_add(nonzeros) > pixels - out.len() {
            return Err(fail("a run goes past the last value"));
        }
        out.resize(out.len() + zeros, 0);
        for _ in 0..nonzeros {
            let zigzag = nibbles.value().ok_or_else(|| fail(ENDS))?;
            let delta = (zigzag >> 1) as i32 ^ -((zigzag & 1) as i32);
            previous = (previous as i32).wrapping_add(delta) as u16;
            out.push(previous);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Streams written by compressed_depth_image_transport's own `RvlCodec::CompressRVL`
    /// (image_transport_plugins, rolling), compiled outside this repository; the first two are
    /// also worked out by hand in the comments.
    #[test]
    fn rvl_streams_of_the_reference_encoder_decode_to_their_values() {
        // zeros 2 | nonzeros 2 | 5 (zigzag 10: nibbles A 1) | 7 (delta 2, zigzag 4) | zeros 1 |
        // nonzeros 0: nibbles 2 2 A 1 4 1 0, padded to one word 0x22A14100.
        assert_eq!(
            decode_rvl(&[0x00, 0x41, 0xa1, 0x22], 5).unwrap(),
            [0, 0, 5, 7, 0]
        );
        // zeros 0 | nonzeros 1 | 300 (zigzag 600: nibbles 8 B 9 1) | zeros 1 | nonzeros 1 |
        // 299 (delta -1, zigzag 1): words 0x018B9111, 0x10000000.
        assert_eq!(
            decode_rvl(&[0x11, 0x91, 0x8b, 0x01, 0x00, 0x00, 0x00, 0x10], 3).unwrap(),
            [300, 0, 299]
        );
        assert_eq!(decode_rvl(&[0x00, 0x00, 0x00, 0x30], 3).unwrap(), [0, 0, 0]);
        // The largest value and a delta back down to 1 (-65534).
        assert_eq!(
            decode_rvl(&[0xf3, 0xff, 0xef, 0x01, 0xf3, 0xff, 0xbf, 0x11], 3).unwrap(),
            [65535, 0, 1]
        );
    }

    #[test]
    fn damaged_rvl_streams_are_refused_never_read_past() {
        let stream = [0x11, 0x91, 0x8b, 0x01, 0x00, 0x00, 0x00, 0x10];
        // Cut at a word, cut mid-word (the partial word is never read), or asked for more.
        for (bytes, pixels) in [(4, 3), (7, 3), (8, 4)] {
            let err = decode_rvl(&stream[..bytes], pixels).unwrap_err();
            assert_eq!(
                err.to_string(),
                format!("an RVL stream of {pixels} values: it ends before the last value")
            );
        }
        // Asked for fewer values than its runs hold.
        let err = decode_rvl(&stream, 2).unwrap_err();
        assert!(
            err.to_string().ends_with("a run goes past the last value"),
            "{err}"
        );
        // A run length whose nibbles all say "more": more than 32 bits.
        assert!(decode_rvl(&[0xff; 16], 10).is_err());
        // Every stream of a deterministic pseudo-random sweep is decoded or refused.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for len in 0..200 {
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    state as u8
                })
                .collect();
            for pixels in [0, 1, 7, 64, 1000] {
                if let Ok(values) = decode_rvl(&bytes, pixels) {
                    assert_eq!(values.len(), pixels);
                }
            }
        }
    }

    #[test]
    fn formats_of_every_publisher_version_are_told_apart() {
        let parse = |f: &str| CompressedDepthFormat::parse(f).unwrap();
        let format = |values, coding| Some(CompressedDepthFormat { values, coding });
        use {DepthCoding::*, DepthValues::*};
        assert_eq!(parse("16UC1; compressedDepth"), format(Millimetres, Png));
        assert_eq!(
            parse("16UC1; compressedDepth png"),
            format(Millimetres, Png)
        );
        assert_eq!(
            parse("mono16; compressedDepth rvl"),
            format(Millimetres, Rvl)
        );
        assert_eq!(parse("32FC1; compressedDepth"), format(InverseDepth, Png));
        assert_eq!(
            parse("32FC1; compressedDepth rvl"),
            format(InverseDepth, Rvl)
        );
        assert_eq!(parse("png"), None);
        assert_eq!(parse("16UC1; png compressed"), None);
        for bad in ["8UC1; compressedDepth", "16UC1; compressedDepth zstd"] {
            assert_eq!(
                CompressedDepthFormat::parse(bad).unwrap_err(),
                CompressedDepthError::Format(bad.into())
            );
        }
    }

    fn message(a: f32, b: f32, coded: &[u8]) -> Vec<u8> {
        let mut data = 0i32.to_le_bytes().to_vec();
        data.extend(a.to_le_bytes());
        data.extend(b.to_le_bytes());
        data.extend(coded);
        data
    }

    /// 32FC1 depth quantised with compressed_depth_image_transport's defaults (depth_max 10 m,
    /// depth_quantization 100: a = 10100, b = -1009), worked out by hand: v = 19191 is 0.5 m,
    /// 2029 is 3.3 m (10100 / 3038 = 3.3246 m rounds to 3325 mm), 1 is 10 m.
    #[test]
    fn inverse_depth_decodes_to_metres_through_the_header_parameters() {
        let format = CompressedDepthFormat {
            values: DepthValues::InverseDepth,
            coding: DepthCoding::Rvl,
        };
        // (cols 4, rows 1), zeros 0 | nonzeros 3 | 19191 | 2029 | 1 | zeros 1 | nonzeros 0,
        // each value a zigzag delta from the one before.
        let mut coded = 4u32.to_le_bytes().to_vec();
        coded.extend(1u32.to_le_bytes());
        let mut nibbles = vec![0u32, 3];
        let mut previous = 0i32;
        for v in [19191i32, 2029, 1] {
            let delta = v - previous;
            let mut zigzag = ((delta << 1) ^ (delta >> 31)) as u32;
            previous = v;
            loop {
                let more = zigzag >> 3 != 0;
                nibbles.push(zigzag & 7 | if more { 8 } else { 0 });
                zigzag >>= 3;
                if !more {
                    break;
                }
            }
        }
        nibbles.extend([1, 0]);
        for word in nibbles.chunks(8) {
            let w = word
                .iter()
                .chain(std::iter::repeat(&0))
                .take(8)
                .fold(0u32, |w, n| w << 4 | n);
            coded.extend(w.to_le_bytes());
        }
        let data = message(10100.0, -1009.0, &coded);
        let image = CompressedDepth::new(format, &data).unwrap();
        assert_eq!(image.size().unwrap(), (4, 1));
        let millimetres = |m: f64| (m * 1000.0).round() as u16;
        assert_eq!(
            image.decode(millimetres).unwrap().into_raw(),
            [500, 3325, 10000, 0]
        );
        // Parameters that cannot give a depth, and a header cut short.
        assert_eq!(
            CompressedDepth::new(format, &message(0.0, 1.0, &coded)).unwrap_err(),
            CompressedDepthError::Quantisation { a: 0.0, b: 1.0 }
        );
        assert_eq!(
            CompressedDepth::new(format, &data[..19]).unwrap_err(),
            CompressedDepthError::Header {
                needed: 20,
                found: 19
            }
        );
    }
}
