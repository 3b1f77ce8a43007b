//! Batches of training samples as tensors, normalised as the networks expect (docs/architecture.md
//! §Models): RGB with ImageNet mean and standard deviation, depth in metres / max depth, labels
//! as COT (0 unknown). A COT network's RGB is lit as its config says ([`InputLight`]) here, on
//! the device, so that training, evaluation and prediction see one input.

use crate::samples::Sample;
use burn::tensor::{Device, Tensor, TensorData};

pub use cotnav_model::{InputLight, IMAGENET_MEAN, IMAGENET_STD};

/// A batch on a device.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Normalised RGB `[B, 3, H, W]`.
    pub rgb: Tensor<4>,
    /// Depth / max depth `[B, 1, H, W]` (0 where there is no return).
    pub depth: Tensor<4>,
    /// COT labels `[B, M, H, W]`, a channel per locomotion mode.
    pub label: Tensor<4>,
    /// How many of the last samples are shadowed copies of the first ones, for the
    /// shadow-consistency loss (`augment.shadow.consistency`); 0 in every other batch.
    pub shadowed_copies: usize,
}

impl Batch {
    /// Stacks samples of one size into a batch; depth is divided by `max_depth_m`, RGB lit by
    /// `light` (C-SAM's autoencoder and ground truth take [`InputLight::Recorded`]).
    pub fn from_samples(
        samples: &[Sample],
        max_depth_m: f32,
        light: InputLight,
        device: &Device,
    ) -> Batch {
        let (w, h) = (samples[0].width, samples[0].height);
        let n = w * h;
        let b = samples.len();
        let mut rgb = Vec::with_capacity(b * 3 * n);
        let mut depth = Vec::with_capacity(b * n);
        let modes = samples[0].modes();
        let mut label = Vec::with_capacity(b * n * modes);
        for s in samples {
            assert_eq!(
                (s.width, s.height),
                (w, h),
                "samples of one batch share their size"
            );
            for c in 0..3 {
                rgb.extend(
                    s.rgb
                        .iter()
                        .skip(c)
                        .step_by(3)
                        .map(|v| (v - IMAGENET_MEAN[c]) / IMAGENET_STD[c]),
                );
            }
            depth.extend(s.depth.iter().map(|d| d / max_depth_m));
            label.extend_from_slice(&s.label);
        }
        Batch {
            rgb: light.apply(Tensor::from_data(
                TensorData::new(rgb, [b, 3, h, w]),
                device,
            )),
            depth: Tensor::from_data(TensorData::new(depth, [b, 1, h, w]), device),
            label: Tensor::from_data(TensorData::new(label, [b, modes, h, w]), device),
            shadowed_copies: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_are_planar_and_normalised() {
        let s = Sample {
            width: 2,
            height: 1,
            rgb: vec![0.485, 1.0, 0.0, 1.0, 0.456, 0.406],
            depth: vec![5.0, 0.0],
            label: vec![1.2, 0.0],
        };
        let batch = Batch::from_samples(
            &[s.clone(), s],
            10.0,
            InputLight::Recorded,
            &Device::default(),
        );
        assert_eq!(batch.rgb.dims(), [2, 3, 1, 2]);
        let rgb: Vec<f32> = batch.rgb.into_data().try_to_vec::<f32>().unwrap();
        assert!(rgb[0].abs() < 1e-6, "R of pixel 0 is the mean");
        assert!(
            (rgb[1] - (1.0 - 0.485) / 0.229).abs() < 1e-5,
            "R of pixel 1"
        );
        assert!(
            (rgb[2] - (1.0 - 0.456) / 0.224).abs() < 1e-5,
            "G of pixel 0"
        );
        assert!(rgb[3].abs() < 1e-6 && rgb[5].abs() < 1e-6);
        let depth: Vec<f32> = batch.depth.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(&depth[..2], &[0.5, 0.0]);
        let label: Vec<f32> = batch.label.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(&label[..2], &[1.2, 0.0]);
    }
}
