//! The animated view of a live run, the way the paper's Fig. 2 shows a map and its plan, over
//! time: per frame the camera image and the network's COT (stacked on the left, scaled to
//! [`PANEL_WIDTH`]) and the map around the robot (one cell per pixel, +y up, the current plan in
//! red, the robot green, the goal white), written frame by frame as an animated GIF.

use cotnav_data::colormap::cot_color;
use cotnav_data::error::{DataError, Result};
use cotnav_data::images::RgbImage;
use cotnav_map::cells::cell_of;
use cotnav_map::cot_map::CotMap;
use cotnav_map::render::{HIGH, LOW, UNKNOWN};
use cotnav_train::samples::Sample;
use image::Rgb;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Width of the camera and COT panels (the frame scaled to it).
pub const PANEL_WIDTH: u32 = 160;
/// Side of the map window, in cells (24 m at 0.1 m).
pub const MAP_SIDE: u32 = 240;
/// Colour of the plan.
const PLAN: [u8; 3] = [230, 30, 30];
/// Colour of the robot.
const ROBOT: [u8; 3] = [40, 200, 60];
/// Colour of the goal.
const GOAL: [u8; 3] = [250, 250, 250];
/// Colour of pixels without depth in the COT panel (not mapped).
const NO_DEPTH: [u8; 3] = [90, 90, 90];

/// What one frame of the view shows.
pub struct ViewInput<'a> {
    /// The frame.
    pub sample: &'a Sample,
    /// The network's COT per pixel.
    pub cot: &'a [f32],
    /// The global map after the frame.
    pub map: &'a CotMap,
    /// The robot's base position (world x, y).
    pub robot: (f64, f64),
    /// The goal (world x, y).
    pub goal: (f64, f64),
    /// The current plan's cells (grid col, row of `map`), if any.
    pub plan: Option<&'a [(usize, usize)]>,
}

/// The view of one frame: [camera over COT | map window].
pub fn compose(input: &ViewInput<'_>) -> RgbImage {
    let (w, h) = (input.sample.width as u32, input.sample.height as u32);
    let panel_h = (h * PANEL_WIDTH).div_ceil(w.max(1)).max(1);
    let (view_w, view_h) = view_size(w, h);
    let mut view = RgbImage::new(view_w, view_h);
    for y in 0..panel_h {
        for x in 0..PANEL_WIDTH {
            let (u, v) = (
                (x * w / PANEL_WIDTH).min(w - 1) as usize,
                (y * h / panel_h).min(h - 1) as usize,
            );
            let i = v * w as usize + u;
            let byte = |k: usize| {
                (input.sample.rgb[3 * i + k] * 255.0)
                    .round()
                    .clamp(0.0, 255.0) as u8
            };
            let camera = [byte(0), byte(1), byte(2)];
            view.put_pixel(x, y, Rgb(camera));
            let cot = if input.sample.depth[i] > 0.0 {
                cot_color(input.cot[i] as f64, LOW, HIGH)
            } else {
                NO_DEPTH
            };
            view.put_pixel(x, panel_h + y, Rgb(cot));
        }
    }
    draw_map(&mut view, PANEL_WIDTH, input);
    view
}

/// The map window centred on the robot, at (`left`, 0) of `view`.
fn draw_map(view: &mut RgbImage, left: u32, input: &ViewInput<'_>) {
    let map = input.map;
    let centre = cell_of(input.robot.0, input.robot.1, map.resolution);
    let half = MAP_SIDE as i64 / 2;
    // Pixel (x, y) of the window shows the lattice cell (centre.0 - half + x, centre.1 + half - y).
    let pixel_of = |cell: (i64, i64)| -> Option<(u32, u32)> {
        let (x, y) = (cell.0 - centre.0 + half, centre.1 + half - cell.1);
        (x >= 0 && y >= 0 && x < MAP_SIDE as i64 && y < MAP_SIDE as i64)
            .then_some((left + x as u32, y as u32))
    };
    for y in 0..MAP_SIDE as i64 {
        for x in 0..MAP_SIDE as i64 {
            let cell = (centre.0 - half + x, centre.1 + half - y);
            let colour = match map.index(cell) {
                Some(k) if map.cot[k].is_finite() => cot_color(map.cot[k] as f64, LOW, HIGH),
                _ => UNKNOWN,
            };
            view.put_pixel(left + x as u32, y as u32, Rgb(colour));
        }
    }
    for &(c, r) in input.plan.unwrap_or_default() {
        if let Some((x, y)) = pixel_of(map.cell_at(c, r)) {
            view.put_pixel(x, y, Rgb(PLAN));
        }
    }
    let goal = cell_of(input.goal.0, input.goal.1, map.resolution);
    for (cell, colour) in [(goal, GOAL), (centre, ROBOT)] {
        for dy in -3..=3 {
            for dx in -3..=3 {
                if let Some((x, y)) = pixel_of((cell.0 + dx, cell.1 + dy)) {
                    view.put_pixel(x, y, Rgb(colour));
                }
            }
        }
    }
}

/// The view's own colours, exact in the palette after the cube.
const SPECIALS: [[u8; 3]; 5] = [UNKNOWN, PLAN, ROBOT, GOAL, NO_DEPTH];

/// Levels per channel of the palette's colour cube.
const LEVELS: u8 = 6;

/// The fixed palette of run.gif: a 6 x 6 x 6 colour cube, then the view's own colours exactly
/// (a palette fitted to each frame can drop a thin plan line's red).
fn palette() -> Vec<[u8; 3]> {
    let step = |i: u8| i * (255 / (LEVELS - 1));
    let mut colours = Vec::with_capacity(256);
    for r in 0..LEVELS {
        for g in 0..LEVELS {
            for b in 0..LEVELS {
                colours.push([step(r), step(g), step(b)]);
            }
        }
    }
    colours.extend(SPECIALS);
    colours
}

/// The palette index of `c`: one of the view's own colours exactly, else the nearest cube
/// colour.
fn index_of(c: [u8; 3]) -> u8 {
    if let Some(k) = SPECIALS.iter().position(|s| *s == c) {
        return (LEVELS as usize).pow(3) as u8 + k as u8;
    }
    let level = |v: u8| ((v as u16 * (LEVELS as u16 - 1) + 127) / 255) as u8;
    (level(c[0]) * LEVELS + level(c[1])) * LEVELS + level(c[2])
}

/// An animated GIF of views of one size, written frame by frame.
pub struct GifWriter {
    encoder: gif::Encoder<BufWriter<std::fs::File>>,
    path: PathBuf,
    size: (u16, u16),
    delay_cs: u16,
}

impl GifWriter {
    /// A looping GIF at `path` of `width` x `height` frames, each shown for `frame_ms`.
    pub fn create(path: &Path, (width, height): (u32, u32), frame_ms: u32) -> Result<Self> {
        let bad = |e: gif::EncodingError| DataError::format(path, "GIF", e.to_string());
        let size = (width as u16, height as u16);
        let file = std::fs::File::create(path).map_err(|e| DataError::io(path, e))?;
        let flat: Vec<u8> = palette().concat();
        let mut encoder =
            gif::Encoder::new(BufWriter::new(file), size.0, size.1, &flat).map_err(bad)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(bad)?;
        Ok(GifWriter {
            encoder,
            path: path.to_path_buf(),
            size,
            delay_cs: (frame_ms / 10).max(1) as u16,
        })
    }

    /// Appends a frame of the writer's size.
    pub fn add(&mut self, frame: &RgbImage) -> Result<()> {
        if (frame.width(), frame.height()) != (self.size.0 as u32, self.size.1 as u32) {
            return Err(DataError::format(
                &self.path,
                "GIF frame",
                format!(
                    "{}x{} frames, found {}x{}",
                    self.size.0,
                    self.size.1,
                    frame.width(),
                    frame.height()
                ),
            ));
        }
        let indices: Vec<u8> = frame.pixels().map(|p| index_of(p.0)).collect();
        let gif_frame = gif::Frame {
            width: self.size.0,
            height: self.size.1,
            delay: self.delay_cs,
            buffer: std::borrow::Cow::Owned(indices),
            ..gif::Frame::default()
        };
        self.encoder
            .write_frame(&gif_frame)
            .map_err(|e| DataError::format(&self.path, "GIF frame", e.to_string()))
    }
}

/// The size of [`compose`]'s view of frames of `width` x `height`.
pub fn view_size(width: u32, height: u32) -> (u32, u32) {
    let panel_h = (height * PANEL_WIDTH).div_ceil(width.max(1)).max(1);
    (PANEL_WIDTH + MAP_SIDE, (2 * panel_h).max(MAP_SIDE))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_views_own_colours_are_exact_and_others_go_to_the_nearest_cube_colour() {
        let colours = palette();
        assert_eq!(colours.len(), 221);
        for c in SPECIALS {
            assert_eq!(colours[index_of(c) as usize], c);
        }
        assert_eq!(colours[index_of([250, 3, 130]) as usize], [255, 0, 153]);
        assert_eq!(colours[index_of([0, 0, 0]) as usize], [0, 0, 0]);
    }
}
