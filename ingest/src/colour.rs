//! The colour images of sensor_msgs/Image as cotnav's 8-bit RGB: every 8-bit encoding of ROS's
//! `sensor_msgs/image_encodings` that colour cameras publish, converted as cv_bridge converts
//! them to `rgb8`: packed RGB, BGR and their alpha variants, mono8 (grey on every channel), the
//! four Bayer mosaics of raw industrial cameras (bilinear demosaicing), and the packed 4:2:2
//! Y'CbCr of USB and V4L2 cameras (`uyvy`/`yuv422`, `yuyv`/`yuv422_yuy2`; ITU-R BT.601, video
//! range, as OpenCV decodes them).
//!
//! # Example
//!
//! A 2x2 `bayer_rggb8` mosaic of one colour demosaics to that colour on every pixel:
//! ```
//! use cotnav_ingest::colour::ColourEncoding;
//! let bayer = ColourEncoding::parse("bayer_rggb8").unwrap();
//! let rgb = bayer.to_rgb(2, 2, &[200, 100, 100, 50], 2);
//! assert_eq!(rgb, [200, 100, 50].repeat(4));
//! ```

/// Where a Bayer mosaic's colours lie: the colours of its top-left 2x2 cell, row by row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BayerPattern {
    /// `bayer_rggb8`: red, green / green, blue.
    Rggb,
    /// `bayer_bggr8`: blue, green / green, red.
    Bggr,
    /// `bayer_gbrg8`: green, blue / red, green.
    Gbrg,
    /// `bayer_grbg8`: green, red / blue, green.
    Grbg,
}

/// Channels of an RGB pixel.
const RED: usize = 0;
const GREEN: usize = 1;
const BLUE: usize = 2;

impl BayerPattern {
    /// The channel sampled at pixel (x, y).
    fn channel(self, x: usize, y: usize) -> usize {
        let cell = match self {
            BayerPattern::Rggb => [RED, GREEN, GREEN, BLUE],
            BayerPattern::Bggr => [BLUE, GREEN, GREEN, RED],
            BayerPattern::Gbrg => [GREEN, BLUE, RED, GREEN],
            BayerPattern::Grbg => [GREEN, RED, BLUE, GREEN],
        };
        cell[(y % 2) * 2 + x % 2]
    }
}

/// How the pixels of a sensor_msgs/Image colour image are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColourEncoding {
    /// `rgb8`: red, green, blue.
    Rgb8,
    /// `bgr8` (OpenCV's order): blue, green, red.
    Bgr8,
    /// `rgba8`: red, green, blue, alpha (dropped).
    Rgba8,
    /// `bgra8` (a ZED camera's): blue, green, red, alpha (dropped).
    Bgra8,
    /// `mono8`: one grey value, put on every channel.
    Mono8,
    /// `bayer_*8`: one colour per pixel in a Bayer mosaic.
    Bayer(BayerPattern),
    /// `uyvy` or `yuv422`: a pair of pixels as Cb, Y'0, Cr, Y'1.
    Uyvy,
    /// `yuyv` or `yuv422_yuy2`: a pair of pixels as Y'0, Cb, Y'1, Cr.
    Yuyv,
}

impl ColourEncoding {
    /// The names [`ColourEncoding::parse`] reads, for messages.
    pub const NAMES: &'static str = "rgb8, bgr8, rgba8, bgra8, mono8, bayer_rggb8, bayer_bggr8, \
                                     bayer_gbrg8, bayer_grbg8, uyvy (yuv422) or yuyv (yuv422_yuy2)";

    /// The encoding of an image_encodings name, `None` for any other.
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "rgb8" => Self::Rgb8,
            "bgr8" => Self::Bgr8,
            "rgba8" => Self::Rgba8,
            "bgra8" => Self::Bgra8,
            "mono8" => Self::Mono8,
            "bayer_rggb8" => Self::Bayer(BayerPattern::Rggb),
            "bayer_bggr8" => Self::Bayer(BayerPattern::Bggr),
            "bayer_gbrg8" => Self::Bayer(BayerPattern::Gbrg),
            "bayer_grbg8" => Self::Bayer(BayerPattern::Grbg),
            "uyvy" | "yuv422" => Self::Uyvy,
            "yuyv" | "yuv422_yuy2" => Self::Yuyv,
            _ => return None,
        })
    }

    /// Bytes of one pixel in a row (a 4:2:2 pair's four bytes shared by its two pixels).
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Rgba8 | Self::Bgra8 => 4,
            Self::Mono8 | Self::Bayer(_) => 1,
            Self::Uyvy | Self::Yuyv => 2,
        }
    }

    /// Whether the width must be even (4:2:2 stores pixels in pairs).
    pub fn needs_even_width(self) -> bool {
        matches!(self, Self::Uyvy | Self::Yuyv)
    }

    /// The `width` x `height` image of rows `step` bytes apart in `data` as interleaved RGB.
    /// `data` holds `height` rows of at least `width` pixels each (the caller checks this, and
    /// an even width for 4:2:2).
    pub fn to_rgb(self, width: usize, height: usize, data: &[u8], step: usize) -> Vec<u8> {
        let rows =
            || (0..height).map(|y| &data[y * step..y * step + width * self.bytes_per_pixel()]);
        let mut rgb = Vec::with_capacity(width * height * 3);
        match self {
            Self::Rgb8 => rows().for_each(|row| rgb.extend_from_slice(row)),
            Self::Bgr8 | Self::Rgba8 | Self::Bgra8 => {
                let (n, order) = match self {
                    Self::Bgr8 => (3, [2, 1, 0]),
                    Self::Rgba8 => (4, [0, 1, 2]),
                    _ => (4, [2, 1, 0]),
                };
                for row in rows() {
                    for px in row.chunks_exact(n) {
                        rgb.extend(order.map(|c| px[c]));
                    }
                }
            }
            Self::Mono8 => rows().for_each(|row| rgb.extend(row.iter().flat_map(|&g| [g; 3]))),
            Self::Bayer(pattern) => demosaic(pattern, width, height, data, step, &mut rgb),
            Self::Uyvy | Self::Yuyv => {
                // Byte offsets of Y'0, Cb, Y'1, Cr in a pair.
                let [y0, cb, y1, cr] = if self == Self::Uyvy {
                    [1, 0, 3, 2]
                } else {
                    [0, 1, 2, 3]
                };
                for row in rows() {
                    for pair in row.chunks_exact(4) {
                        rgb.extend(bt601(pair[y0], pair[cb], pair[cr]));
                        rgb.extend(bt601(pair[y1], pair[cb], pair[cr]));
                    }
                }
            }
        }
        rgb
    }
}

/// Y'CbCr of ITU-R BT.601 in video range (Y' 16-235, Cb and Cr 16-240 around 128) as RGB.
fn bt601(y: u8, cb: u8, cr: u8) -> [u8; 3] {
    let luma = 1.164_383 * (f32::from(y) - 16.0).max(0.0);
    let (cb, cr) = (f32::from(cb) - 128.0, f32::from(cr) - 128.0);
    [
        luma + 1.596_027 * cr,
        luma - 0.391_762 * cb - 0.812_968 * cr,
        luma + 2.017_232 * cb,
    ]
    .map(|v| v.round().clamp(0.0, 255.0) as u8)
}

/// The neighbour index `i` of a row or column of `n`, mirrored at the borders without repeating
/// the edge (-1 is 1, n is n - 2), which keeps a Bayer mosaic's colours where they were.
fn mirror(i: isize, n: usize) -> usize {
    let last = n as isize - 1;
    let j = if i < 0 {
        -i
    } else if i > last {
        2 * last - i
    } else {
        i
    };
    j.clamp(0, last.max(0)) as usize
}

/// Bilinear demosaicing: each missing colour of a pixel is the mean of the nearest pixels that
/// sampled it (the four beside or the four diagonal for green and for red at blue and back; the
/// two in its row or its column at green).
fn demosaic(
    pattern: BayerPattern,
    width: usize,
    height: usize,
    data: &[u8],
    step: usize,
    rgb: &mut Vec<u8>,
) {
    let at = |x: isize, y: isize| u16::from(data[mirror(y, height) * step + mirror(x, width)]);
    let mean2 = |a: u16, b: u16| (a + b).div_ceil(2) as u8;
    let mean4 = |a: u16, b: u16, c: u16, d: u16| ((a + b + c + d + 2) / 4) as u8;
    for y in 0..height {
        for x in 0..width {
            let site = pattern.channel(x, y);
            let (xi, yi) = (x as isize, y as isize);
            let mut px = [0u8; 3];
            px[site] = at(xi, yi) as u8;
            if site == GREEN {
                let beside = pattern.channel(mirror(xi + 1, width), y);
                let above = pattern.channel(x, mirror(yi + 1, height));
                px[beside] = mean2(at(xi - 1, yi), at(xi + 1, yi));
                px[above] = mean2(at(xi, yi - 1), at(xi, yi + 1));
            } else {
                let other = RED + BLUE - site;
                px[GREEN] = mean4(
                    at(xi - 1, yi),
                    at(xi + 1, yi),
                    at(xi, yi - 1),
                    at(xi, yi + 1),
                );
                px[other] = mean4(
                    at(xi - 1, yi - 1),
                    at(xi + 1, yi - 1),
                    at(xi - 1, yi + 1),
                    at(xi + 1, yi + 1),
                );
            }
            rgb.extend(px);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_reads_back_and_others_are_refused() {
        for name in ColourEncoding::NAMES
            .split([',', ' ', '(', ')'])
            .filter(|n| !n.is_empty() && *n != "or")
        {
            assert!(ColourEncoding::parse(name).is_some(), "{name}");
        }
        for other in ["8UC3", "rgb16", "bayer_rggb16", "nv12", ""] {
            assert_eq!(ColourEncoding::parse(other), None, "{other}");
        }
    }

    #[test]
    fn packed_encodings_reorder_and_drop_alpha_past_the_row_padding() {
        // Two pixels a row, one padding byte after each row.
        let bgra = [3, 2, 1, 99, 6, 5, 4, 99, 0, 9, 8, 7, 99, 12, 11, 10, 99, 0];
        let rgb: Vec<u8> = (1..=12).collect();
        let enc = |n| ColourEncoding::parse(n).unwrap();
        assert_eq!(enc("bgra8").to_rgb(2, 2, &bgra, 9), rgb);
        let rgba: Vec<u8> = bgra
            .chunks(9)
            .flat_map(|r| [r[2], r[1], r[0], 99, r[6], r[5], r[4], 99, 0])
            .collect();
        assert_eq!(enc("rgba8").to_rgb(2, 2, &rgba, 9), rgb);
        let bgr = [3, 2, 1, 6, 5, 4, 0, 9, 8, 7, 12, 11, 10, 0];
        assert_eq!(enc("bgr8").to_rgb(2, 2, &bgr, 7), rgb);
        assert_eq!(
            enc("mono8").to_rgb(2, 1, &[7, 250], 2),
            [7, 7, 7, 250, 250, 250]
        );
    }

    /// Video-range BT.601 worked out by hand: black (16, 128, 128), white (235), and a pure red
    /// whose Y'CbCr is (81, 90, 240): R = 1.164383 * 65 + 1.596027 * 112 = 254.44.
    #[test]
    fn four_two_two_pixels_share_their_pair_s_chroma() {
        let uyvy = ColourEncoding::parse("yuv422").unwrap();
        assert_eq!(
            uyvy.to_rgb(2, 1, &[128, 16, 128, 235], 4),
            [0, 0, 0, 255, 255, 255]
        );
        assert_eq!(
            uyvy.to_rgb(2, 1, &[90, 81, 240, 81], 4),
            [254, 0, 0, 254, 0, 0]
        );
        let yuyv = ColourEncoding::parse("yuyv").unwrap();
        assert_eq!(
            yuyv.to_rgb(2, 1, &[81, 90, 81, 240], 4),
            [254, 0, 0, 254, 0, 0]
        );
    }

    /// A 4x4 `bayer_grbg8` mosaic worked out by hand: a green pixel takes the two beside it and
    /// the two above and below, a red one its four neighbours' green and four diagonals' blue,
    /// and the corners mirror the neighbours they lack.
    #[test]
    fn bayer_demosaicing_is_the_mean_of_the_nearest_samples() {
        #[rustfmt::skip]
        let mosaic = [
            10, 20, 30, 40,
            50, 60, 70, 80,
            90, 100, 110, 120,
            130, 140, 150, 160,
        ];
        let rgb = ColourEncoding::Bayer(BayerPattern::Grbg).to_rgb(4, 4, &mosaic, 4);
        let px = |x: usize, y: usize| {
            [
                rgb[(y * 4 + x) * 3],
                rgb[(y * 4 + x) * 3 + 1],
                rgb[(y * 4 + x) * 3 + 2],
            ]
        };
        // (1, 1): row 1 is B G B G, so blue beside it (50, 70) and red above and below (20, 100).
        assert_eq!(px(1, 1), [60, 60, 60]);
        // (1, 2): row 2 is G R G R, so (1, 2) is red: green (90 + 110 + 60 + 140) / 4, blue the
        // diagonals (50 + 70 + 130 + 150) / 4.
        assert_eq!(px(1, 2), [100, 100, 100]);
        // (0, 0), green in a G R row: red from (1, 0) twice, blue from (0, 1) twice.
        assert_eq!(px(0, 0), [20, 10, 50]);
        // (3, 3) green in a B G row: blue (150, mirrored 150), red (120, mirrored 120).
        assert_eq!(px(3, 3), [120, 160, 150]);
    }
}
