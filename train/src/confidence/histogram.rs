//! `confidence.png`, the paper's Fig. 6: histograms of SE(S_i) for the traversable-labelled masks
//! (orange) and the unlabelled ones (blue) on a log SE axis, the confidence curve c(e) (red, full
//! height = 1) and the decision boundary where c reaches the threshold (black), with a log SE
//! axis, a confidence axis and a legend around the plot.

use crate::confidence::score::ErrorModel;
use cotnav_data::figure::{self, Entry, GLYPH, INK, ROW};
use image::{Rgb, RgbImage};

/// Width of the plot area.
pub const WIDTH: u32 = 640;
/// Height of the plot area.
pub const HEIGHT: u32 = 360;
/// Margins of the figure around the plot: title above, confidence axis left, SE axis below.
pub const TOP: u32 = ROW + 4;
/// Left margin, room for the confidence numbers.
pub const LEFT: u32 = 5 * GLYPH;
/// Bottom margin, room for the SE numbers and the axis name.
pub const BOTTOM: u32 = 2 * ROW + 8;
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

/// The figure: the plot of [`plot`] framed by its axes (SE on a log scale below, confidence 0-1
/// on the left), a title and a legend on the right.
pub fn draw(labelled: &[f64], unlabelled: &[f64], model: &ErrorModel, threshold: f64) -> RgbImage {
    let inner = plot(labelled, unlabelled, model, threshold);
    let boundary = model.boundary(threshold);
    let (lo, hi) = x_range(labelled, unlabelled, model, boundary);
    let threshold_label = format!("boundary, c = {threshold}");
    let entries = [
        Entry {
            colour: LABELLED,
            label: "traversable masks",
        },
        Entry {
            colour: UNLABELLED,
            label: "unlabelled masks",
        },
        Entry {
            colour: CURVE,
            label: "confidence c(e)",
        },
        Entry {
            colour: BOUNDARY,
            label: &threshold_label,
        },
    ];
    let right = figure::legend_width(&entries) + 16;
    let mut image =
        RgbImage::from_pixel(LEFT + WIDTH + right, TOP + HEIGHT + BOTTOM, figure::PAPER);
    image::imageops::replace(&mut image, &inner, LEFT as i64, TOP as i64);
    let (left, top, bottom) = (LEFT as i64, TOP as i64, (TOP + HEIGHT) as i64);
    figure::fill(&mut image, left - 1, top, 1, HEIGHT + 1, INK);
    figure::fill(&mut image, left - 1, bottom, WIDTH + 1, 1, INK);
    figure::draw_text(
        &mut image,
        left,
        2,
        "error e of each mask (histograms scaled to their tallest bin)",
        INK,
    );
    for (c, label) in [(1.0, "1.0"), (0.5, "0.5"), (0.0, "0.0")] {
        let y = top + ((1.0 - c) * (HEIGHT - 1) as f64).round() as i64;
        figure::fill(&mut image, left - 4, y, 3, 1, INK);
        let x = left - 6 - figure::text_width(label) as i64;
        figure::draw_text(&mut image, x, y - GLYPH as i64 / 2, label, INK);
    }
    for e in se_ticks((lo, hi)) {
        let x = left + column(e, (lo, hi)) as i64;
        figure::fill(&mut image, x, bottom + 1, 1, 3, INK);
        let label = format!("{e:.0e}");
        let half = figure::text_width(&label) as i64 / 2;
        figure::draw_text(&mut image, x - half, bottom + 5, &label, INK);
    }
    figure::draw_text(
        &mut image,
        left,
        bottom + 5 + ROW as i64,
        "e (SE or reconstruction error, log scale); left axis: c(e)",
        INK,
    );
    figure::legend(&mut image, left + WIDTH as i64 + 12, top, &entries);
    image
}

/// The powers of ten inside `range` at which the SE axis is numbered, at least
/// [`MIN_TICK_GAP`] pixels apart; the range's ends when it holds fewer than two.
pub fn se_ticks((lo, hi): (f64, f64)) -> Vec<f64> {
    let mut ticks: Vec<f64> = Vec::new();
    for k in lo.log10().ceil() as i32..=hi.log10().floor() as i32 {
        let e = 10f64.powi(k);
        let far = ticks
            .last()
            .is_none_or(|&t| column(e, (lo, hi)) >= column(t, (lo, hi)) + MIN_TICK_GAP);
        if far {
            ticks.push(e);
        }
    }
    if ticks.len() < 2 {
        ticks = vec![lo, hi];
    }
    ticks
}

/// Fewest pixels between two numbered SE ticks.
const MIN_TICK_GAP: u32 = 6 * GLYPH;

/// The plot area alone; each histogram is scaled to its own tallest bin (the unlabelled masks
/// usually outnumber the labelled ones).
pub fn plot(labelled: &[f64], unlabelled: &[f64], model: &ErrorModel, threshold: f64) -> RgbImage {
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
        let picture = plot(&labelled, &unlabelled, &model, 0.1);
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
        // The figure holds the plot at (LEFT, TOP), framed by the axes.
        let figure = draw(&labelled, &unlabelled, &model, 0.1);
        assert!(figure.width() > LEFT + WIDTH && figure.height() == TOP + HEIGHT + BOTTOM);
        assert_eq!(*figure.get_pixel(LEFT + x, TOP + HEIGHT / 2), BOUNDARY);
        assert_eq!(*figure.get_pixel(LEFT - 1, TOP + 10), INK);
        assert_eq!(*figure.get_pixel(LEFT + 10, TOP + HEIGHT), INK);
        // Decade ticks 1 and 10 lie inside [1, 95]; a tick mark below each.
        assert_eq!(se_ticks(range), vec![1.0, 10.0]);
        let x10 = LEFT + column(10.0, range);
        assert_eq!(*figure.get_pixel(x10, TOP + HEIGHT + 2), INK);
        // Under a decade wide: the range's ends.
        assert_eq!(se_ticks((2.0, 5.0)), vec![2.0, 5.0]);
    }
}
