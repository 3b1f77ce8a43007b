//! The training loss of the COT networks (paper eq. 2-3): an error over the pixels whose label
//! is known (label != 0), so unknown pixels neither help nor hurt. The paper's is the mean
//! absolute error; the mean squared error is cotnav's alternative ([`CotLoss`]).

use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// The per-pixel error a COT network is trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CotLoss {
    /// Masked MAE (paper eq. 2-3): where the labels of similar-looking pixels disagree, the
    /// network learns their median.
    #[default]
    Mae,
    /// Masked MSE: where they disagree, their mean (what the test MSE against the truth
    /// rewards).
    Mse,
}

impl CotLoss {
    /// The loss between `prediction` and `label` (same shape; label 0 = unknown) over the
    /// labelled pixels, 0 when none is labelled.
    pub fn masked(self, prediction: Tensor<4>, label: Tensor<4>) -> Tensor<1> {
        let known = label.clone().not_equal_elem(0.0).float();
        let count = known.clone().sum().clamp_min(1.0);
        let difference = prediction - label;
        let error = match self {
            CotLoss::Mae => difference.abs(),
            CotLoss::Mse => difference.square(),
        };
        (error * known).sum() / count
    }
}

/// The training loss of a batch whose last `copies` samples are shadowed copies of its first ones
/// ([`crate::augment::shadow::ShadowParams::consistency`]): `loss` of the originals' prediction
/// against their labels, plus `weight` times the mean squared difference between each copy's
/// prediction and its original's over every pixel and mode. The originals' prediction is the
/// fixed target there (no gradient reaches it through that term), so the network learns to see
/// through the shadow rather than to blur both.
pub fn shadow_consistent(
    loss: CotLoss,
    prediction: Tensor<4>,
    label: Tensor<4>,
    copies: usize,
    weight: f64,
) -> Tensor<1> {
    if copies == 0 {
        return loss.masked(prediction, label);
    }
    let originals = prediction.dims()[0] - copies;
    let clean = prediction.clone().narrow(0, 0, originals);
    let shadowed = prediction.narrow(0, originals, copies);
    let supervised = loss.masked(clean.clone(), label.narrow(0, 0, originals));
    let target = clean.narrow(0, 0, copies).detach();
    supervised + (shadowed - target).square().mean() * weight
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
        let mae = CotLoss::Mae.masked(prediction.clone(), label.clone());
        let mae = mae.into_scalar::<f32>();
        assert!((mae - 1.7 / 4.0).abs() < 1e-6, "{mae}");
        // 0.04 + 1 + 0 + 0.25 over 4 pixels.
        let mse = CotLoss::Mse.masked(prediction, label).into_scalar::<f32>();
        assert!((mse - 1.29 / 4.0).abs() < 1e-6, "{mse}");
    }

    #[test]
    fn the_shadow_consistency_pulls_the_copies_only_towards_their_originals() {
        let device = Device::default().autodiff();
        // Two originals (one labelled pixel each) and their two shadowed copies, 1 x 2 pixels.
        let p = Tensor::<4>::from_data(
            TensorData::new(
                vec![1.0f32, 0.6, 0.8, 1.4, 1.2, 0.6, 0.5, 1.4],
                [4, 1, 1, 2],
            ),
            &device,
        )
        .require_grad();
        let label = Tensor::from_data(
            TensorData::new(
                vec![1.2f32, 0.0, 0.0, 1.0, 9.0, 9.0, 9.0, 9.0],
                [4, 1, 1, 2],
            ),
            &device,
        );
        let total = shadow_consistent(CotLoss::Mse, p.clone(), label, 2, 0.5);
        // Labels of the originals: (1 - 1.2)^2 and (1.4 - 1)^2 over 2 pixels = 0.1; the copies'
        // labels (9) are not used. Copies against originals: 0.2^2, 0, 0.3^2, 0 over 4 = 0.0325.
        let value = total.clone().into_scalar::<f32>();
        assert!((value - (0.1 + 0.5 * 0.0325)).abs() < 1e-6, "{value}");
        let grads = total.backward();
        let g: Vec<f32> = p.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
        // Originals: only their labels' gradient, 2 (p - l) / 2; unlabelled pixels none.
        let expected = [-0.2, 0.0, 0.0, 0.4, 0.05, 0.0, -0.075, 0.0];
        for (got, want) in g.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{g:?}");
        }
        let plain = shadow_consistent(CotLoss::Mse, p.clone(), p.clone().zeros_like(), 0, 0.5);
        assert_eq!(
            plain.into_scalar::<f32>(),
            0.0,
            "no copies, the masked loss alone"
        );
    }

    #[test]
    fn no_label_gives_zero() {
        let device = Device::default();
        for loss in [CotLoss::Mae, CotLoss::Mse] {
            let value = loss
                .masked(tensor(&[1.0; 6], &device), tensor(&[0.0; 6], &device))
                .into_scalar::<f32>();
            assert_eq!(value, 0.0, "{loss:?}");
        }
    }

    #[test]
    fn the_mse_gradient_pulls_towards_the_mean_of_disagreeing_labels() {
        // One prediction 1.0 under labels 0.6, 0.6 and 2.0 (three pixels of one look): the MAE
        // gradient's sign follows the majority (descent goes down, to the median 0.6), the MSE's
        // is negative (descent goes up, to the mean 1.0667).
        let device = Device::default().autodiff();
        let p = Tensor::<4>::from_data(TensorData::new(vec![1.0f32; 3], [1, 1, 1, 3]), &device)
            .require_grad();
        let label = Tensor::from_data(
            TensorData::new(vec![0.6f32, 0.6, 2.0], [1, 1, 1, 3]),
            &device,
        );
        let sum_grad = |loss: CotLoss| {
            let grads = loss.masked(p.clone(), label.clone()).backward();
            p.grad(&grads).unwrap().sum().into_scalar::<f32>()
        };
        let mae = sum_grad(CotLoss::Mae);
        let mse = sum_grad(CotLoss::Mse);
        assert!((mae - 1.0 / 3.0).abs() < 1e-6, "{mae}");
        assert!((mse - 2.0 * (3.0 - 3.2) / 3.0).abs() < 1e-6, "{mse}");
    }
}
