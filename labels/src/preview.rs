//! Label previews like the paper's Fig. 5: path labels in the COT colours, non-traversable in
//! blue, unknown darkened, over the RGB image.

use super::extend::{KeyframeLabels, LabelKind};
use cotnav_data::colormap::cot_color;
use cotnav_data::images::RgbImage;

/// The overlay of `labels` on `rgb`.
pub fn overlay(rgb: &RgbImage, labels: &KeyframeLabels, non_traversable_cot: f64) -> RgbImage {
    let mut out = rgb.clone();
    for (i, pixel) in out.pixels_mut().enumerate() {
        let blend = |a: u8, b: u8| ((a as u16 * 2 + b as u16 * 3) / 5) as u8;
        match labels.kind[i] {
            LabelKind::Unknown => pixel.0 = pixel.0.map(|v| v / 2),
            LabelKind::Path => {
                let c = cot_color(labels.cot[i] as f64, 0.5, non_traversable_cot);
                pixel.0 = [
                    blend(pixel[0], c[0]),
                    blend(pixel[1], c[1]),
                    blend(pixel[2], c[2]),
                ];
            }
            LabelKind::Obstacle => {
                pixel.0 = [
                    blend(pixel[0], 20),
                    blend(pixel[1], 60),
                    blend(pixel[2], 255),
                ]
            }
        }
    }
    out
}
