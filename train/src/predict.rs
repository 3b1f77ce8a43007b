//! A trained network's COT for a dataset's keyframes at their own image size (the input of the
//! BEV map, paper §III-G): each keyframe lit as the run's network is (before padding, so the
//! padding does not darken what borders it), padded to a multiple of 32 at its bottom-right, run
//! in batches of the run's batch size, and cropped back.

use crate::batch::{Batch, InputLight, IMAGENET_MEAN, IMAGENET_STD};
use crate::checkpoint::TrainedNetwork;
use crate::samples::{fit, load_rgbd, Sample};
use burn::tensor::Tensor;
use cotnav_data::error::{DataError, Result};
use cotnav_data::frame::Frame;
use cotnav_data::Dataset;
use cotnav_model::CotNetwork;

/// Predicts keyframes `picks` (indices into `dataset.keyframes`) with `trained` on `device`:
/// the COT of its channel `mode` (the index of a locomotion mode; 0 for a single-mode network).
pub fn predict_keyframes(
    trained: &TrainedNetwork,
    dataset: &Dataset,
    picks: &[usize],
    mode: usize,
    device: &burn::tensor::Device,
) -> Result<Vec<Frame>> {
    let max_depth = dataset.spec.camera.max_depth_m as f32;
    let mut out = Vec::with_capacity(picks.len());
    for batch in picks.chunks(trained.config.optim.batch_size.max(1)) {
        let samples = batch
            .iter()
            .map(|&k| load_rgbd(dataset, &dataset.keyframes[k]))
            .collect::<Result<Vec<_>>>()?;
        let cot = predict_samples(trained, &samples, max_depth, mode, device)
            .map_err(|why| DataError::format(&dataset.root, "prediction", why))?;
        out.extend(samples.into_iter().zip(cot).map(|(sample, cot)| Frame {
            cot,
            depth: sample.depth,
        }));
    }
    Ok(out)
}

/// The COT per pixel of channel `mode` (a locomotion mode's index) of each of `samples` (of one
/// size) as one batch, each padded to a multiple of 32 at its bottom-right and cropped back,
/// depth normalised by `max_depth_m`; the error says why the network's output could not be read.
pub fn predict_samples(
    trained: &TrainedNetwork,
    samples: &[Sample],
    max_depth_m: f32,
    mode: usize,
    device: &burn::tensor::Device,
) -> std::result::Result<Vec<Vec<f32>>, String> {
    let Some(first) = samples.first() else {
        return Ok(Vec::new());
    };
    let (h, w) = (first.height, first.width);
    let (ph, pw) = (h.div_ceil(32) * 32, w.div_ceil(32) * 32);
    let (rgb, depth) = padded_input(
        samples,
        max_depth_m,
        trained.config.model.light,
        (ph, pw),
        device,
    );
    let cot: Tensor<4> = trained.model.cot(rgb, depth);
    let channels = cot.dims()[1];
    if mode >= channels {
        return Err(format!("no COT channel {mode}: the network has {channels}"));
    }
    let values: Vec<f32> = cot
        .narrow(1, mode, 1)
        .into_data()
        .try_to_vec()
        .map_err(|e| format!("not float values: {e:?}"))?;
    Ok((0..samples.len())
        .map(|b| {
            let image = &values[b * ph * pw..(b + 1) * ph * pw];
            (0..h)
                .flat_map(|y| image[y * pw..y * pw + w].iter().copied())
                .collect()
        })
        .collect())
}

/// The network's input `rgb`, `depth` of `samples` (of one size): lit by `light`, then padded at
/// the bottom-right to `(height, width)` with black RGB (normalised) and no depth, as `fit` pads
/// a sample.
fn padded_input(
    samples: &[Sample],
    max_depth_m: f32,
    light: InputLight,
    (height, width): (usize, usize),
    device: &burn::tensor::Device,
) -> (Tensor<4>, Tensor<4>) {
    let input = Batch::from_samples(samples, max_depth_m, light, device);
    let black = IMAGENET_MEAN
        .iter()
        .zip(IMAGENET_STD)
        .map(|(m, s)| (0.0 - m) / s)
        .collect::<Vec<f32>>();
    (
        pad_bottom_right(input.rgb, height, width, &black),
        pad_bottom_right(input.depth, height, width, &[0.0]),
    )
}

/// `x [B, C, H, W]` padded at its bottom-right to `height` x `width` with `fill[c]` in channel c.
fn pad_bottom_right(x: Tensor<4>, height: usize, width: usize, fill: &[f32]) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    if (h, w) == (height, width) {
        return x;
    }
    let device = x.device();
    let fill = Tensor::<1>::from_floats(fill, &device).reshape([1, c, 1, 1]);
    (Tensor::<4>::zeros([b, c, height, width], &device) + fill)
        .slice_assign([0..b, 0..c, 0..h, 0..w], x)
}

/// `keyframe` of `dataset` as a network's normalised input (as recorded: an exported network
/// lights its RGB itself), batch 1, centre-cropped or padded to
/// `height` x `width` as evaluation does: the values of `rgb [1, 3, H, W]` and
/// `depth [1, 1, H, W]` (depth divided by `max_depth_m`).
pub fn keyframe_input(
    dataset: &Dataset,
    keyframe: &cotnav_data::Keyframe,
    height: usize,
    width: usize,
    max_depth_m: f32,
) -> Result<(Vec<f32>, Vec<f32>)> {
    let sample = fit(&load_rgbd(dataset, keyframe)?, height, width, None);
    let batch = Batch::from_samples(
        &[sample],
        max_depth_m,
        InputLight::Recorded,
        &burn::tensor::Device::default(),
    );
    let values = |t: Tensor<4>| {
        t.into_data().try_to_vec::<f32>().map_err(|e| {
            DataError::format(&dataset.root, "input", format!("not float values: {e:?}"))
        })
    };
    Ok((values(batch.rgb)?, values(batch.depth)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(width: usize, height: usize) -> Sample {
        let n = width * height;
        Sample {
            width,
            height,
            rgb: (0..3 * n)
                .map(|i| ((i * 37) % 101) as f32 / 100.0)
                .collect(),
            depth: (0..n).map(|i| (i % 7) as f32).collect(),
            label: vec![0.0; n],
        }
    }

    #[test]
    fn recorded_input_is_padded_as_fit_pads_and_lit_input_is_lit_before_padding() {
        let device = burn::tensor::Device::default();
        let s = sample(45, 30);
        let (rgb, depth) = padded_input(
            std::slice::from_ref(&s),
            10.0,
            InputLight::Recorded,
            (32, 64),
            &device,
        );
        let fitted = Batch::from_samples(
            &[fit(&s, 32, 64, Some((0, 0)))],
            10.0,
            InputLight::Recorded,
            &device,
        );
        assert_eq!(rgb.into_data(), fitted.rgb.into_data());
        assert_eq!(depth.into_data(), fitted.depth.into_data());
        // Lit: the image's own pixels are those of the unpadded image lit, the rest black.
        let (rgb, _) = padded_input(
            std::slice::from_ref(&s),
            10.0,
            InputLight::LocalMean,
            (32, 64),
            &device,
        );
        let alone = Batch::from_samples(&[s], 10.0, InputLight::LocalMean, &device).rgb;
        let inside = rgb.clone().slice([0..1, 0..3, 0..30, 0..45]);
        assert_eq!(inside.into_data(), alone.into_data());
        let below: Vec<f32> = rgb
            .slice([0..1, 0..1, 30..32, 0..64])
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let black = -IMAGENET_MEAN[0] / IMAGENET_STD[0];
        assert!(
            below.iter().all(|v| (v - black).abs() < 1e-6),
            "{:?}",
            &below[..4]
        );
    }
}
