//! C-SAM's decision and output: every mask of every keyframe scored with the trained
//! autoencoder, the error model fitted on the held-out traversable masks, the unlabelled masks
//! at or below the confidence threshold turned non-traversable, and `labels/c-sam/` written
//! (staged, then renamed) with `masks.csv`, `stats.json`, `confidence.png`, the weights and, on
//! request, the previews.

use super::{ConfidenceSummary, Inputs, KeyframeMasks, MaskCounts, MaskRow, AUTOENCODER_FILE};
use crate::confidence::aux_loss::{mask_errors, mask_means};
use crate::confidence::config::{ConfidenceConfig, ErrorDistribution, MaskScore};
use crate::confidence::score::{ErrorModel, MaskKind};
use crate::error::{OnFile, Result, TrainError};
use crate::samples::Sample;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;
use cotnav_data::atomic::StagedDir;
use cotnav_data::dataset::files;
use cotnav_data::images::{encode_cot, write_rgb};
use cotnav_data::DataError;
use cotnav_labels::c_sam::{labels_of, turn_masks};
use cotnav_labels::masks::Mask;
use cotnav_labels::preview;
use cotnav_labels::stats::{GtAgreement, KeyframeStats};
use cotnav_labels::writer::write_keyframe;
use cotnav_model::autoencoder::NestedAutoencoder;
use rayon::prelude::*;

/// One keyframe after scoring: SL-SAM labels, masks, kinds and SE per mask.
struct Scored {
    labels: Vec<f32>,
    masks: KeyframeMasks,
    errors: Vec<f64>,
}

pub(super) fn score_and_write(
    inputs: &Inputs,
    model: &NestedAutoencoder,
    config: &ConfidenceConfig,
    device: &Device,
    losses: Vec<f32>,
    calibration: &[usize],
    outputs: super::Outputs,
) -> Result<ConfidenceSummary> {
    let n = inputs.dataset.keyframes.len();
    let mut scored: Vec<Scored> = Vec::with_capacity(n);
    let keyframes: Vec<usize> = (0..n).collect();
    for chunk in keyframes.chunks(config.batch_size.max(1)) {
        let prepared = chunk
            .par_iter()
            .map(|&k| {
                let (sample, labels) = inputs.sample(k)?;
                let masks = inputs.masks(k, &labels, config)?;
                Ok((sample, labels, masks))
            })
            .collect::<Result<Vec<_>>>()?;
        let samples: Vec<Sample> = prepared.iter().map(|p| p.0.clone()).collect();
        // Each mask is scored on its pixels with a depth return: the autoencoder learnt RGB-D
        // of terrain, which always has depth, so a missing return alone would read as novelty.
        let (w, _) = inputs.dataset.image_size();
        let pw = inputs.padded.1;
        let with_depth: Vec<Vec<Mask>> = prepared
            .iter()
            .map(|p| {
                p.2.masks
                    .iter()
                    .map(|m| with_depth_return(m, &p.0.depth, w as usize, pw))
                    .collect()
            })
            .collect();
        let cells: Vec<_> = with_depth.iter().map(|m| inputs.cells(m)).collect();
        let (rgbd, _, weights) = inputs.batch(&samples, &cells, device);
        let out = model.forward(rgbd.clone());
        let errors = if config.score == MaskScore::Reconstruction {
            let full: Vec<_> = with_depth.iter().map(|m| inputs.cells_at(m, 1)).collect();
            let squared = (out.reconstruction - rgbd).powi_scalar(2);
            mask_means(squared, inputs.weights(&full, 1, device))
        } else {
            mask_errors(out.l1, out.l2, weights)
        };
        let errors: Vec<f32> = errors.into_data().try_to_vec()?;
        let slots = errors.len() / chunk.len();
        let (iw, ih) = inputs.dataset.image_size();
        let min_area = (config.min_mask_share * (iw * ih) as f64).ceil() as usize;
        for (i, (_, labels, masks)) in prepared.into_iter().enumerate() {
            // Masks with too few depth returns to score are left unscored (NaN).
            let errors = errors[i * slots..i * slots + masks.masks.len()]
                .iter()
                .zip(&with_depth[i])
                .map(|(&e, m)| {
                    if m.area() >= min_area.max(1) {
                        e as f64
                    } else {
                        f64::NAN
                    }
                })
                .collect();
            scored.push(Scored {
                labels,
                masks,
                errors,
            });
        }
    }
    if scored.iter().all(|s| s.masks.masks.is_empty()) {
        return Err(TrainError::Input(format!(
            "{}: no masks of at least {} % of the image in any keyframe; nothing written",
            inputs.dataset.root.display(),
            100.0 * config.min_mask_share
        )));
    }
    let of_kind = |kind: MaskKind, only: Option<&[usize]>| -> Vec<f64> {
        scored
            .iter()
            .enumerate()
            .filter(|(k, _)| only.is_none_or(|keep| keep.contains(k)))
            .flat_map(|(_, s)| {
                s.masks
                    .kinds
                    .iter()
                    .zip(&s.errors)
                    .filter(move |(k, e)| **k == kind && e.is_finite())
                    .map(|(_, &e)| e)
            })
            .collect()
    };
    let (labelled_errors, unlabelled_errors) = (
        of_kind(MaskKind::Traversable, Some(calibration)),
        of_kind(MaskKind::Unlabelled, None),
    );
    let model_fit = ErrorModel::fit(
        &labelled_errors,
        config.error_model == ErrorDistribution::Lognormal,
    )
    .map_err(|e| {
        TrainError::Undefined(format!(
            "{}: nothing written: {e}",
            inputs.dataset.root.display()
        ))
    })?;
    let boundary = model_fit.boundary(config.confidence_threshold);
    let target = super::c_sam_dir(&inputs.dataset.root);
    let staged = StagedDir::create(&target, outputs.existing, "cotnav confidence")?;
    let nt = inputs.nt();
    let (w, h) = inputs.dataset.image_size();
    let has_gt = inputs.dataset.root.join(files::GT).is_dir();
    let mut counts = MaskCounts {
        traversable: of_kind(MaskKind::Traversable, None).len(),
        calibration_traversable: labelled_errors.len(),
        unlabelled: unlabelled_errors.len(),
        other: of_kind(MaskKind::Other, None).len(),
        unscored: scored
            .iter()
            .flat_map(|s| &s.errors)
            .filter(|e| !e.is_finite())
            .count(),
        ..MaskCounts::default()
    };
    let (mut turned_pixels, mut turned_on_obstacles, mut turned_without_gt) = (0u64, 0u64, 0u64);
    let mut agreement = GtAgreement::default();
    let mut per_keyframe = Vec::with_capacity(n);
    let mut sl_sam_labelled = 0.0;
    let wall = encode_cot(nt as f64);
    let mut rows = csv::Writer::from_writer(Vec::new());
    for (k, s) in scored.iter().enumerate() {
        let keyframe = &inputs.dataset.keyframes[k];
        counts.too_small += s.masks.too_small;
        let gt = if has_gt {
            Some(inputs.dataset.read_gt(keyframe)?)
        } else {
            None
        };
        let mut turned = Vec::new();
        for (i, ((mask, kind), &e)) in s
            .masks
            .masks
            .iter()
            .zip(&s.masks.kinds)
            .zip(&s.errors)
            .enumerate()
        {
            let confidence = model_fit.confidence(e);
            let turn = *kind == MaskKind::Unlabelled
                && e.is_finite()
                && confidence <= config.confidence_threshold;
            let share = |f: &dyn Fn(u16) -> bool| {
                gt.as_ref().map(|gt| {
                    let hits = mask.pixels.iter().filter(|&&p| f(gt.as_raw()[p as usize]));
                    100.0 * hits.count() as f64 / mask.pixels.len().max(1) as f64
                })
            };
            rows.serialize(MaskRow {
                keyframe: keyframe.id,
                mask: i,
                pixels: mask.pixels.len(),
                kind: *kind,
                error: e,
                confidence,
                turned: turn,
                gt_obstacle_pct: share(&|g| g == wall),
                gt_unknown_pct: share(&|g| g == 0),
            })
            .expect("a mask row serialises into memory");
            if turn {
                turned.push(mask);
            }
        }
        counts.turned += turned.len();
        let gt = gt.as_ref().map(|g| g.as_raw().as_slice());
        let size = (w as usize, h as usize);
        let t = turn_masks(&s.labels, size, &turned, nt, gt);
        turned_pixels += t.pixels;
        turned_on_obstacles += t.on_obstacles;
        turned_without_gt += t.without_gt;
        sl_sam_labelled += 100.0 * labels_of(&s.labels, size.0, size.1, nt).shares().0;
        let (stats, agrees) = write_keyframe(staged.path(), keyframe, &t.labels, gt, nt as f64)?;
        if outputs.preview {
            let dir = staged.path().join(files::PREVIEW);
            std::fs::create_dir_all(&dir).map_err(|e| DataError::io(&dir, e))?;
            let overlay =
                preview::overlay(&inputs.dataset.read_rgb(keyframe)?, &t.labels, nt as f64);
            write_rgb(&dir.join(format!("{}.png", keyframe.file_stem())), &overlay)?;
        }
        agreement = agreement.merge(agrees);
        per_keyframe.push(stats);
    }
    let mean = |f: fn(&KeyframeStats) -> f64| per_keyframe.iter().map(f).sum::<f64>() / n as f64;
    let summary = ConfidenceSummary {
        keyframes: n,
        steps: losses.len(),
        losses,
        error_model: model_fit,
        decision_boundary: boundary,
        masks: counts,
        turned_pixels,
        turned_on_gt_obstacles_pct: (has_gt && turned_pixels > turned_without_gt).then(|| {
            100.0 * turned_on_obstacles as f64 / (turned_pixels - turned_without_gt) as f64
        }),
        turned_without_gt_pixels: turned_without_gt,
        sl_sam_labelled_pct: sl_sam_labelled / n as f64,
        labelled_pct: mean(|k| k.labelled_pct),
        traversable_pct: mean(|k| k.traversable_pct),
        non_traversable_pct: mean(|k| k.non_traversable_pct),
        ground_truth: has_gt.then(|| agreement.summary()),
        config: config.clone(),
        per_keyframe,
    };
    cotnav_data::atomic::write_file_atomic(
        &staged.path().join(files::LABEL_STATS),
        serde_json::to_string_pretty(&summary)
            .expect("the confidence summary serialises")
            .as_bytes(),
    )?;
    let rows = rows.into_inner().expect("masks.csv is written into memory");
    cotnav_data::atomic::write_file_atomic(&staged.path().join(files::C_SAM_MASKS), &rows)?;
    let picture = crate::confidence::histogram::draw(
        &labelled_errors,
        &unlabelled_errors,
        &model_fit,
        config.confidence_threshold,
    );
    cotnav_data::images::write_rgb(&staged.path().join(files::C_SAM_PICTURE), &picture)?;
    let weights = staged.path().join(AUTOENCODER_FILE);
    let mut store = BurnpackStore::from_file(&weights)
        .overwrite(true)
        .auto_extension(false);
    model
        .save_into(&mut store)
        .on_file(&weights, "the autoencoder cannot be saved")?;
    staged.commit()?;
    Ok(summary)
}

/// The pixels of `mask` (indices in an image `width` wide) where `depth` (of an image zero-padded
/// to `padded_width` columns) has a return.
pub(super) fn with_depth_return(
    mask: &Mask,
    depth: &[f32],
    width: usize,
    padded_width: usize,
) -> Mask {
    Mask {
        pixels: mask
            .pixels
            .iter()
            .copied()
            .filter(|&i| {
                let (x, y) = (i as usize % width, i as usize / width);
                depth[y * padded_width + x] > 0.0
            })
            .collect(),
    }
}
