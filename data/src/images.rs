//! The dataset's images: 8-bit RGB, 16-bit depth, and 16-bit COT images (labels and `gt/`,
//! COT = value / 1000, 0 = unknown), read with their size and type checked and written atomically.

use crate::error::{DataError, Result};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ColorType, DynamicImage, ImageBuffer, ImageEncoder, Luma};
use std::path::Path;

/// An 8-bit RGB image.
pub type RgbImage = image::RgbImage;
/// A 16-bit single-channel image (depth in units of `depth_scale`, or COT × 1000).
pub type Gray16Image = ImageBuffer<Luma<u16>, Vec<u16>>;
/// An 8-bit single-channel image (class indices, masks).
pub type Gray8Image = image::GrayImage;

/// Scale of the 16-bit COT encoding: COT = value / `COT_SCALE`.
pub const COT_SCALE: f64 = 1000.0;

/// The 16-bit value encoding a COT (0 stays unknown; positive COTs never round to 0).
pub fn encode_cot(cot: f64) -> u16 {
    if cot.is_nan() || cot <= 0.0 {
        return 0;
    }
    (cot * COT_SCALE).round().clamp(1.0, u16::MAX as f64) as u16
}

/// The COT a 16-bit value encodes, `None` for unknown.
pub fn decode_cot(value: u16) -> Option<f64> {
    (value != 0).then(|| value as f64 / COT_SCALE)
}

fn decode(path: &Path) -> Result<DynamicImage> {
    image::ImageReader::open(path)
        .map_err(|e| DataError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| DataError::io(path, e))?
        .decode()
        .map_err(|e| DataError::format(path, "image data", format!("not a decodable PNG: {e}")))
}

fn check_size(path: &Path, found: (u32, u32), expected: Option<(u32, u32)>) -> Result<()> {
    match expected {
        Some(size) if size != found => Err(DataError::format(
            path,
            "image size",
            format!(
                "found {}x{} (width x height), expected {}x{} as in dataset.toml",
                found.0, found.1, size.0, size.1
            ),
        )),
        _ => Ok(()),
    }
}

/// Reads an 8-bit RGB PNG (8-bit grey or RGBA are converted), checking its size when given.
pub fn read_rgb(path: &Path, expected: Option<(u32, u32)>) -> Result<RgbImage> {
    let image = decode(path)?;
    check_size(path, (image.width(), image.height()), expected)?;
    match image {
        DynamicImage::ImageRgb8(rgb) => Ok(rgb),
        DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_) => Ok(image.to_rgb8()),
        other => Err(DataError::format(
            path,
            "colour type",
            format!("found {:?}, expected 8-bit RGB", other.color()),
        )),
    }
}

/// Reads a 16-bit single-channel PNG (depth or COT), checking its size when given.
pub fn read_gray16(path: &Path, expected: Option<(u32, u32)>) -> Result<Gray16Image> {
    let image = decode(path)?;
    check_size(path, (image.width(), image.height()), expected)?;
    match image {
        DynamicImage::ImageLuma16(gray) => Ok(gray),
        other => Err(DataError::format(
            path,
            "colour type",
            format!("found {:?}, expected 16-bit greyscale", other.color()),
        )),
    }
}

/// Reads an 8-bit single-channel PNG, checking its size when given.
pub fn read_gray8(path: &Path, expected: Option<(u32, u32)>) -> Result<Gray8Image> {
    let image = decode(path)?;
    check_size(path, (image.width(), image.height()), expected)?;
    match image {
        DynamicImage::ImageLuma8(gray) => Ok(gray),
        other => Err(DataError::format(
            path,
            "colour type",
            format!("found {:?}, expected 8-bit greyscale", other.color()),
        )),
    }
}

fn encode(path: &Path, bytes: &[u8], width: u32, height: u32, color: ColorType) -> Result<()> {
    let mut out = Vec::with_capacity(bytes.len() / 2);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(bytes, width, height, color.into())
        .map_err(|e| DataError::format(path, "encoding", e.to_string()))?;
    crate::atomic::write_file_atomic(path, &out)
}

/// Writes an 8-bit RGB PNG atomically.
pub fn write_rgb(path: &Path, image: &RgbImage) -> Result<()> {
    encode(
        path,
        image.as_raw(),
        image.width(),
        image.height(),
        ColorType::Rgb8,
    )
}

/// Writes a 16-bit single-channel PNG atomically.
pub fn write_gray16(path: &Path, image: &Gray16Image) -> Result<()> {
    let bytes: Vec<u8> = image
        .as_raw()
        .iter()
        .flat_map(|v| v.to_ne_bytes())
        .collect();
    encode(path, &bytes, image.width(), image.height(), ColorType::L16)
}

/// Writes an 8-bit single-channel PNG atomically.
pub fn write_gray8(path: &Path, image: &Gray8Image) -> Result<()> {
    encode(
        path,
        image.as_raw(),
        image.width(),
        image.height(),
        ColorType::L8,
    )
}
