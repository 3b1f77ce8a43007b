//! What a label set allows by itself on a synthetic world: the test figure of a predictor that
//! reproduces the labels exactly where they are known and predicts their mean COT everywhere
//! else, as a ratio to predicting the mean everywhere (the suite's baseline). A network trained on
//! the labels beats this ratio only by predicting the unlabelled pixels better than the mean.

use cotnav_data::dataset::Dataset;
use cotnav_data::error::Result;
use cotnav_data::images::{read_gray16, COT_SCALE};
use rayon::prelude::*;
use std::path::Path;

/// Sums over a world's pixels with ground truth (gt COT `g`, label `l`, 0 = unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sums {
    /// Σ (l - g)² over labelled pixels.
    labelled_sq_error: f64,
    /// Σ l and the count of labelled pixels (for the labels' mean).
    label_sum: f64,
    labelled: f64,
    /// Count, Σ g and Σ g² over unlabelled pixels.
    unlabelled: f64,
    unlabelled_gt: f64,
    unlabelled_gt_sq: f64,
    /// Count, Σ g and Σ g² over every pixel.
    all: f64,
    all_gt: f64,
    all_gt_sq: f64,
}

impl Sums {
    fn add(mut self, label: u16, gt: u16) -> Self {
        if gt == 0 {
            return self;
        }
        let g = gt as f64 / COT_SCALE;
        if label == 0 {
            self.unlabelled += 1.0;
            self.unlabelled_gt += g;
            self.unlabelled_gt_sq += g * g;
        } else {
            let l = label as f64 / COT_SCALE;
            self.labelled_sq_error += (l - g) * (l - g);
            self.label_sum += l;
            self.labelled += 1.0;
        }
        self.all += 1.0;
        self.all_gt += g;
        self.all_gt_sq += g * g;
        self
    }

    fn merge(self, o: Sums) -> Sums {
        Sums {
            labelled_sq_error: self.labelled_sq_error + o.labelled_sq_error,
            label_sum: self.label_sum + o.label_sum,
            labelled: self.labelled + o.labelled,
            unlabelled: self.unlabelled + o.unlabelled,
            unlabelled_gt: self.unlabelled_gt + o.unlabelled_gt,
            unlabelled_gt_sq: self.unlabelled_gt_sq + o.unlabelled_gt_sq,
            all: self.all + o.all,
            all_gt: self.all_gt + o.all_gt,
            all_gt_sq: self.all_gt_sq + o.all_gt_sq,
        }
    }

    /// Σ (m - g)² = n m² - 2 m Σg + Σg², the squared error of the constant `m`.
    fn constant_sq_error(m: f64, n: f64, sum: f64, sum_sq: f64) -> f64 {
        n * m * m - 2.0 * m * sum + sum_sq
    }

    fn ratio(&self) -> Option<f64> {
        if self.labelled == 0.0 {
            return None;
        }
        let mean = self.label_sum / self.labelled;
        let baseline = Self::constant_sq_error(mean, self.all, self.all_gt, self.all_gt_sq);
        let alone = self.labelled_sq_error
            + Self::constant_sq_error(
                mean,
                self.unlabelled,
                self.unlabelled_gt,
                self.unlabelled_gt_sq,
            );
        (baseline > 0.0).then(|| alone / baseline)
    }
}

/// The ratio of the labels in `labels` (a `labels/<set>/` folder of `dataset`) over every
/// keyframe with a `gt/` image: MSE vs gt of "the label where known, the labels' mean elsewhere"
/// over MSE vs gt of "the labels' mean everywhere". `None` without gt or without any label.
pub fn labels_alone_ratio(dataset: &Dataset, labels: &Path) -> Result<Option<f64>> {
    let size = Some(dataset.image_size());
    let sums = dataset
        .keyframes
        .par_iter()
        .filter(|k| dataset.gt_path(k).is_file())
        .map(|k| -> Result<Sums> {
            let gt = dataset.read_gt(k)?;
            let label = read_gray16(&labels.join(format!("{}.png", k.file_stem())), size)?;
            Ok(label
                .as_raw()
                .iter()
                .zip(gt.as_raw())
                .fold(Sums::default(), |s, (&l, &g)| s.add(l, g)))
        })
        .try_reduce(Sums::default, |a, b| Ok(a.merge(b)))?;
    Ok(sums.ratio())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ratio_is_the_labels_error_plus_the_means_on_unlabelled_pixels() {
        // gt 0.5, 1.0, 1.5, 2.0 (and one pixel without gt); labels 0.6, 1.0, unknown, unknown.
        let pixels = [(600, 500), (1000, 1000), (0, 1500), (0, 2000), (1200, 0)];
        let sums = pixels
            .iter()
            .fold(Sums::default(), |s, &(l, g)| s.add(l, g));
        // Labels' mean 0.8. Alone: 0.01 + 0 + 0.49 + 1.44 = 1.94; mean everywhere:
        // 0.09 + 0.04 + 0.49 + 1.44 = 2.06.
        let ratio = sums.ratio().unwrap();
        assert!((ratio - 1.94 / 2.06).abs() < 1e-12, "{ratio}");
        assert_eq!(Sums::default().add(0, 900).ratio(), None);
    }
}
