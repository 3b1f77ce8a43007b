//! Text, legends, colour bars and markers for cotnav's pictures (`cot.png`, `plan.png`,
//! `confidence.png`, label previews), so that each figure explains itself as the paper's
//! Fig. 2, 5 and 6 do: glyphs of the public-domain 8x8 bitmap font of the `font8x8` crate.

use crate::colormap::cot_color;
use font8x8::{UnicodeFonts, BASIC_FONTS};
use image::{Rgb, RgbImage};

/// Side of one glyph, pixels.
pub const GLYPH: u32 = 8;
/// Height of one legend row, pixels.
pub const ROW: u32 = GLYPH + 3;
/// Text colour.
pub const INK: Rgb<u8> = Rgb([0, 0, 0]);
/// Background of the panels added beside a picture.
pub const PAPER: Rgb<u8> = Rgb([255, 255, 255]);

/// Width of `text` in pixels.
pub fn text_width(text: &str) -> u32 {
    text.chars().count() as u32 * GLYPH
}

/// Sets pixel (`x`, `y`) where it lies inside `image`.
fn put(image: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < image.width() && (y as u32) < image.height() {
        image.put_pixel(x as u32, y as u32, colour);
    }
}

/// Writes `text` with its top-left corner at (`x`, `y`), clipped to the image; characters
/// outside Basic Latin are drawn as `?`.
pub fn draw_text(image: &mut RgbImage, x: i64, y: i64, text: &str, colour: Rgb<u8>) {
    for (i, c) in text.chars().enumerate() {
        let glyph = BASIC_FONTS
            .get(c)
            .or_else(|| BASIC_FONTS.get('?'))
            .unwrap_or_default();
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..GLYPH {
                if bits >> col & 1 == 1 {
                    let gx = x + (i as u32 * GLYPH + col) as i64;
                    put(image, gx, y + row as i64, colour);
                }
            }
        }
    }
}

/// Fills the rectangle of `width` x `height` pixels at (`x`, `y`), clipped to the image.
pub fn fill(image: &mut RgbImage, x: i64, y: i64, width: u32, height: u32, colour: Rgb<u8>) {
    for dy in 0..height as i64 {
        for dx in 0..width as i64 {
            put(image, x + dx, y + dy, colour);
        }
    }
}

/// A filled disc of `radius` pixels with a one-pixel black ring, centred on (`x`, `y`): the
/// start and goal of a plan.
pub fn marker(image: &mut RgbImage, x: i64, y: i64, radius: i64, colour: Rgb<u8>) {
    for dy in -radius - 1..=radius + 1 {
        for dx in -radius - 1..=radius + 1 {
            let d2 = dx * dx + dy * dy;
            if d2 <= radius * radius {
                put(image, x + dx, y + dy, colour);
            } else if d2 <= (radius + 1) * (radius + 1) {
                put(image, x + dx, y + dy, INK);
            }
        }
    }
}

/// What a colour means in a legend.
pub struct Entry<'a> {
    /// The swatch colour.
    pub colour: Rgb<u8>,
    /// What it shows.
    pub label: &'a str,
}

/// Width in pixels of the legend of `entries`: swatch, gap and the longest label.
pub fn legend_width(entries: &[Entry]) -> u32 {
    GLYPH
        + 4
        + entries
            .iter()
            .map(|e| text_width(e.label))
            .max()
            .unwrap_or(0)
}

/// Draws `entries` one row each from (`x`, `y`) down: a framed swatch and its label.
pub fn legend(image: &mut RgbImage, x: i64, y: i64, entries: &[Entry]) {
    for (i, entry) in entries.iter().enumerate() {
        let top = y + (i as u32 * ROW) as i64;
        fill(image, x, top, GLYPH, GLYPH, INK);
        fill(image, x + 1, top + 1, GLYPH - 2, GLYPH - 2, entry.colour);
        draw_text(image, x + GLYPH as i64 + 4, top, entry.label, INK);
    }
}

/// Height in pixels of the colour bar drawn by [`cot_bar`].
pub const BAR_HEIGHT: u32 = 100;
/// Width in pixels of the colour bar drawn by [`cot_bar`], its ticks and their numbers.
pub const BAR_WIDTH: u32 = 12 + 6 + 4 * GLYPH;
/// Offset of the colour bar's top below its title, pixels (room for the top tick's number).
pub const BAR_TOP: u32 = ROW + GLYPH / 2;

/// The vertical COT colour bar of the paper's figures at (`x`, `y`): `title` above it, the scale
/// from `low` (bottom) to `high` (top) in [`BAR_HEIGHT`] pixels, and a tick with its number at
/// each of `ticks`. Returns the height used, title included.
pub fn cot_bar(
    image: &mut RgbImage,
    (x, y): (i64, i64),
    title: &str,
    (low, high): (f64, f64),
    ticks: &[f64],
) -> u32 {
    draw_text(image, x, y, title, INK);
    let top = y + BAR_TOP as i64;
    let span = (BAR_HEIGHT - 1) as f64;
    for dy in 0..BAR_HEIGHT {
        let cot = high - (high - low) * dy as f64 / span;
        fill(
            image,
            x,
            top + dy as i64,
            12,
            1,
            Rgb(cot_color(cot, low, high)),
        );
    }
    for &tick in ticks {
        let dy = ((high - tick) / (high - low) * span).round() as i64;
        fill(image, x + 12, top + dy, 3, 1, INK);
        draw_text(
            image,
            x + 18,
            top + dy - GLYPH as i64 / 2,
            &format!("{tick:.1}"),
            INK,
        );
    }
    BAR_TOP + BAR_HEIGHT + GLYPH / 2
}

/// The horizontal COT colour ramp of `width` pixels at (`x`, `y`), `low` on the left and `high`
/// on the right, numbered below at both ends and the middle. Returns the height used.
pub fn cot_ramp(
    image: &mut RgbImage,
    (x, y): (i64, i64),
    width: u32,
    (low, high): (f64, f64),
) -> u32 {
    let span = (width.max(2) - 1) as f64;
    for dx in 0..width {
        let cot = low + (high - low) * dx as f64 / span;
        fill(
            image,
            x + dx as i64,
            y,
            1,
            GLYPH,
            Rgb(cot_color(cot, low, high)),
        );
    }
    let below = y + GLYPH as i64 + 2;
    let (first, middle, last) = (
        format!("{low:.1}"),
        format!("{:.2}", (low + high) / 2.0),
        format!("{high:.1}"),
    );
    draw_text(image, x, below, &first, INK);
    let centre = x + width as i64 / 2 - text_width(&middle) as i64 / 2;
    draw_text(image, centre, below, &middle, INK);
    let end = x + width as i64 - text_width(&last) as i64;
    draw_text(image, end, below, &last, INK);
    GLYPH + 2 + ROW
}

/// `image` on a larger white canvas with `right` pixels added on its right and `bottom` below,
/// and at least `min_height` tall: room for a legend beside a picture.
pub fn with_margin(image: &RgbImage, right: u32, bottom: u32, min_height: u32) -> RgbImage {
    let height = (image.height() + bottom).max(min_height);
    let mut canvas = RgbImage::from_pixel(image.width() + right, height, PAPER);
    image::imageops::replace(&mut canvas, image, 0, 0);
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_from_the_font_bitmaps() {
        let mut image = RgbImage::from_pixel(20, 10, PAPER);
        draw_text(&mut image, 1, 1, "1", INK);
        // font8x8's '1': rows 0x0C, 0x0E, 0x0C, 0x0C, 0x0C, 0x0C, 0x3F, 0x00 (bit 0 leftmost).
        let rows = [0x0Cu8, 0x0E, 0x0C, 0x0C, 0x0C, 0x0C, 0x3F, 0x00];
        for (r, bits) in rows.iter().enumerate() {
            for c in 0..8u32 {
                let inked = *image.get_pixel(1 + c, 1 + r as u32) == INK;
                assert_eq!(inked, bits >> c & 1 == 1, "row {r}, column {c}");
            }
        }
        assert_eq!(text_width("0.5"), 24);
        // Clipped, never out of bounds.
        draw_text(&mut image, 15, 5, "wide text", INK);
        draw_text(&mut image, -4, -4, "x", INK);
    }

    #[test]
    fn the_colour_bar_puts_each_tick_at_its_value() {
        let mut image = RgbImage::from_pixel(60, 130, PAPER);
        let used = cot_bar(&mut image, (0, 0), "COT", (0.5, 2.0), &[0.5, 1.0, 2.0]);
        assert_eq!(used, BAR_TOP + BAR_HEIGHT + GLYPH / 2);
        let top = BAR_TOP;
        assert_eq!(image.get_pixel(5, top).0, cot_color(2.0, 0.5, 2.0));
        assert_eq!(
            image.get_pixel(5, top + BAR_HEIGHT - 1).0,
            cot_color(0.5, 0.5, 2.0)
        );
        // The tick of 1.0 sits two thirds of the way down.
        let dy = ((2.0 - 1.0) / 1.5 * (BAR_HEIGHT - 1) as f64).round() as u32;
        assert_eq!(*image.get_pixel(13, top + dy), INK);
        assert_eq!(*image.get_pixel(13, top + dy + 3), PAPER);
    }

    #[test]
    fn the_ramp_runs_from_low_to_high_left_to_right() {
        let mut image = RgbImage::from_pixel(130, 30, PAPER);
        assert_eq!(
            cot_ramp(&mut image, (0, 0), 121, (0.5, 2.0)),
            GLYPH + 2 + ROW
        );
        assert_eq!(image.get_pixel(0, 0).0, cot_color(0.5, 0.5, 2.0));
        assert_eq!(image.get_pixel(120, 7).0, cot_color(2.0, 0.5, 2.0));
        assert_eq!(image.get_pixel(60, 3).0, cot_color(1.25, 0.5, 2.0));
        assert_eq!(*image.get_pixel(60, 8), PAPER);
    }

    #[test]
    fn a_legend_row_holds_its_swatch_and_a_margin_keeps_the_picture() {
        let picture = RgbImage::from_pixel(4, 3, Rgb([9, 9, 9]));
        let mut canvas = with_margin(&picture, 80, 0, 30);
        assert_eq!(canvas.dimensions(), (84, 30));
        assert_eq!(*canvas.get_pixel(3, 2), Rgb([9, 9, 9]));
        assert_eq!(*canvas.get_pixel(3, 3), PAPER);
        let entries = [Entry {
            colour: Rgb([1, 2, 3]),
            label: "goal",
        }];
        legend(&mut canvas, 6, 4, &entries);
        assert_eq!(*canvas.get_pixel(10, 8), Rgb([1, 2, 3]));
        assert_eq!(*canvas.get_pixel(6, 4), INK);
        assert_eq!(legend_width(&entries), 8 + 4 + 32);
        marker(&mut canvas, 50, 20, 3, Rgb([0, 200, 0]));
        assert_eq!(*canvas.get_pixel(50, 20), Rgb([0, 200, 0]));
        assert_eq!(*canvas.get_pixel(54, 20), INK);
    }
}
