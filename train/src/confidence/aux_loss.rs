//! The losses of the nested autoencoder (paper eq. 4-6): the auxiliary loss sums, over the
//! traversable masks of the batch, SE(S_i) = (μ_L1(S_i) - μ_L2(S_i))², where μ_L(S_i) is the mean
//! over the mask of the latent summed over its channels; the main loss is the squared
//! reconstruction error summed over the 4 channels, averaged over the traversable-labelled
//! pixels it is masked to.

use burn::tensor::Tensor;

/// Per mask slot, μ_L(S_i) of `latent [B, C, h, w]` under `weights [B, K, h, w]` (each slot's
/// weights sum to 1, or are all 0): `[B, K]`.
pub fn mask_means(latent: Tensor<4>, weights: Tensor<4>) -> Tensor<2> {
    let [b, k, h, w] = weights.dims();
    let summed = latent.sum_dim(1).reshape([b, 1, h * w]);
    (weights.reshape([b, k, h * w]) * summed)
        .sum_dim(2)
        .reshape([b, k])
}

/// SE(S_i) per mask slot `[B, K]` (eq. 5).
pub fn mask_errors(l1: Tensor<4>, l2: Tensor<4>, weights: Tensor<4>) -> Tensor<2> {
    (mask_means(l1, weights.clone()) - mask_means(l2, weights)).powi_scalar(2)
}

/// L_aux-reco (eq. 6): the sum of SE over the batch's masks (empty slots give 0).
pub fn aux_loss(l1: Tensor<4>, l2: Tensor<4>, weights: Tensor<4>) -> Tensor<1> {
    mask_errors(l1, l2, weights).sum()
}

/// L_main: squared error of `output` against `input` (both `[B, 4, H, W]`) summed over channels,
/// mean over the pixels where `mask [B, 1, H, W]` is 1 (0 when there are none).
pub fn main_loss(output: Tensor<4>, input: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let count = mask.clone().sum().clamp_min(1.0);
    ((output - input).powi_scalar(2).sum_dim(1) * mask).sum() / count
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn the_aux_loss_of_two_masks_is_the_hand_computed_sum() {
        let device = Device::default();
        let t = |v: Vec<f32>, shape: [usize; 4]| {
            Tensor::<4>::from_data(TensorData::new(v, shape), &device)
        };
        // One sample, 2 channels on a 1 x 3 grid. Channel sums: L1 = [3, 5, 7], L2 = [1, 5, 10].
        let l1 = t(vec![1.0, 2.0, 3.0, 2.0, 3.0, 4.0], [1, 2, 1, 3]);
        let l2 = t(vec![0.5, 2.5, 5.0, 0.5, 2.5, 5.0], [1, 2, 1, 3]);
        // Mask 1: cells 0 and 1 equally; mask 2: cell 2 only.
        let weights = t(vec![0.5, 0.5, 0.0, 0.0, 0.0, 1.0], [1, 2, 1, 3]);
        // μ_L1 = (4, 7), μ_L2 = (3, 10): SE = (1, 9), sum 10.
        let errors: Vec<f32> = mask_errors(l1.clone(), l2.clone(), weights.clone())
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(errors, vec![1.0, 9.0]);
        assert_eq!(aux_loss(l1, l2, weights).into_scalar::<f32>(), 10.0);
    }

    #[test]
    fn the_main_loss_averages_channel_summed_errors_over_masked_pixels() {
        let device = Device::default();
        let t = |v: Vec<f32>, shape: [usize; 4]| {
            Tensor::<4>::from_data(TensorData::new(v, shape), &device)
        };
        let input = t(vec![0.0; 8], [1, 4, 1, 2]);
        let output = t(vec![1.0, 2.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0], [1, 4, 1, 2]);
        // Pixel 0: 1 + 1 + 1 + 1 = 4; pixel 1 (masked out): 4.
        let mask = t(vec![1.0, 0.0], [1, 1, 1, 2]);
        assert_eq!(main_loss(output, input, mask).into_scalar::<f32>(), 4.0);
    }
}
