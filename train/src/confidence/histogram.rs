//! `confidence.png`, the paper's Fig. 6: histograms of SE(S_i) for the traversable-labelled masks
//! (orange) and the unlabelled ones (blue) on a log SE axis, the confidence curve c(e) (red, full
//! height = 1) and the decision boundary where c reaches the threshold (black).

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

/// The SE range shown, on a log scale (errors span orders of magnitude): from the 1st to the
/// 99th percentile of all errors, widened to include μ and twice the boundary.
pub fn x_range(
    labelled: &[f64],
    unlabelled: &[f64],
    model: &ErrorModel,
    boundary: f64,
) -> (f64, f64) {
    let mut all: Vec<f64> = labelled
        .iter()
        .chain(unlabelled)
        .copied()
        .filter(|e| *e > 0.0)
        .collect();
    all.sort_by(f64::total_cmp);
    let at = |q: usize| all.get((all.len() * q) / 100).copied();
    let floor = (boundary * 1e-6).max(f64::MIN_POSITIVE);
    let lo = at(1).unwrap_or(floor).min(model.mean.max(floor)).max(floor);
    let hi = at(99).unwrap_or(boundary).max(2.0 * boundary);
    (lo, hi.max(lo * 10.0))
}

/// Column of error `e` on the log scale of `range`.
pub fn column(e: f64, (lo, hi): (f64, f64)) -> u32 {
    let t = (e.max(lo).ln() - lo.ln()) / (hi.ln() - lo.ln());
    (t * (WIDTH - 1) as f64).clamp(0.0, (WIDTH - 1) as f64) as u32
}

/// Draws the figure; each histogram is scaled to its own tallest bin (the unlabelled masks
/// usually outnumber the labelled ones).
pub fn draw(labelled: &[f64], unlabelled: &[f64], model: &ErrorModel, threshold: f64) -> RgbImage {
    let mut image = RgbImage::from_pixel(WIDTH, HEIGHT, Rgb([255, 255, 255]));
    let boundary = model.boundary(threshold);
    let range = x_range(labelled, unlabelled, model, boundary);
    let bin_width = WIDTH as usize / BINS;
    for (values, colour, half) in [(labelled, LABELLED, 0), (unlabelled, UNLABELLED, 1)] {
        let mut counts = [0usize; BINS];
        for &e in values {
            counts[(column(e, range) as usize * BINS / WIDTH as usize).min(BINS - 1)] += 1;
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
    let (lo, hi) = range;
    for x in 0..WIDTH {
        let e = (lo.ln() + (hi.ln() - lo.ln()) * x as f64 / (WIDTH - 1) as f64).exp();
        let y = ((1.0 - model.confidence(e)) * (HEIGHT - 1) as f64).round() as u32;
        image.put_pixel(x, y.min(HEIGHT - 1), CURVE);
    }
    let x = column(boundary, range);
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
        let model = ErrorModel::fit(&[1.0, 3.0], false).unwrap();
        let (labelled, unlabelled) = ([1.0, 3.0, 2.0], [2.0, 90.0, 95.0]);
        let picture = draw(&labelled, &unlabelled, &model, 0.1);
        assert_eq!(picture.dimensions(), (WIDTH, HEIGHT));
        let boundary = model.boundary(0.1);
        let range = x_range(&labelled, &unlabelled, &model, boundary);
        // From the smallest error (1st percentile of 6) to the largest (99th), log-spaced.
        assert_eq!(range, (1.0, 95.0));
        assert_eq!(column(1.0, range), 0);
        assert_eq!(column(95.0, range), WIDTH - 1);
        let x = column(boundary, range);
        assert_eq!(
            x,
            ((boundary.ln() / 95f64.ln()) * (WIDTH - 1) as f64) as u32
        );
        assert_eq!(*picture.get_pixel(x, HEIGHT / 2), BOUNDARY);
        // Left of μ the confidence is 1: the curve runs along the top row.
        assert_eq!(*picture.get_pixel(column(1.5, range), 0), CURVE);
        let count = |c: Rgb<u8>| picture.pixels().filter(|p| **p == c).count();
        assert!(count(LABELLED) > 0 && count(UNLABELLED) > 0);
    }
}
