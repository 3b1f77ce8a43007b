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

use crate::batch::{Batch, InputLight};
use crate::confidence::aux_loss::{aux_loss, main_loss};
use crate::confidence::config::ConfidenceConfig;
use crate::confidence::mask_weights::{dense_weights, mask_cells};
use crate::confidence::score::{mask_kind, ErrorModel, MaskKind};
use crate::error::{Result, TrainError};
use crate::network::seeded;
use crate::samples::fit;
use crate::samples::Sample;
use crate::samples::{label_set_dir, load_sample};
use crate::training_loop::{run_steps, Objective};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_data::atomic::Existing;
use cotnav_data::dataset::files;
use cotnav_data::seed::hash;
use cotnav_data::Dataset;
use cotnav_kernels::FusedAdamW;
use cotnav_labels::masks::felzenszwalb::segment_keyframe;
use cotnav_labels::masks::sam::{mask_source, read_masks};
use cotnav_labels::masks::Mask;
use cotnav_labels::stats::{GtSummary, KeyframeStats, LabelStats};
use cotnav_labels::{LabelParams, LabelSet, MaskSource};
use cotnav_model::autoencoder::{NestedAutoencoder, NestedAutoencoderConfig};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use turn::score_and_write;

mod turn;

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
pub(super) struct MaskRow {
    pub(super) keyframe: u32,
    pub(super) mask: usize,
    pub(super) pixels: usize,
    pub(super) kind: MaskKind,
    pub(super) error: f64,
    pub(super) confidence: f64,
    pub(super) turned: bool,
    pub(super) gt_obstacle_pct: Option<f64>,
    pub(super) gt_unknown_pct: Option<f64>,
}

/// One keyframe's masks (at least `min_mask_share` of the image) with their SL-SAM kinds.
pub(super) struct KeyframeMasks {
    pub(super) masks: Vec<Mask>,
    pub(super) kinds: Vec<MaskKind>,
    pub(super) too_small: usize,
}

/// The inputs of a run: the dataset, its SL-SAM labels and the masks' source and parameters.
pub(super) struct Inputs {
    pub(super) dataset: Dataset,
    pub(super) sl_sam: std::path::PathBuf,
    pub(super) params: LabelParams,
    pub(super) sam: bool,
    pub(super) padded: (usize, usize),
}

impl Inputs {
    pub(super) fn open(root: &Path, config: &ConfidenceConfig) -> Result<Self> {
        let dataset = Dataset::open(root)?;
        let sl_sam = label_set_dir(&dataset, LabelSet::SlSam)?;
        let stats = LabelStats::read(&sl_sam.join(files::LABEL_STATS))?;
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

    pub(super) fn nt(&self) -> f32 {
        self.params.non_traversable_cot as f32
    }

    /// The masks of keyframe `k` and their kinds under its SL-SAM labels.
    pub(super) fn masks(
        &self,
        k: usize,
        labels: &[f32],
        config: &ConfidenceConfig,
    ) -> Result<KeyframeMasks> {
        let keyframe = &self.dataset.keyframes[k];
        let (w, h) = self.dataset.image_size();
        let (w, h) = (w as usize, h as usize);
        let set = if self.sam {
            let dir = self.dataset.root.join(files::MASKS);
            let stem = keyframe.file_stem();
            let path = mask_source(&dir, &stem).ok_or_else(|| {
                TrainError::Input(format!(
                    "{}: no masks for keyframe {} (expected {stem}.json or {stem}/metadata.csv); run segment-anything or use masks = \"builtin\"",
                    dir.display(),
                    keyframe.id
                ))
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
    pub(super) fn sample(&self, k: usize) -> Result<(Sample, Vec<f32>)> {
        let sample = load_sample(
            &self.dataset,
            &self.dataset.keyframes[k],
            std::slice::from_ref(&self.sl_sam),
        )?;
        let labels = sample.label.clone();
        let (ph, pw) = self.padded;
        Ok((fit(&sample, ph, pw, Some((0, 0))), labels))
    }

    /// RGB-D `[B, 4, H, W]`, traversable-pixel mask `[B, 1, H, W]` and mask weights
    /// `[B, K, H/4, W/4]` of some keyframes.
    pub(super) fn batch(
        &self,
        samples: &[Sample],
        masks: &[Vec<Vec<(u32, f32)>>],
        device: &Device,
    ) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
        let batch = Batch::from_samples(
            samples,
            self.dataset.spec.camera.max_depth_m as f32,
            InputLight::Recorded,
            device,
        );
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
    pub(super) fn weights(
        &self,
        masks: &[Vec<Vec<(u32, f32)>>],
        stride: usize,
        device: &Device,
    ) -> Tensor<4> {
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
    pub(super) fn cells_at(&self, masks: &[Mask], stride: usize) -> Vec<Vec<(u32, f32)>> {
        let (w, _) = self.dataset.image_size();
        masks
            .iter()
            .map(|m| mask_cells(m, w as usize, stride, self.padded.1 / stride))
            .collect()
    }

    pub(super) fn cells(&self, masks: &[Mask]) -> Vec<Vec<(u32, f32)>> {
        self.cells_at(masks, STRIDE)
    }
}

/// The nested autoencoder's training (paper eq. 4-5): batches of the training split's RGB-D in
/// an order shuffled per epoch by the seed, the reconstruction loss over the traversable masks'
/// pixels plus the auxiliary loss of their latent cells, a constant learning rate.
struct AutoencoderObjective<'a> {
    inputs: &'a Inputs,
    traversable: &'a [Vec<Vec<(u32, f32)>>],
    fitted: Vec<usize>,
    batch_size: usize,
    per_epoch: usize,
    config: &'a ConfidenceConfig,
    device: Device,
}

impl Objective for AutoencoderObjective<'_> {
    type Model = NestedAutoencoder;
    type Batch = (Tensor<4>, Tensor<4>, Tensor<4>);

    fn batch(&mut self, step: usize) -> Result<Self::Batch> {
        let mut order = self.fitted.clone();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(hash(
            self.config.seed,
            (step / self.per_epoch) as i64,
            0x4345,
        )));
        let picks: Vec<usize> = order
            .iter()
            .cycle()
            .skip((step % self.per_epoch) * self.batch_size)
            .take(self.batch_size)
            .copied()
            .collect();
        let samples = picks
            .par_iter()
            .map(|&k| Ok(self.inputs.sample(k)?.0))
            .collect::<Result<Vec<_>>>()?;
        let cells: Vec<_> = picks.iter().map(|&k| self.traversable[k].clone()).collect();
        Ok(self.inputs.batch(&samples, &cells, &self.device))
    }

    fn loss(&self, model: &NestedAutoencoder, (rgbd, mask, weights): &Self::Batch) -> Tensor<1> {
        let out = model.forward(rgbd.clone());
        main_loss(out.reconstruction, rgbd.clone(), mask.clone())
            + aux_loss(out.l1, out.l2, weights.clone())
    }

    fn lr(&self, _step: usize) -> f64 {
        self.config.lr
    }
}

/// Where the C-SAM labels of the dataset at `root` go.
pub fn c_sam_dir(root: &Path) -> std::path::PathBuf {
    root.join(files::LABELS).join(LabelSet::CSam.name())
}

/// Below this share of gt obstacles among the pixels C-SAM turned non-traversable, the turned
/// pixels are mostly terrain and `cotnav confidence` warns.
pub const TURNED_OBSTACLE_WARNING_PCT: f64 = 50.0;

/// The warning for C-SAM settings that turn mostly terrain non-traversable, judged on the
/// ground truth of a synthetic world (`turned_on_gt_obstacles_pct`); `None` when most turned
/// pixels are gt obstacles or there is no ground truth to judge by.
pub fn turned_terrain_warning(summary: &ConfidenceSummary) -> Option<String> {
    let pct = summary.turned_on_gt_obstacles_pct?;
    (pct < TURNED_OBSTACLE_WARNING_PCT).then(|| {
        format!(
            "only {pct:.1} % of the {} pixels C-SAM turned non-traversable are gt obstacles: these settings mark terrain as obstacles; compare settings with `cotnav ablate` (e.g. score, error_model, confidence_threshold) before training on c-sam",
            summary.turned_pixels - summary.turned_without_gt_pixels
        )
    })
}

/// What `labels/c-sam/` is written as: whether an existing one may be replaced, and whether the
/// label previews (`preview/`, as `cotnav label --preview` writes them) go with it.
#[derive(Debug, Clone, Copy)]
pub struct Outputs {
    /// An existing `labels/c-sam/` is replaced only under [`Existing::Replace`].
    pub existing: Existing,
    /// Write a preview overlay per keyframe.
    pub preview: bool,
}

/// Runs the confidence extension on the dataset at `root`, writing `labels/c-sam/` as `outputs`
/// says (an existing one is checked before training); `on_step(step, total, loss)` reports
/// training progress.
pub fn run(
    root: &Path,
    config: &ConfidenceConfig,
    outputs: Outputs,
    on_step: &dyn Fn(usize, usize, f32),
) -> Result<ConfidenceSummary> {
    let inputs = Inputs::open(root, config)?;
    cotnav_data::atomic::check_output_folder(&c_sam_dir(root), outputs.existing)?;
    let n = inputs.dataset.keyframes.len();
    if n == 0 {
        return Err(TrainError::Input(format!(
            "{}: no keyframes",
            root.display()
        )));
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
        return Err(TrainError::Input(format!(
            "{}: no traversable mask in any keyframe (masks of at least {} % of the image with {} % SL-SAM path pixels): σ is undefined, nothing written",
            root.display(),
            100.0 * config.min_mask_share,
            100.0 * config.min_traversable_share
        )));
    }
    let device = crate::backend::device(config.backend, config.device)?;
    let train_device = device.clone().autodiff();
    let (ph, pw) = inputs.padded;
    let model = seeded(&train_device, config.seed, || {
        let model = NestedAutoencoderConfig::of_size(config.size).init(&train_device);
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
    let mut objective = AutoencoderObjective {
        inputs: &inputs,
        traversable: &traversable,
        fitted,
        batch_size: b,
        per_epoch,
        config,
        device: train_device.clone(),
    };
    let model = run_steps(
        &mut objective,
        model,
        &mut optimizer,
        0..total,
        &mut |done, _, _, loss| {
            losses.push(loss);
            on_step(done, total, loss);
            Ok(())
        },
    )?;
    score_and_write(
        &inputs,
        &model.valid(),
        config,
        &device,
        losses,
        &calibration,
        outputs,
    )
}

#[cfg(test)]
mod tests {
    use super::turn::with_depth_return;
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
