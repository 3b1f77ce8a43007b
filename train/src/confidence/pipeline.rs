//! `cotnav confidence`: trains the nested autoencoder on a dataset's SL-SAM traversable pixels
//! (paper eq. 4-6) of the training split, scores every mask by SE(S_i) (or, with `score =
//! "reconstruction"`, its mean reconstruction error), fits μ and σ on the
//! traversable masks of the held-out keyframes (in-sample masks would give a σ far narrower than
//! any unseen mask's spread) and turns
//! unlabelled masks with confidence ≤ the threshold non-traversable, writing `labels/c-sam/`
//! (staged and renamed, so a failure leaves any earlier set intact) with `stats.json`,
//! `autoencoder.bpk` (the trained weights), `masks.csv`
//! (every scored mask: kind, error, confidence, turned, and on synthetic worlds its gt shares) and
//! the Fig. 6-style `confidence.png`.

use crate::batch::Batch;
use crate::confidence::aux_loss::{aux_loss, main_loss, mask_errors, mask_means};
use crate::confidence::config::{ConfidenceConfig, ErrorDistribution, MaskScore};
use crate::confidence::mask_weights::{dense_weights, mask_cells};
use crate::confidence::score::{mask_kind, ErrorModel, MaskKind};
use crate::network::seeded;
use crate::samples::fit;
use crate::samples::Sample;
use crate::samples::{label_set_dir, load_sample};
use anyhow::{bail, Context, Result};
use burn::module::Module;
use burn::optim::GradientsParams;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_data::dataset::files;
use cotnav_data::images::{encode_cot, Gray16Image};
use cotnav_data::Dataset;
use cotnav_kernels::FusedAdamW;
use cotnav_labels::extend::{KeyframeLabels, LabelKind};
use cotnav_labels::masks::felzenszwalb::segment_keyframe;
use cotnav_labels::masks::sam::{mask_source, read_masks};
use cotnav_labels::masks::Mask;
use cotnav_labels::stats::{GtAgreement, GtSummary, KeyframeStats, LabelStats};
use cotnav_labels::{LabelParams, LabelSet, MaskSource};
use cotnav_model::autoencoder::{NestedAutoencoder, NestedAutoencoderConfig};
use cotnav_model::ModelSize;
use cotnav_synth::noise::hash;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// The trained autoencoder's weights in `labels/c-sam/` (burnpack; `cotnav export --checkpoint`
/// reads them).
pub const AUTOENCODER_FILE: &str = "autoencoder.bpk";

/// Latent stride of the autoencoder (L1 and L2 are at 1/4).
const STRIDE: usize = 4;

/// Masks of each kind, and what the extension did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct MaskCounts {
    /// Traversable-labelled masks.
    pub traversable: usize,
    /// Those of them in keyframes the autoencoder did not train on: μ and σ are fitted on these.
    pub calibration_traversable: usize,
    /// Unlabelled masks (the candidates).
    pub unlabelled: usize,
    /// Other masks (mostly non-traversable already).
    pub other: usize,
    /// Unlabelled masks turned non-traversable.
    pub turned: usize,
    /// Masks under `min_mask_share` of the image, ignored.
    pub too_small: usize,
    /// Masks with depth returns on less than `min_mask_share` of the image: not scored (the
    /// counts above are of scored masks).
    pub unscored: usize,
}

/// What `cotnav confidence` did (written as `labels/c-sam/stats.json`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ConfidenceSummary {
    /// Keyframes labelled.
    pub keyframes: usize,
    /// Training steps of the autoencoder.
    pub steps: usize,
    /// Total loss per step.
    pub losses: Vec<f32>,
    /// μ and σ of SE over the traversable masks.
    pub error_model: ErrorModel,
    /// SE at which the confidence reaches the threshold.
    pub decision_boundary: f64,
    /// Mask counts.
    pub masks: MaskCounts,
    /// Pixels turned non-traversable.
    pub turned_pixels: u64,
    /// Share of the turned pixels with ground truth (gt != 0) that are gt obstacles.
    pub turned_on_gt_obstacles_pct: Option<f64>,
    /// Turned pixels without ground truth (sky, or beyond the depth range: gt = 0).
    pub turned_without_gt_pixels: u64,
    /// Mean share of labelled pixels per keyframe, SL-SAM and C-SAM.
    pub sl_sam_labelled_pct: f64,
    /// C-SAM's labelled share.
    pub labelled_pct: f64,
    /// C-SAM's traversable share.
    pub traversable_pct: f64,
    /// C-SAM's non-traversable share.
    pub non_traversable_pct: f64,
    /// Agreement of the C-SAM labels with `gt/`.
    pub ground_truth: Option<GtSummary>,
    /// The config.
    pub config: ConfidenceConfig,
    /// Per keyframe.
    pub per_keyframe: Vec<KeyframeStats>,
}

/// One row of `labels/c-sam/masks.csv`: a scored mask, what the extension did with it and, on a
/// synthetic world, what it covers in truth.
#[derive(Debug, Clone, Serialize)]
struct MaskRow {
    keyframe: u32,
    mask: usize,
    pixels: usize,
    kind: MaskKind,
    error: f64,
    confidence: f64,
    turned: bool,
    gt_obstacle_pct: Option<f64>,
    gt_unknown_pct: Option<f64>,
}

/// One keyframe's masks (at least `min_mask_share` of the image) with their SL-SAM kinds.
struct KeyframeMasks {
    masks: Vec<Mask>,
    kinds: Vec<MaskKind>,
    too_small: usize,
}

/// The inputs of a run: the dataset, its SL-SAM labels and the masks' source and parameters.
struct Inputs {
    dataset: Dataset,
    sl_sam: std::path::PathBuf,
    params: LabelParams,
    sam: bool,
    padded: (usize, usize),
}

impl Inputs {
    fn open(root: &Path, config: &ConfidenceConfig) -> Result<Self> {
        let dataset = Dataset::open(root)?;
        let sl_sam = label_set_dir(&dataset, LabelSet::SlSam)?;
        let stats = LabelStats::read(&sl_sam.join("stats.json"))?;
        let params = stats.params;
        let sam = config.masks.or(stats.masks).unwrap_or(MaskSource::Builtin) == MaskSource::Sam;
        let (w, h) = dataset.image_size();
        let up = |v: u32| (v as usize).div_ceil(32) * 32;
        Ok(Inputs {
            dataset,
            sl_sam,
            params,
            sam,
            padded: (up(h), up(w)),
        })
    }

    fn nt(&self) -> f32 {
        self.params.non_traversable_cot as f32
    }

    /// The masks of keyframe `k` and their kinds under its SL-SAM labels.
    fn masks(&self, k: usize, labels: &[f32], config: &ConfidenceConfig) -> Result<KeyframeMasks> {
        let keyframe = &self.dataset.keyframes[k];
        let (w, h) = self.dataset.image_size();
        let (w, h) = (w as usize, h as usize);
        let set = if self.sam {
            let dir = self.dataset.root.join(files::MASKS);
            let stem = keyframe.file_stem();
            let path = mask_source(&dir, &stem).with_context(|| {
                format!(
                    "{}: no masks for keyframe {} (expected {stem}.json or {stem}/metadata.csv); run segment-anything or use masks = \"builtin\"",
                    dir.display(),
                    keyframe.id
                )
            })?;
            read_masks(&path, w, h)?
        } else {
            let rgb = self.dataset.read_rgb(keyframe)?;
            let depth = self.dataset.read_depth(keyframe)?;
            segment_keyframe(
                &rgb,
                &depth,
                &self.dataset.spec.camera,
                &self.params.felzenszwalb,
            )
        };
        let min_area = (config.min_mask_share * (w * h) as f64).ceil() as usize;
        let total = set.masks.len();
        let masks: Vec<Mask> = set
            .masks
            .into_iter()
            .filter(|m| m.area() >= min_area.max(1))
            .collect();
        let kinds = masks
            .iter()
            .map(|m| {
                let cots: Vec<f32> = m.pixels.iter().map(|&p| labels[p as usize]).collect();
                mask_kind(&cots, self.nt(), config.min_traversable_share)
            })
            .collect();
        Ok(KeyframeMasks {
            too_small: total - masks.len(),
            masks,
            kinds,
        })
    }

    /// Keyframe `k` as a sample (SL-SAM labels), zero-padded to the network's size.
    fn sample(&self, k: usize) -> Result<(Sample, Vec<f32>)> {
        let sample = load_sample(&self.dataset, &self.dataset.keyframes[k], &self.sl_sam)?;
        let labels = sample.label.clone();
        let (ph, pw) = self.padded;
        Ok((fit(&sample, ph, pw, Some((0, 0))), labels))
    }

    /// RGB-D `[B, 4, H, W]`, traversable-pixel mask `[B, 1, H, W]` and mask weights
    /// `[B, K, H/4, W/4]` of some keyframes.
    fn batch(
        &self,
        samples: &[Sample],
        masks: &[Vec<Vec<(u32, f32)>>],
        device: &Device,
    ) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
        let batch =
            Batch::from_samples(samples, self.dataset.spec.camera.max_depth_m as f32, device);
        let rgbd = Tensor::cat(vec![batch.rgb, batch.depth], 1);
        let traversable = batch
            .label
            .clone()
            .greater_elem(0.0)
            .float()
            .mul(batch.label.lower_elem(self.nt()).float());
        let weights = self.weights(masks, STRIDE, device);
        (rgbd, traversable, weights)
    }

    /// Mask weights `[B, K, H/stride, W/stride]` of some keyframes' cell lists.
    fn weights(&self, masks: &[Vec<Vec<(u32, f32)>>], stride: usize, device: &Device) -> Tensor<4> {
        let (ph, pw) = self.padded;
        let (rows, cols) = (ph / stride, pw / stride);
        let slots = masks.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let weights: Vec<f32> = masks
            .iter()
            .flat_map(|m| dense_weights(m, slots, rows * cols))
            .collect();
        Tensor::from_data(
            TensorData::new(weights, [masks.len(), slots, rows, cols]),
            device,
        )
    }

    /// The masks as cells of a grid at 1/`stride` of the padded input.
    fn cells_at(&self, masks: &[Mask], stride: usize) -> Vec<Vec<(u32, f32)>> {
        let (w, _) = self.dataset.image_size();
        masks
            .iter()
            .map(|m| mask_cells(m, w as usize, stride, self.padded.1 / stride))
            .collect()
    }

    fn cells(&self, masks: &[Mask]) -> Vec<Vec<(u32, f32)>> {
        self.cells_at(masks, STRIDE)
    }
}

/// Runs the confidence extension on the dataset at `root`; `on_step(step, total, loss)` reports
/// training progress.
pub fn run(
    root: &Path,
    config: &ConfidenceConfig,
    on_step: &dyn Fn(usize, usize, f32),
) -> Result<ConfidenceSummary> {
    let inputs = Inputs::open(root, config)?;
    let n = inputs.dataset.keyframes.len();
    if n == 0 {
        bail!("{}: no keyframes", root.display());
    }
    // Traversable masks of every keyframe, as latent cells (what training needs of them).
    let traversable: Vec<Vec<Vec<(u32, f32)>>> = (0..n)
        .into_par_iter()
        .map(|k| {
            let (_, labels) = inputs.sample(k)?;
            let masks = inputs.masks(k, &labels, config)?;
            let kept: Vec<Mask> = masks
                .masks
                .into_iter()
                .zip(&masks.kinds)
                .filter(|(_, kind)| **kind == MaskKind::Traversable)
                .map(|(m, _)| m)
                .collect();
            Ok(inputs.cells(&kept))
        })
        .collect::<Result<_>>()?;
    if traversable.iter().all(Vec::is_empty) {
        bail!(
            "{}: no traversable mask in any keyframe (masks of at least {} % of the image with {} % SL-SAM path pixels): σ is undefined, nothing written",
            root.display(),
            100.0 * config.min_mask_share,
            100.0 * config.min_traversable_share
        );
    }
    let device = crate::backend::device(&config.backend, &config.device)?;
    let train_device = device.clone().autodiff();
    let (ph, pw) = inputs.padded;
    let mut model = seeded(&train_device, config.seed, || {
        let model = if config.size == ModelSize::Paper {
            NestedAutoencoderConfig::paper()
        } else {
            NestedAutoencoderConfig::tiny()
        }
        .init(&train_device);
        let zeros = Tensor::<4>::zeros([1, 4, ph, pw], &train_device);
        let _ = model.valid().forward(zeros).reconstruction.into_data();
        model
    });
    let mut optimizer = FusedAdamW::new(config.weight_decay as f32).init();
    // The autoencoder learns from the training split; μ and σ come from the traversable masks
    // of the other keyframes, which it has not fitted, as the unlabelled masks it is asked about.
    let split = crate::split::split_keyframes(n, config.seed);
    let (fitted, calibration): (Vec<usize>, Vec<usize>) = if split.train.is_empty() {
        ((0..n).collect(), (0..n).collect())
    } else {
        let rest = split
            .validation
            .iter()
            .chain(&split.test)
            .copied()
            .collect();
        (split.train.clone(), rest)
    };
    let b = config.batch_size.min(fitted.len());
    let per_epoch = fitted.len().div_ceil(b);
    let total = config.steps.unwrap_or(config.epochs * per_epoch);
    let mut losses = Vec::with_capacity(total);
    for step in 0..total {
        let mut order = fitted.clone();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(hash(
            config.seed,
            (step / per_epoch) as i64,
            0x4345,
        )));
        let picks: Vec<usize> = order
            .iter()
            .cycle()
            .skip((step % per_epoch) * b)
            .take(b)
            .copied()
            .collect();
        let samples = picks
            .par_iter()
            .map(|&k| Ok(inputs.sample(k)?.0))
            .collect::<Result<Vec<_>>>()?;
        let cells: Vec<_> = picks.iter().map(|&k| traversable[k].clone()).collect();
        let (rgbd, mask, weights) = inputs.batch(&samples, &cells, &train_device);
        let out = model.forward(rgbd.clone());
        let loss = main_loss(out.reconstruction, rgbd, mask) + aux_loss(out.l1, out.l2, weights);
        let value = loss.clone().into_scalar::<f32>();
        if !value.is_finite() {
            bail!(
                "confidence training diverged at step {}: loss {value}",
                step + 1
            );
        }
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optimizer.step(config.lr, model, grads);
        losses.push(value);
        on_step(step + 1, total, value);
    }
    score_and_write(
        &inputs,
        &model.valid(),
        config,
        &device,
        losses,
        &calibration,
    )
}

/// One keyframe after scoring: SL-SAM labels, masks, kinds and SE per mask.
struct Scored {
    labels: Vec<f32>,
    masks: KeyframeMasks,
    errors: Vec<f64>,
}

fn score_and_write(
    inputs: &Inputs,
    model: &NestedAutoencoder,
    config: &ConfidenceConfig,
    device: &Device,
    losses: Vec<f32>,
    calibration: &[usize],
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
        let errors: Vec<f32> = errors
            .into_data()
            .try_to_vec()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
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
        bail!(
            "{}: no masks of at least {} % of the image in any keyframe; nothing written",
            inputs.dataset.root.display(),
            100.0 * config.min_mask_share
        );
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
    .with_context(|| format!("{}: nothing written", inputs.dataset.root.display()))?;
    let boundary = model_fit.boundary(config.confidence_threshold);
    let target = inputs.dataset.root.join(files::LABELS).join("c-sam");
    let staged = cotnav_data::atomic::StagedDir::create(&target, true)?;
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
        let mut cot = s.labels.clone();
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
            })?;
            if !turn {
                continue;
            }
            counts.turned += 1;
            for &p in &mask.pixels {
                if cot[p as usize] == 0.0 {
                    cot[p as usize] = nt;
                    turned_pixels += 1;
                    if let Some(gt) = &gt {
                        let g = gt.as_raw()[p as usize];
                        turned_on_obstacles += u64::from(g == wall);
                        turned_without_gt += u64::from(g == 0);
                    }
                }
            }
        }
        let labels = labels_of(&cot, w as usize, h as usize, nt);
        let before = labels_of(&s.labels, w as usize, h as usize, nt);
        sl_sam_labelled += 100.0 * before.shares().0;
        if let Some(gt) = &gt {
            agreement.add(&labels, gt.as_raw(), nt as f64);
        }
        per_keyframe.push(KeyframeStats::of(keyframe.id, &labels));
        let image =
            Gray16Image::from_raw(w, h, cot.iter().map(|&c| encode_cot(c as f64)).collect())
                .expect("buffer of image size");
        cotnav_data::images::write_gray16(
            &staged.path().join(format!("{}.png", keyframe.file_stem())),
            &image,
        )?;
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
        &staged.path().join("stats.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    let rows = rows
        .into_inner()
        .map_err(|e| anyhow::anyhow!("masks.csv: {e}"))?;
    cotnav_data::atomic::write_file_atomic(&staged.path().join("masks.csv"), &rows)?;
    let picture = crate::confidence::histogram::draw(
        &labelled_errors,
        &unlabelled_errors,
        &model_fit,
        config.confidence_threshold,
    );
    cotnav_data::images::write_rgb(&staged.path().join("confidence.png"), &picture)?;
    let weights = staged.path().join(AUTOENCODER_FILE);
    let mut store = BurnpackStore::from_file(&weights)
        .overwrite(true)
        .auto_extension(false);
    model
        .save_into(&mut store)
        .map_err(|e| anyhow::anyhow!("{}: {e}", weights.display()))?;
    staged.commit()?;
    Ok(summary)
}

/// The pixels of `mask` (indices in an image `width` wide) where `depth` (of an image zero-padded
/// to `padded_width` columns) has a return.
fn with_depth_return(mask: &Mask, depth: &[f32], width: usize, padded_width: usize) -> Mask {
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

/// Kinds of a COT label image: 0 unknown, the non-traversable COT an obstacle, else a path.
fn labels_of(cot: &[f32], width: usize, height: usize, nt: f32) -> KeyframeLabels {
    let mut labels = KeyframeLabels::unknown(width, height);
    for ((kind, c), &v) in labels.kind.iter_mut().zip(labels.cot.iter_mut()).zip(cot) {
        *c = v;
        *kind = if v == 0.0 {
            LabelKind::Unknown
        } else if v >= nt {
            LabelKind::Obstacle
        } else {
            LabelKind::Path
        };
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_is_scored_on_its_pixels_with_a_depth_return() {
        // A 3 x 2 image padded to 4 columns; depth returns at (0, 0), (2, 0) and (1, 1).
        let depth = [1.0, 0.0, 2.0, 9.0, 0.0, 3.0, 0.0, 9.0];
        let mask = Mask {
            pixels: vec![0, 1, 2, 3, 4, 5],
        };
        assert_eq!(with_depth_return(&mask, &depth, 3, 4).pixels, vec![0, 2, 4]);
    }
}
