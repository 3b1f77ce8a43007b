//! Pictures of a map (paper Fig. 2): cells coloured on the paper's 0.5-2.0 COT scale, unobserved
//! cells dark, north (+y) up, paths and their start and goal drawn over it, and on the right a
//! colour bar with its numbers, the map's scale and a legend of everything drawn.

use crate::cot_map::CotMap;
use cotnav_data::colormap::cot_color;
use cotnav_data::figure::{self, Entry, GLYPH, ROW};
use cotnav_data::images::RgbImage;
use image::Rgb;

/// Lowest COT of the colour scale.
pub const LOW: f64 = 0.5;
/// Highest COT of the colour scale.
pub const HIGH: f64 = 2.0;
/// The numbered ticks of the colour bar.
const TICKS: [f64; 4] = [0.5, 1.0, 1.5, 2.0];
/// Colour of unobserved cells.
pub const UNKNOWN: [u8; 3] = [24, 24, 24];
/// Gap between the map and its panel, pixels.
const GAP: u32 = 8;
/// A small map is drawn with square blocks of pixels per cell so that it is at least this
/// many pixels on its longer side.
const MIN_SIDE: u32 = 240;

/// A path to draw: grid (col, row) cells, a colour and what it is.
pub struct Stroke<'a> {
    /// Cells in order.
    pub cells: &'a [(usize, usize)],
    /// RGB colour.
    pub color: [u8; 3],
    /// The legend's name for it.
    pub label: &'a str,
}

/// A point to mark with a ringed disc: a plan's start or goal.
pub struct Marker<'a> {
    /// Grid (col, row) cell.
    pub cell: (usize, usize),
    /// RGB colour.
    pub color: [u8; 3],
    /// The legend's name for it.
    pub label: &'a str,
}

/// Pixels per cell side in the picture of `map`: 1, or more for a small map.
pub fn cell_pixels(map: &CotMap) -> u32 {
    let side = map.cols.max(map.rows).max(1) as u32;
    MIN_SIDE.div_ceil(side).max(1)
}

/// The map as an image (+y up, [`cell_pixels`] per cell side) with `strokes` and `markers`
/// drawn over it and, to its right, the colour bar (0.5 at the bottom, 2.0 at the top, numbered),
/// the cell size and a legend.
pub fn map_image(map: &CotMap, strokes: &[Stroke], markers: &[Marker]) -> RgbImage {
    let s = cell_pixels(map);
    let (w, h) = (map.cols as u32 * s, map.rows as u32 * s);
    let mut entries = vec![Entry {
        colour: Rgb(UNKNOWN),
        label: "unobserved",
    }];
    entries.extend(strokes.iter().map(|k| Entry {
        colour: Rgb(k.color),
        label: k.label,
    }));
    entries.extend(markers.iter().map(|m| Entry {
        colour: Rgb(m.color),
        label: m.label,
    }));
    // One legend line per thing drawn, however many strokes or markers show it.
    let mut seen = 0;
    for k in 0..entries.len() {
        let entry = &entries[k];
        if !entries[..seen]
            .iter()
            .any(|e| e.label == entry.label && e.colour == entry.colour)
        {
            entries.swap(seen, k);
            seen += 1;
        }
    }
    entries.truncate(seen);
    let scale = format!("cell {:.2} m", map.resolution);
    let panel = figure::BAR_WIDTH
        .max(figure::legend_width(&entries))
        .max(figure::text_width(&scale))
        + 4;
    let panel_height =
        figure::BAR_TOP + figure::BAR_HEIGHT + GLYPH / 2 + ROW * (2 + entries.len() as u32);
    let mut image = RgbImage::from_pixel(w + GAP + panel, h.max(panel_height), figure::PAPER);
    let fill_cell = |image: &mut RgbImage, (col, row): (usize, usize), color: [u8; 3]| {
        let y = (map.rows - 1 - row) as u32 * s;
        figure::fill(image, (col as u32 * s) as i64, y as i64, s, s, Rgb(color));
    };
    for row in 0..map.rows {
        for col in 0..map.cols {
            let c = map.cot[row * map.cols + col];
            let color = if c.is_finite() {
                cot_color(c as f64, LOW, HIGH)
            } else {
                UNKNOWN
            };
            fill_cell(&mut image, (col, row), color);
        }
    }
    for stroke in strokes {
        for &cell in stroke.cells {
            fill_cell(&mut image, cell, stroke.color);
        }
    }
    for marker in markers {
        let (col, row) = marker.cell;
        let centre = |i: usize| (i as u32 * s + s / 2) as i64;
        let y = ((map.rows - 1 - row) as u32 * s + s / 2) as i64;
        figure::marker(
            &mut image,
            centre(col),
            y,
            3.max(s as i64),
            Rgb(marker.color),
        );
    }
    let x = (w + GAP) as i64;
    let used = figure::cot_bar(&mut image, (x, 0), "COT", (LOW, HIGH), &TICKS);
    figure::draw_text(&mut image, x, used as i64, &scale, figure::INK);
    figure::legend(&mut image, x, (used + ROW + ROW / 2) as i64, &entries);
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_markers_and_the_legend_are_where_they_belong() {
        let mut map = CotMap::from_layers(
            0.5,
            (0, 0),
            4,
            3,
            vec![f32::NAN; 12],
            vec![f32::INFINITY; 12],
        );
        map.cot[0] = 0.5;
        map.cot[map.cols * 2 + 3] = 2.0;
        let s = cell_pixels(&map);
        assert_eq!(s, 60);
        let cells = [(1, 1)];
        let picture = map_image(
            &map,
            &[Stroke {
                cells: &cells,
                color: [255, 0, 0],
                label: "path",
            }],
            &[Marker {
                cell: (3, 0),
                color: [0, 255, 0],
                label: "goal",
            }],
        );
        assert!(picture.height() >= 3 * s && picture.width() > 4 * s + GAP);
        let at = |col: u32, row: u32| picture.get_pixel(col * s + s / 2, (2 - row) * s + 1).0;
        // Row 0 is the bottom row (+y up); (0, 0) at COT 0.5, (3, 2) at 2.0.
        assert_eq!(at(0, 0), cot_color(0.5, LOW, HIGH));
        assert_eq!(at(3, 2), cot_color(2.0, LOW, HIGH));
        assert_eq!(at(2, 2), UNKNOWN);
        assert_eq!(at(1, 1), [255, 0, 0]);
        assert_eq!(
            picture.get_pixel(3 * s + s / 2, 2 * s + s / 2).0,
            [0, 255, 0]
        );
        // The colour bar's top is the top of the scale.
        assert_eq!(
            picture.get_pixel(4 * s + GAP + 2, figure::BAR_TOP).0,
            cot_color(HIGH, LOW, HIGH)
        );
    }
}
