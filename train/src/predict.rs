//! A trained network's COT for a dataset's keyframes at their own image size (the input of the
//! BEV map, paper §III-G): each keyframe padded to a multiple of 32 at its bottom-right, run in
//! batches of the run's batch size, and cropped back.

use crate::batch::Batch;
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
    let padded: Vec<_> = samples
        .iter()
        .map(|s| fit(s, ph, pw, Some((0, 0))))
        .collect();
    let input = Batch::from_samples(&padded, max_depth_m, device);
    let cot: Tensor<4> = trained.model.cot(input.rgb, input.depth);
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

/// `keyframe` of `dataset` as a network's normalised input, batch 1, centre-cropped or padded to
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
    let batch = Batch::from_samples(&[sample], max_depth_m, &burn::tensor::Device::default());
    let values = |t: Tensor<4>| {
        t.into_data().try_to_vec::<f32>().map_err(|e| {
            DataError::format(&dataset.root, "input", format!("not float values: {e:?}"))
        })
    };
    Ok((values(batch.rgb)?, values(batch.depth)?))
}
