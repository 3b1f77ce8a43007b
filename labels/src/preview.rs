//! Label previews like the paper's Fig. 5: path labels in the COT colours, non-traversable in
//! blue, unknown darkened, over the RGB image, with a legend strip below it (the COT ramp with
//! its numbers and the two other kinds).

use super::extend::{KeyframeLabels, LabelKind};
use cotnav_data::colormap::cot_color;
use cotnav_data::figure::{self, Entry, ROW};
use cotnav_data::images::RgbImage;
use image::Rgb;

/// The colour of non-traversable labels.
pub const NON_TRAVERSABLE: [u8; 3] = [20, 60, 255];
/// Fewest pixels across a preview, so that its legend fits beside a small image.
pub const MIN_WIDTH: u32 = 208;
/// Width of the legend's COT ramp, pixels.
const RAMP: u32 = 128;
/// Height of the legend strip below the image.
pub const LEGEND_HEIGHT: u32 = 4 + figure::GLYPH + 2 + ROW + 2 * ROW + 2;

/// Mixes a label colour into an image pixel, 4 parts colour to 1 part image, so that the low
/// end of the scale (dark purple) stays visible on dark ground.
fn blend(pixel: [u8; 3], colour: [u8; 3]) -> [u8; 3] {
    [0, 1, 2].map(|c| ((pixel[c] as u16 + colour[c] as u16 * 4) / 5) as u8)
}

/// The overlay of `labels` on `rgb`, with its legend below.
pub fn overlay(rgb: &RgbImage, labels: &KeyframeLabels, non_traversable_cot: f64) -> RgbImage {
    let mut out = rgb.clone();
    for (i, pixel) in out.pixels_mut().enumerate() {
        pixel.0 = match labels.kind[i] {
            LabelKind::Unknown => pixel.0.map(|v| v / 2),
            LabelKind::Path => blend(
                pixel.0,
                cot_color(labels.cot[i] as f64, 0.5, non_traversable_cot),
            ),
            LabelKind::Obstacle => blend(pixel.0, NON_TRAVERSABLE),
        };
    }
    let right = MIN_WIDTH.saturating_sub(out.width());
    let mut canvas = figure::with_margin(&out, right, LEGEND_HEIGHT, 0);
    let top = (out.height() + 4) as i64;
    let used = figure::cot_ramp(&mut canvas, (4, top), RAMP, (0.5, non_traversable_cot));
    figure::draw_text(
        &mut canvas,
        (4 + RAMP + 6) as i64,
        top,
        "path COT",
        figure::INK,
    );
    let entries = [
        Entry {
            colour: Rgb(NON_TRAVERSABLE),
            label: "non-traversable",
        },
        Entry {
            colour: Rgb([60, 60, 60]),
            label: "unknown (darkened)",
        },
    ];
    figure::legend(&mut canvas, 4, top + used as i64, &entries);
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_is_coloured_and_the_legend_sits_below_the_image() {
        let rgb = RgbImage::from_pixel(3, 1, Rgb([100, 100, 100]));
        let labels = KeyframeLabels {
            width: 3,
            height: 1,
            kind: vec![LabelKind::Unknown, LabelKind::Path, LabelKind::Obstacle],
            cot: vec![0.0, 0.5, 0.0],
        };
        let picture = overlay(&rgb, &labels, 2.0);
        assert_eq!(picture.dimensions(), (MIN_WIDTH, 1 + LEGEND_HEIGHT));
        assert_eq!(picture.get_pixel(0, 0).0, [50, 50, 50]);
        // COT 0.5 is the scale's dark purple [68, 1, 84], 4 parts to the image's 1.
        assert_eq!(picture.get_pixel(1, 0).0, [74, 20, 87]);
        assert_eq!(picture.get_pixel(2, 0).0, [36, 68, 224]);
        // The ramp starts at the low end of the scale, under the image.
        assert_eq!(picture.get_pixel(4, 5).0, cot_color(0.5, 0.5, 2.0));
        assert_eq!(
            picture.get_pixel(4 + RAMP - 1, 5).0,
            cot_color(2.0, 0.5, 2.0)
        );
    }
}
