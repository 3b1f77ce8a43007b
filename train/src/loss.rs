//! The training loss of the COT networks (paper eq. 2-3): mean absolute error over the pixels
//! whose label is known (label != 0), so unknown pixels neither help nor hurt.

use burn::tensor::Tensor;

/// Masked MAE between `prediction` and `label` (same shape; label 0 = unknown): the mean of
/// |prediction - label| over labelled pixels, 0 when none is labelled.
pub fn masked_mae(prediction: Tensor<4>, label: Tensor<4>) -> Tensor<1> {
    let known = label.clone().not_equal_elem(0.0).float();
    let count = known.clone().sum().clamp_min(1.0);
    ((prediction - label).abs() * known).sum() / count
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn tensor(values: &[f32], device: &Device) -> Tensor<4> {
        Tensor::from_data(TensorData::new(values.to_vec(), [1, 1, 2, 3]), device)
    }

    #[test]
    fn unknown_pixels_are_left_out_of_the_mean() {
        let device = Device::default();
        let prediction = tensor(&[1.0, 0.5, 2.0, 0.7, 9.0, 1.5], &device);
        let label = tensor(&[1.2, 0.0, 1.0, 0.7, 0.0, 2.0], &device);
        // |1 - 1.2| + |2 - 1| + |0.7 - 0.7| + |1.5 - 2| = 0.2 + 1 + 0 + 0.5 over 4 pixels.
        let loss = masked_mae(prediction, label).into_scalar::<f32>();
        assert!((loss - 1.7 / 4.0).abs() < 1e-6, "{loss}");
    }

    #[test]
    fn no_label_gives_zero() {
        let device = Device::default();
        let loss =
            masked_mae(tensor(&[1.0; 6], &device), tensor(&[0.0; 6], &device)).into_scalar::<f32>();
        assert_eq!(loss, 0.0);
    }
}
