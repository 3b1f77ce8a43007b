//! Evaluation metrics (paper §IV-C, Table I-II): masked mean squared error against labels or
//! ground truth, accumulated as sums so that a split's MSE is over all its pixels, not a mean
//! of per-batch means.

use burn::tensor::Tensor;

/// Sum of squared errors and count of labelled pixels (label != 0) of a batch.
pub fn squared_error_sum(prediction: Tensor<4>, label: Tensor<4>) -> (f64, f64) {
    let known = label.clone().not_equal_elem(0.0).float();
    let count = known.clone().sum().into_scalar::<f64>();
    let sum = ((prediction - label).powi_scalar(2) * known)
        .sum()
        .into_scalar::<f64>();
    (sum, count)
}

/// A running masked MSE.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MaskedMse {
    sum: f64,
    count: f64,
}

impl MaskedMse {
    /// Adds a batch.
    pub fn add(&mut self, prediction: Tensor<4>, label: Tensor<4>) {
        let (sum, count) = squared_error_sum(prediction, label);
        self.sum += sum;
        self.count += count;
    }

    /// The MSE so far, `None` before any labelled pixel.
    pub fn value(&self) -> Option<f64> {
        (self.count > 0.0).then(|| self.sum / self.count)
    }

    /// Adds one labelled pixel's squared error, computed elsewhere (the baseline's, on the CPU).
    pub fn add_squared_error(&mut self, squared_error: f64) {
        self.sum += squared_error;
        self.count += 1.0;
    }

    /// Adds the sums of another running MSE.
    pub fn merge(&mut self, other: &MaskedMse) {
        self.sum += other.sum;
        self.count += other.count;
    }

    /// Labelled pixels seen.
    pub fn pixels(&self) -> f64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn the_mse_is_over_all_labelled_pixels_of_all_batches() {
        let device = Device::default();
        let t = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, [1, 1, 1, 4]), &device);
        let mut mse = MaskedMse::default();
        assert_eq!(mse.value(), None);
        mse.add(t(vec![1.0, 2.0, 3.0, 4.0]), t(vec![1.5, 0.0, 2.0, 0.0]));
        mse.add(t(vec![0.0, 0.0, 0.0, 1.0]), t(vec![0.0, 0.0, 0.0, 2.0]));
        // (0.25 + 1 + 1) / 3
        assert!((mse.value().unwrap() - 2.25 / 3.0).abs() < 1e-9);
        assert_eq!(mse.pixels(), 3.0);
    }
}
