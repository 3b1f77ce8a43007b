//! `confidence.png`, the paper's Fig. 6: histograms of SE(S_i) for the traversable-labelled masks
//! (orange) and the unlabelled ones (blue), the confidence curve c(e) (red, full height = 1) and
//! the decision boundary where c reaches the threshold (black).

use crate::confidence::score::ErrorModel;
use image::{Rgb, RgbImage};

/// Width of the picture.
pub const WIDTH: u32 = 640;
/// Height of the picture.
pub const HEIGHT: u32 = 360;
/// Histogram bins.
const BINS: usize = 64;
/// Labelled masks' colour.
pub const LABELLED: Rgb<u8> = Rgb([240, 140, 40]);
/// Unlabelled masks' colour.
pub const UNLABELLED: Rgb<u8> = Rgb([60, 110, 220]);
/// The confidence curve's colour.
pub const CURVE: Rgb<u8> = Rgb([220, 30, 30]);
/// The decision boundary's colour.
pub const BOUNDARY: Rgb<u8> = Rgb([0, 0, 0]);

/// The largest SE shown: twice the boundary, or the 99th percentile of all errors if larger.
pub fn x_max(labelled: &[f64], unlabelled: &[f64], boundary: f64) -> f64 {
    let mut all: Vec<f64> = labelled.iter().chain(unlabelled).copied().collect();
    all.sort_by(f64::total_cmp);
    let p99 = all.get((all.len() * 99) / 100).copied().unwrap_or(0.0);
    (2.0 * boundary).max(p99).max(f64::MIN_POSITIVE)
}

/// Column of error `e` on a scale to `max`.
pub fn column(e: f64, max: f64) -> u32 {
    ((e / max) * (WIDTH - 1) as f64).clamp(0.0, (WIDTH - 1) as f64) as u32
}

/// Draws the figure; each histogram is scaled to its own tallest bin (the unlabelled masks
/// usually outnumber the labelled ones).
pub fn draw(labelled: &[f64], unlabelled: &[f64], model: &ErrorModel, threshold: f64) -> RgbImage {
    let mut image = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
    let boundary = model.boundary(threshold);
    let max = x_max(labelled, unlabelled, boundary);
    let bin_width = WIDTH as usize / BINS;
    for (values, colour, half) in [(labelled, LABELLED, 0), (unlabelled, UNLABELLED, 1)] {
        let mut counts = [0usize; BINS];
        for &e in values {
            counts[((e / max * BINS as f64) as usize).min(BINS - 1)] += 1;
        }
        let tallest = counts.iter().copied().max().unwrap_or(0).max(1);
        for (bin, &count) in counts.iter().enumerate() {
            let bar = (count * (HEIGHT as usize - 1) / tallest) as u32;
            let x0 = bin * bin_width + half * bin_width / 2;
            for x in x0..x0 + bin_width / 2 {
                for y in HEIGHT - bar..HEIGHT {
                    image.put_pixel(x as u32, y, colour);
                }
            }
        }
    }
    for x in 0..WIDTH {
        let e = max * x as f64 / (WIDTH - 1) as f64;
        let y = ((1.0 - model.confidence(e)) * (HEIGHT - 1) as f64).round() as u32;
        image.put_pixel(x, y.min(HEIGHT - 1), CURVE);
    }
    let x = column(boundary, max);
    for y in 0..HEIGHT {
        image.put_pixel(x, y, BOUNDARY);
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_shows_both_histograms_the_curve_and_the_boundary() {
        let model = ErrorModel::fit(&[1.0, 3.0]).unwrap();
        let picture = draw(&[1.0, 3.0, 2.0], &[2.0, 9.0, 9.5], &model, 0.1);
        assert_eq!(picture.dimensions(), (WIDTH, HEIGHT));
        let boundary = model.boundary(0.1);
        let max = x_max(&[1.0, 3.0, 2.0], &[2.0, 9.0, 9.5], boundary);
        assert_eq!(
            max, 9.5,
            "the 99th percentile of the errors is beyond twice the boundary"
        );
        let x = column(boundary, max);
        assert_eq!(*picture.get_pixel(x, HEIGHT / 2), BOUNDARY);
        // Left of μ the confidence is 1: the curve runs along the top row.
        assert_eq!(*picture.get_pixel(column(1.0, max), 0), CURVE);
        let count = |c: Rgb<u8>| picture.pixels().filter(|p| **p == c).count();
        assert!(count(LABELLED) > 0 && count(UNLABELLED) > 0);
    }
}
