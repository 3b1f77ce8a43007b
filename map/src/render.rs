//! Pictures of a map (paper Fig. 2): cells coloured on the paper's 0.5-2.0 COT scale, unobserved
//! cells dark, north (+y) up, a colour bar on the right, and paths drawn over it.

use crate::cot_map::CotMap;
use cotnav_data::colormap::cot_color;
use cotnav_data::images::RgbImage;

/// Lowest COT of the colour scale.
pub const LOW: f64 = 0.5;
/// Highest COT of the colour scale.
pub const HIGH: f64 = 2.0;
/// Colour of unobserved cells.
const UNKNOWN: [u8; 3] = [24, 24, 24];
/// Gap and width of the colour bar, pixels.
const GAP: u32 = 4;
const BAR: u32 = 16;

/// A path to draw: grid (col, row) cells and a colour.
pub struct Stroke<'a> {
    /// Cells in order.
    pub cells: &'a [(usize, usize)],
    /// RGB colour.
    pub color: [u8; 3],
}

/// The map as an image, one pixel per cell (+y up), with `strokes` drawn over it and the colour
/// bar (0.5 at the bottom, 2.0 at the top) to its right.
pub fn map_image(map: &CotMap, strokes: &[Stroke]) -> RgbImage {
    let (w, h) = (map.cols as u32, map.rows.max(1) as u32);
    let mut image = RgbImage::from_pixel(w + GAP + BAR, h, image::Rgb([255, 255, 255]));
    for row in 0..map.rows {
        for col in 0..map.cols {
            let c = map.cot[row * map.cols + col];
            let color = if c.is_finite() {
                cot_color(c as f64, LOW, HIGH)
            } else {
                UNKNOWN
            };
            image.put_pixel(col as u32, h - 1 - row as u32, image::Rgb(color));
        }
    }
    for stroke in strokes {
        for &(col, row) in stroke.cells {
            image.put_pixel(col as u32, h - 1 - row as u32, image::Rgb(stroke.color));
        }
    }
    for y in 0..h {
        let cot = LOW + (HIGH - LOW) * (h - 1 - y) as f64 / (h.max(2) - 1) as f64;
        for x in w + GAP..w + GAP + BAR {
            image.put_pixel(x, y, image::Rgb(cot_color(cot, LOW, HIGH)));
        }
    }
    image
}
