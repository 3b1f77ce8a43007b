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
//! let rgb = bayer.to_rgb(2, 2, &[200, 100, 100, 50], 2, false);
//! assert_eq!(rgb, [200, 100, 50].repeat(4));
//! ```

use rayon::prelude::*;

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
    /// `rgb16`: red, green, blue of 16 bits (scaled to 8 as cv_bridge does, by 255 / 65535).
    Rgb16,
    /// `bgr16`: blue, green, red of 16 bits.
    Bgr16,
    /// `rgba16`: red, green, blue, alpha (dropped) of 16 bits.
    Rgba16,
    /// `bgra16`: blue, green, red, alpha (dropped) of 16 bits.
    Bgra16,
    /// `mono16` as a colour camera's (a grey industrial camera): one 16-bit grey value.
    Mono16,
}

impl ColourEncoding {
    /// The names [`ColourEncoding::parse`] reads, for messages.
    pub const NAMES: &'static str = "rgb8, bgr8, rgba8, bgra8, mono8, bayer_rggb8, bayer_bggr8, \
                                     bayer_gbrg8, bayer_grbg8, uyvy (yuv422), yuyv (yuv422_yuy2), \
                                     rgb16, bgr16, rgba16, bgra16 or mono16";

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
            "rgb16" => Self::Rgb16,
            "bgr16" => Self::Bgr16,
            "rgba16" => Self::Rgba16,
            "bgra16" => Self::Bgra16,
            "mono16" => Self::Mono16,
            _ => return None,
        })
    }

    /// Bytes of one pixel in a row (a 4:2:2 pair's four bytes shared by its two pixels).
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Rgba8 | Self::Bgra8 => 4,
            Self::Mono8 | Self::Bayer(_) => 1,
            Self::Uyvy | Self::Yuyv | Self::Mono16 => 2,
            Self::Rgb16 | Self::Bgr16 => 6,
            Self::Rgba16 | Self::Bgra16 => 8,
        }
    }

    /// Whether the width must be even (4:2:2 stores pixels in pairs).
    pub fn needs_even_width(self) -> bool {
        matches!(self, Self::Uyvy | Self::Yuyv)
    }

    /// The `width` x `height` image of rows `step` bytes apart in `data` as interleaved RGB,
    /// 16-bit values read big-endian where `big_endian`. `data` holds `height` rows of at least
    /// `width` pixels each (the caller checks this, and an even width for 4:2:2). Rows are
    /// converted in parallel.
    pub fn to_rgb(
        self,
        width: usize,
        height: usize,
        data: &[u8],
        step: usize,
        big_endian: bool,
    ) -> Vec<u8> {
        let mut rgb = vec![0u8; width * height * 3];
        if width == 0 {
            return rgb;
        }
        let row_bytes = width * self.bytes_per_pixel();
        let ycbcr = matches!(self, Self::Uyvy | Self::Yuyv).then(Bt601::new);
        rgb.par_chunks_mut(width * 3)
            .enumerate()
            .for_each(|(y, out)| {
                let row = &data[y * step..y * step + row_bytes];
                match self {
                    Self::Rgb8 => out.copy_from_slice(row),
                    Self::Bgr8 => reorder(row, 3, [2, 1, 0], out),
                    Self::Rgba8 => reorder(row, 4, [0, 1, 2], out),
                    Self::Bgra8 => reorder(row, 4, [2, 1, 0], out),
                    Self::Mono8 => {
                        for (px, &g) in out.chunks_exact_mut(3).zip(row) {
                            px.fill(g);
                        }
                    }
                    Self::Bayer(pattern) => {
                        demosaic_row(pattern, (width, height), data, step, y, out)
                    }
                    Self::Rgb16 => reorder16(row, 3, [0, 1, 2], big_endian, out),
                    Self::Bgr16 => reorder16(row, 3, [2, 1, 0], big_endian, out),
                    Self::Rgba16 => reorder16(row, 4, [0, 1, 2], big_endian, out),
                    Self::Bgra16 => reorder16(row, 4, [2, 1, 0], big_endian, out),
                    Self::Mono16 => reorder16(row, 1, [0, 0, 0], big_endian, out),
                    Self::Uyvy | Self::Yuyv => {
                        // Byte offsets of Y'0, Cb, Y'1, Cr in a pair.
                        let [y0, cb, y1, cr] = if self == Self::Uyvy {
                            [1, 0, 3, 2]
                        } else {
                            [0, 1, 2, 3]
                        };
                        let table = ycbcr.as_ref().expect("the Y'CbCr tables");
                        for (pixels, pair) in out.chunks_exact_mut(6).zip(row.chunks_exact(4)) {
                            table.rgb(pair[y0], pair[cb], pair[cr], &mut pixels[..3]);
                            table.rgb(pair[y1], pair[cb], pair[cr], &mut pixels[3..]);
                        }
                    }
                }
            });
        rgb
    }
}

/// Copies the channels `order` of each `n`-byte pixel of `row` into `out` as RGB.
fn reorder(row: &[u8], n: usize, order: [usize; 3], out: &mut [u8]) {
    for (px, src) in out.chunks_exact_mut(3).zip(row.chunks_exact(n)) {
        px.copy_from_slice(&order.map(|c| src[c]));
    }
}

/// Copies the channels `order` of each pixel of `n` 16-bit values of `row` into `out` as 8-bit
/// RGB, scaled by 255 / 65535 and rounded as cv_bridge's conversion does.
fn reorder16(row: &[u8], n: usize, order: [usize; 3], big_endian: bool, out: &mut [u8]) {
    let value = |b: &[u8]| {
        let v = if big_endian {
            u16::from_be_bytes([b[0], b[1]])
        } else {
            u16::from_le_bytes([b[0], b[1]])
        };
        // round(v / 257) = floor((2 v + 257) / 514); v / 257 is never half-way.
        ((2 * u32::from(v) + 257) / 514) as u8
    };
    for (px, src) in out.chunks_exact_mut(3).zip(row.chunks_exact(2 * n)) {
        px.copy_from_slice(&order.map(|c| value(&src[2 * c..2 * c + 2])));
    }
}

/// Fixed-point shift of the Y'CbCr tables.
const BT601_SHIFT: u32 = 16;

/// Y'CbCr of ITU-R BT.601 in video range (Y' 16-235, Cb and Cr 16-240 around 128) to RGB, as
/// tables of each component's share in fixed point: R = 1.164383 (Y' - 16) + 1.596027 (Cr - 128),
/// G = 1.164383 (Y' - 16) - 0.391762 (Cb - 128) - 0.812968 (Cr - 128),
/// B = 1.164383 (Y' - 16) + 2.017232 (Cb - 128), rounded and clamped to 0-255.
struct Bt601 {
    luma: [i32; 256],
    red_cr: [i32; 256],
    green_cb: [i32; 256],
    green_cr: [i32; 256],
    blue_cb: [i32; 256],
}

impl Bt601 {
    fn new() -> Self {
        let table = |f: &dyn Fn(f64) -> f64| {
            std::array::from_fn(|v| (f(v as f64) * f64::from(1u32 << BT601_SHIFT)).round() as i32)
        };
        Bt601 {
            luma: table(&|y| 1.164_383 * (y - 16.0).max(0.0)),
            red_cr: table(&|c| 1.596_027 * (c - 128.0)),
            green_cb: table(&|c| -0.391_762 * (c - 128.0)),
            green_cr: table(&|c| -0.812_968 * (c - 128.0)),
            blue_cb: table(&|c| 2.017_232 * (c - 128.0)),
        }
    }

    /// Writes the RGB of (Y', Cb, Cr) into `out`.
    fn rgb(&self, y: u8, cb: u8, cr: u8, out: &mut [u8]) {
        let (y, cb, cr) = (y as usize, cb as usize, cr as usize);
        let half = 1 << (BT601_SHIFT - 1);
        let channel = |v: i32| ((v + half) >> BT601_SHIFT).clamp(0, 255) as u8;
        let luma = self.luma[y];
        out[0] = channel(luma + self.red_cr[cr]);
        out[1] = channel(luma + self.green_cb[cb] + self.green_cr[cr]);
        out[2] = channel(luma + self.blue_cb[cb]);
    }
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

/// Bilinear demosaicing of row `y` into `out`: each missing colour of a pixel is the mean of
/// the nearest pixels that sampled it (the four beside or the four diagonal for green and for
/// red at blue and back; the two in its row or its column at green). Inside the image the
/// neighbours are read directly from the three rows; on its border they are mirrored.
fn demosaic_row(
    pattern: BayerPattern,
    (width, height): (usize, usize),
    data: &[u8],
    step: usize,
    y: usize,
    out: &mut [u8],
) {
    let mean2 = |a: u8, b: u8| (u16::from(a) + u16::from(b)).div_ceil(2) as u8;
    let mean4 = |a: u8, b: u8, c: u8, d: u8| {
        ((u16::from(a) + u16::from(b) + u16::from(c) + u16::from(d) + 2) / 4) as u8
    };
    let border = |x: usize, px: &mut [u8]| {
        let at = |dx: isize, dy: isize| {
            data[mirror(y as isize + dy, height) * step + mirror(x as isize + dx, width)]
        };
        let site = pattern.channel(x, y);
        let (up, down, left, right) = (at(0, -1), at(0, 1), at(-1, 0), at(1, 0));
        if site == GREEN {
            let beside = pattern.channel(mirror(x as isize + 1, width), y);
            px[beside] = mean2(left, right);
            px[RED + BLUE - beside] = mean2(up, down);
        } else {
            px[GREEN] = mean4(left, right, up, down);
            px[RED + BLUE - site] = mean4(at(-1, -1), at(1, -1), at(-1, 1), at(1, 1));
        }
        px[site] = at(0, 0);
    };
    if !(y > 0 && y + 1 < height && width > 2) {
        for (x, px) in out.chunks_exact_mut(3).enumerate() {
            border(x, px);
        }
        return;
    }
    let row = |r: usize| &data[r * step..r * step + width];
    let (above, here, below) = (row(y - 1), row(y), row(y + 1));
    // The row's colour beside its greens, and the other rows'.
    let own = if pattern.channel(0, y) == GREEN {
        pattern.channel(1, y)
    } else {
        pattern.channel(0, y)
    };
    let other = RED + BLUE - own;
    let green_parity = usize::from(pattern.channel(0, y) != GREEN);
    for x in 1..width - 1 {
        let px = &mut out[x * 3..x * 3 + 3];
        if x % 2 == green_parity {
            px[GREEN] = here[x];
            px[own] = mean2(here[x - 1], here[x + 1]);
            px[other] = mean2(above[x], below[x]);
        } else {
            px[own] = here[x];
            px[GREEN] = mean4(here[x - 1], here[x + 1], above[x], below[x]);
            px[other] = mean4(above[x - 1], above[x + 1], below[x - 1], below[x + 1]);
        }
    }
    border(0, &mut out[..3]);
    border(width - 1, &mut out[(width - 1) * 3..]);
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
        for other in ["8UC3", "rgb32", "bayer_rggb16", "nv12", ""] {
            assert_eq!(ColourEncoding::parse(other), None, "{other}");
        }
    }

    #[test]
    fn packed_encodings_reorder_and_drop_alpha_past_the_row_padding() {
        // Two pixels a row, one padding byte after each row.
        let bgra = [3, 2, 1, 99, 6, 5, 4, 99, 0, 9, 8, 7, 99, 12, 11, 10, 99, 0];
        let rgb: Vec<u8> = (1..=12).collect();
        let enc = |n| ColourEncoding::parse(n).unwrap();
        assert_eq!(enc("bgra8").to_rgb(2, 2, &bgra, 9, false), rgb);
        let rgba: Vec<u8> = bgra
            .chunks(9)
            .flat_map(|r| [r[2], r[1], r[0], 99, r[6], r[5], r[4], 99, 0])
            .collect();
        assert_eq!(enc("rgba8").to_rgb(2, 2, &rgba, 9, false), rgb);
        let bgr = [3, 2, 1, 6, 5, 4, 0, 9, 8, 7, 12, 11, 10, 0];
        assert_eq!(enc("bgr8").to_rgb(2, 2, &bgr, 7, false), rgb);
        assert_eq!(
            enc("mono8").to_rgb(2, 1, &[7, 250], 2, false),
            [7, 7, 7, 250, 250, 250]
        );
    }

    /// 16-bit colour scaled as cv_bridge does, v * 255 / 65535 rounded: 65535 is 255, 128 is
    /// 0 (0.498), 129 is 1 (0.502), 32896 (128 * 257) is 128; big-endian reads the bytes the
    /// other way.
    #[test]
    fn sixteen_bit_colour_is_scaled_to_eight_bits_in_either_byte_order() {
        let le = |v: &[u16]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let be = |v: &[u16]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
        let bgr = [65535, 128, 129, 32896, 0, 257];
        let enc = |n| ColourEncoding::parse(n).unwrap();
        assert_eq!(
            enc("bgr16").to_rgb(2, 1, &le(&bgr), 12, false),
            [1, 0, 255, 1, 0, 128]
        );
        assert_eq!(
            enc("bgr16").to_rgb(2, 1, &be(&bgr), 12, true),
            [1, 0, 255, 1, 0, 128]
        );
        assert_eq!(
            enc("rgb16").to_rgb(2, 1, &le(&bgr), 12, false),
            [255, 0, 1, 128, 0, 1]
        );
        let rgba = [65535, 128, 129, 7, 32896, 0, 257, 7];
        assert_eq!(
            enc("rgba16").to_rgb(2, 1, &le(&rgba), 16, false),
            [255, 0, 1, 128, 0, 1]
        );
        assert_eq!(
            enc("mono16").to_rgb(2, 1, &be(&[129, 65535]), 4, true),
            [1, 1, 1, 255, 255, 255]
        );
    }

    /// Video-range BT.601 worked out by hand: black (16, 128, 128), white (235), and a pure red
    /// whose Y'CbCr is (81, 90, 240): R = 1.164383 * 65 + 1.596027 * 112 = 254.44.
    #[test]
    fn four_two_two_pixels_share_their_pair_s_chroma() {
        let uyvy = ColourEncoding::parse("yuv422").unwrap();
        assert_eq!(
            uyvy.to_rgb(2, 1, &[128, 16, 128, 235], 4, false),
            [0, 0, 0, 255, 255, 255]
        );
        assert_eq!(
            uyvy.to_rgb(2, 1, &[90, 81, 240, 81], 4, false),
            [254, 0, 0, 254, 0, 0]
        );
        let yuyv = ColourEncoding::parse("yuyv").unwrap();
        assert_eq!(
            yuyv.to_rgb(2, 1, &[81, 90, 81, 240], 4, false),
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
        let rgb = ColourEncoding::Bayer(BayerPattern::Grbg).to_rgb(4, 4, &mosaic, 4, false);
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
