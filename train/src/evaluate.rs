//! Evaluation of a network on picked keyframes: MSE against the labels and `gt/` (split into
//! labelled and unlabelled pixels and those with a depth return), MAE per terrain, the mean-COT
//! baseline, inference time, and `cotnav eval`.

use crate::batch::{Batch, InputLight};
use crate::checkpoint::{trained_network, TrainedNetwork};
use crate::config::TrainConfig;
use crate::error::Result;
use crate::metrics::MaskedMse;
use crate::network::Network;
use crate::samples::fit;
use crate::samples::Sample;
use crate::samples::{crop_offset, crop_plane};
use crate::samples::{load_sample, mode_gt_dirs};
use crate::sources::{depth_scale, held_out_source, picks, run_modes, run_sources, RunSource};
use crate::summary::{ModeFigures, TestFigures};
use crate::terrain_error::{TerrainImage, TerrainMae, TerrainRow};
use burn::module::Module;
use cotnav_data::dataset::files;
use cotnav_data::gt::Sunlight;
use cotnav_data::gt::NO_SURFACE;
use cotnav_data::mode::Mode;
use cotnav_data::worlds::WorldSource;
use cotnav_data::Dataset;
use cotnav_model::CotNetwork;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Figures of `cotnav eval`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalSummary {
    /// Keyframes evaluated.
    pub keyframes: usize,
    /// MSE against the run's label set in that dataset, where it exists.
    pub mse_labels: Option<f64>,
    /// MSE against `gt/`, where it exists.
    pub mse_gt: Option<f64>,
    /// MSE against `gt/` on the pixels the run's label set labels, and on those it leaves
    /// unknown (where the dataset has that label set).
    pub mse_gt_labelled: Option<f64>,
    pub mse_gt_unlabelled: Option<f64>,
    /// MSE against `gt/` on the pixels with a depth return.
    pub mse_gt_with_depth: Option<f64>,
    /// MAE against `gt/` per surface class, where `gt/class/` exists.
    pub mae_per_terrain: Vec<TerrainRow>,
}

/// Re-evaluates the `best` checkpoint of the run in `run_dir` (else `latest`): on the run's own
/// recordings their test splits (and held-out recordings whole), on any other `dataset` every
/// keyframe; `overrides` change the saved config first (`data.label_set=c-sam` evaluates
/// against another label set); a run on the synthetic world whose cached copy is gone gets it
/// back from `worlds`.
pub fn evaluate_run(
    run_dir: &Path,
    dataset: Option<&Path>,
    overrides: &[String],
    worlds: &dyn WorldSource,
) -> Result<EvalSummary> {
    let TrainedNetwork { config, model, .. } = trained_network(run_dir, overrides)?;
    let sources = match dataset {
        Some(root) => vec![held_out_source(
            Dataset::open(root)?,
            config.data.label_set,
        )?],
        None => run_sources(&config, worlds)?,
    };
    // The network has a channel per mode of its recordings; another dataset must have them.
    run_modes(&sources, &config.model.modes)?;
    if config.model.modes.is_empty()
        && sources
            .iter()
            .any(|s| s.dataset.spec.mode_names().len() > 1)
    {
        return Err(crate::error::TrainError::Input(format!(
            "{}: a dataset of several modes; the run's network predicts one",
            sources[0].dataset.root.display()
        )));
    }
    let tests = picks(&sources, |s| &s.test);
    let found = evaluate_picks(&model, &sources, &tests, &config, true)?;
    let against_labels = sources
        .iter()
        .filter(|s| !s.split.test.is_empty())
        .all(|s| s.has_label_set);
    Ok(EvalSummary {
        keyframes: tests.len(),
        mse_labels: found.labels.value().filter(|_| against_labels),
        mse_gt: found.gt.value(),
        mse_gt_labelled: found.gt_labelled.value(),
        mse_gt_unlabelled: found.gt_unlabelled.value(),
        mse_gt_with_depth: found.gt_with_depth.value(),
        mae_per_terrain: found.terrain.rows(),
    })
}

/// Keyframe `k` of `source`'s `gt/` as a sample (its label is the true COT), if it has one.
pub(crate) fn ground_truth(
    source: &RunSource,
    k: usize,
    config: &TrainConfig,
) -> Result<Option<Sample>> {
    let dataset = &source.dataset;
    let keyframe = &dataset.keyframes[k];
    if !dataset.gt_path(keyframe).is_file() {
        return Ok(None);
    }
    Ok(Some(fit(
        &load_sample(dataset, keyframe, &mode_gt_dirs(dataset))?,
        config.height,
        config.width,
        None,
    )))
}

/// Keyframe `k` of `source`, centre-cropped to the input size.
pub(crate) fn centred_sample(source: &RunSource, k: usize, config: &TrainConfig) -> Result<Sample> {
    Ok(fit(
        &load_sample(
            &source.dataset,
            &source.dataset.keyframes[k],
            &source.labels,
        )?,
        config.height,
        config.width,
        None,
    ))
}

/// `sample` (keyframe `k` of `source`, centre-cropped) with the RGB of its twin rendered without
/// cast shadows (`gt/unshadowed/`), if the dataset has one: the same depth and labels, the
/// shadows' places seen lit.
pub(crate) fn unshadowed_sample(
    source: &RunSource,
    k: usize,
    config: &TrainConfig,
    sample: &Sample,
) -> Result<Option<Sample>> {
    let dataset = &source.dataset;
    let path = dataset
        .root
        .join(files::GT_UNSHADOWED)
        .join(format!("{}.png", dataset.keyframes[k].file_stem()));
    if !path.is_file() {
        return Ok(None);
    }
    let image = cotnav_data::images::read_rgb(&path, Some(dataset.image_size()))?;
    let size = (image.width() as usize, image.height() as usize);
    let target = (config.height, config.width);
    let rgb: Vec<f32> = image.as_raw().iter().map(|&v| v as f32 / 255.0).collect();
    Ok(Some(Sample {
        rgb: crop_plane(
            &rgb,
            (size.0, size.1, 3),
            target,
            crop_offset(size, target, None),
            0.0,
        ),
        ..sample.clone()
    }))
}

/// One keyframe alone, centre-cropped to the input size, as a batch on the run's device.
pub(crate) fn centred_batch(
    sources: &[RunSource],
    (i, k): (usize, usize),
    config: &TrainConfig,
) -> Result<Batch> {
    let sample = centred_sample(&sources[i], k, config)?;
    Ok(Batch::from_samples(
        &[sample],
        depth_scale(sources),
        config.model.light,
        &config.device()?,
    ))
}

/// The predicted COT (of the first mode) of one keyframe on the paper's colour scale (0.5 to 2.0), as an RGB image
/// (bytes, width, height).
pub(crate) fn prediction_image(
    model: &Network,
    sources: &[RunSource],
    pick: (usize, usize),
    config: &TrainConfig,
) -> Result<(Vec<u8>, u32, u32)> {
    let model = model.valid();
    let batch = centred_batch(sources, pick, config)?;
    let cot: Vec<f32> = model
        .cot(batch.rgb, batch.depth)
        .into_data()
        .try_to_vec::<f32>()?;
    // The first mode's channel.
    let rgb = cot[..config.width * config.height]
        .iter()
        .flat_map(|&c| cotnav_data::colormap::cot_color(c as f64, 0.5, 2.0))
        .collect();
    Ok((rgb, config.width as u32, config.height as u32))
}

/// What `evaluate_picks` measures.
#[derive(Debug, Clone, Default)]
pub(crate) struct Evaluation {
    /// Masked MSE against the labels.
    pub(crate) labels: MaskedMse,
    /// MSE against `gt/` (pixels with gt != 0).
    pub(crate) gt: MaskedMse,
    /// MSE against `gt/` on the pixels the label set labels, and on those it leaves unknown
    /// (recordings with a label set only).
    pub(crate) gt_labelled: MaskedMse,
    pub(crate) gt_unlabelled: MaskedMse,
    /// MSE against `gt/` on the pixels with a depth return: those a map can place.
    pub(crate) gt_with_depth: MaskedMse,
    /// MAE against `gt/` per surface class, where `gt/class/` exists.
    pub(crate) terrain: TerrainMae,
    /// MSE against `gt/` of the mean-COT baseline (filled by the caller).
    pub(crate) baseline: MaskedMse,
    /// With several modes, per mode: its name, the MSE of its channel against its gt and the
    /// baseline's (filled by the caller).
    pub(crate) modes: Vec<(Mode, MaskedMse, MaskedMse)>,
}

impl Evaluation {
    /// The figures as a run reports them.
    pub(crate) fn figures(&self) -> TestFigures {
        TestFigures {
            test_mse_labels: self.labels.value(),
            test_mse_gt: self.gt.value(),
            baseline_mse_gt: self.baseline.value(),
            test_mse_gt_labelled: self.gt_labelled.value(),
            test_mse_gt_unlabelled: self.gt_unlabelled.value(),
            test_mse_gt_with_depth: self.gt_with_depth.value(),
            test_mae_per_terrain: self.terrain.rows(),
            per_mode: self
                .modes
                .iter()
                .map(|(mode, gt, baseline)| ModeFigures {
                    mode: mode.clone(),
                    test_mse_gt: gt.value(),
                    baseline_mse_gt: baseline.value(),
                })
                .collect(),
        }
    }

    /// Adds another recording's figures.
    pub(crate) fn merge(&mut self, other: &Evaluation) {
        self.labels.merge(&other.labels);
        self.gt.merge(&other.gt);
        self.gt_labelled.merge(&other.gt_labelled);
        self.gt_unlabelled.merge(&other.gt_unlabelled);
        self.gt_with_depth.merge(&other.gt_with_depth);
        self.terrain.merge(&other.terrain);
        self.baseline.merge(&other.baseline);
        if self.modes.is_empty() {
            self.modes = other.modes.clone();
        } else {
            for (mine, theirs) in self.modes.iter_mut().zip(&other.modes) {
                mine.1.merge(&theirs.1);
                mine.2.merge(&theirs.2);
            }
        }
    }
}

/// A per-pixel image of keyframe `k` in the gt folder `layer` ([`files::GT_CLASS`]: surface;
/// [`files::GT_SHADOW`]: sunlight), cropped like `fit` does (padding with `fill`).
pub(crate) fn gt_layer(
    dataset: &Dataset,
    k: usize,
    config: &TrainConfig,
    layer: &str,
    fill: u8,
) -> Result<Option<Vec<u8>>> {
    let keyframe = &dataset.keyframes[k];
    let path = dataset
        .root
        .join(layer)
        .join(format!("{}.png", keyframe.file_stem()));
    if !path.is_file() {
        return Ok(None);
    }
    let image = cotnav_data::images::read_gray8(&path, Some(dataset.image_size()))?;
    let size = (image.width() as usize, image.height() as usize);
    let target = (config.height, config.width);
    Ok(Some(crop_plane(
        image.as_raw(),
        (size.0, size.1, 1),
        target,
        crop_offset(size, target, None),
        fill,
    )))
}

/// Evaluates `model` on keyframes of the run's recordings: masked MSE against their labels and,
/// with `against_gt`, MSE against `gt/` and MAE per surface class (in sun and in shadow).
pub(crate) fn evaluate_picks(
    model: &Network,
    sources: &[RunSource],
    picks: &[(usize, usize)],
    config: &TrainConfig,
    against_gt: bool,
) -> Result<Evaluation> {
    let model = model.valid();
    let device = config.device()?;
    let max_depth = depth_scale(sources);
    let mut out = Evaluation::default();
    let modes = sources
        .first()
        .map_or_else(Vec::new, |s| s.dataset.spec.mode_names());
    if modes.len() > 1 {
        out.modes = modes
            .iter()
            .map(|m| (m.clone(), MaskedMse::default(), MaskedMse::default()))
            .collect();
    }
    for chunk in picks.chunks(config.optim.batch_size.max(1)) {
        let samples = chunk
            .par_iter()
            .map(|&(i, k)| centred_sample(&sources[i], k, config))
            .collect::<Result<Vec<_>>>()?;
        let batch = Batch::from_samples(&samples, max_depth, config.model.light, &device);
        let prediction = model.cot(batch.rgb.clone(), batch.depth.clone());
        out.labels.add(prediction.clone(), batch.label.clone());
        if !against_gt {
            continue;
        }
        let twins = chunk
            .par_iter()
            .zip(&samples)
            .map(|(&(i, k), sample)| unshadowed_sample(&sources[i], k, config, sample))
            .collect::<Result<Option<Vec<_>>>>()?;
        let predicted_unshadowed: Option<Vec<f32>> = match twins {
            Some(twins) => {
                let twin = Batch::from_samples(&twins, max_depth, config.model.light, &device);
                Some(
                    model
                        .cot(twin.rgb, twin.depth)
                        .into_data()
                        .try_to_vec::<f32>()?,
                )
            }
            None => None,
        };
        let gts: Vec<Sample> = chunk
            .iter()
            .map(|&(i, k)| ground_truth(&sources[i], k, config))
            .collect::<Result<Option<Vec<_>>>>()?
            .unwrap_or_default();
        if gts.len() != chunk.len() {
            continue;
        }
        let gt = Batch::from_samples(&gts, max_depth, InputLight::Recorded, &device).label;
        if chunk.iter().all(|&(i, _)| sources[i].has_label_set) {
            let known = batch.label.clone().not_equal_elem(0.0).float();
            let labelled = gt.clone() * known.clone();
            out.gt_labelled.add(prediction.clone(), labelled);
            out.gt_unlabelled
                .add(prediction.clone(), gt.clone() * (known.neg() + 1.0));
        }
        let returns = batch.depth.clone().greater_elem(0.0).float();
        out.gt_with_depth
            .add(prediction.clone(), gt.clone() * returns);
        for (m, (_, mse, _)) in out.modes.iter_mut().enumerate() {
            mse.add(
                prediction.clone().narrow(1, m, 1),
                gt.clone().narrow(1, m, 1),
            );
        }
        out.gt.add(prediction.clone(), gt);
        let predicted: Vec<f32> = prediction.into_data().try_to_vec::<f32>()?;
        let pixels = config.height * config.width;
        let per_sample = pixels * modes.len().max(1);
        for (n, (&(i, k), gt)) in chunk.iter().zip(&gts).enumerate() {
            let dataset = &sources[i].dataset;
            if let Some(class) = gt_layer(dataset, k, config, files::GT_CLASS, NO_SURFACE)? {
                let sunlight = gt_layer(dataset, k, config, files::GT_SHADOW, Sunlight::Sky as u8)?;
                let first_mode = n * per_sample..n * per_sample + pixels;
                out.terrain.add(TerrainImage {
                    prediction: &predicted[first_mode.clone()],
                    gt: &gt.label[..pixels],
                    class: &class,
                    sunlight: sunlight.as_deref(),
                    depth: Some(&samples[n].depth),
                    prediction_unshadowed: predicted_unshadowed.as_ref().map(|p| &p[first_mode]),
                    width: config.width,
                });
            }
        }
    }
    Ok(out)
}

/// Median milliseconds of one forward pass at batch 1 (after two warm-up passes), the
/// inference figure of a run.
pub(crate) fn inference_ms(
    model: &Network,
    sources: &[RunSource],
    pick: (usize, usize),
    config: &TrainConfig,
) -> Result<f64> {
    let model = model.valid();
    let batch = centred_batch(sources, pick, config)?;
    let mut times: Vec<f64> = (0..12)
        .map(|_| {
            let start = std::time::Instant::now();
            let _ = model
                .cot(batch.rgb.clone(), batch.depth.clone())
                .into_data();
            start.elapsed().as_secs_f64() * 1e3
        })
        .skip(2)
        .collect();
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// The mean COT of the training labels of every recording per mode, the baseline's one
/// prediction for that mode's channel (`None` for a mode without a label).
pub(crate) fn training_means(sources: &[RunSource]) -> Result<Vec<Option<f64>>> {
    let modes = sources.first().map_or(1, |s| s.labels.len());
    let (mut sum, mut count) = (vec![0.0f64; modes], vec![0.0f64; modes]);
    for source in sources {
        for &k in &source.split.train {
            let s = load_sample(
                &source.dataset,
                &source.dataset.keyframes[k],
                &source.labels,
            )?;
            for (m, plane) in s.label.chunks(s.pixels()).enumerate() {
                for &l in plane.iter().filter(|&&l| l > 0.0) {
                    sum[m] += l as f64;
                    count[m] += 1.0;
                }
            }
        }
    }
    Ok(sum
        .iter()
        .zip(&count)
        .map(|(&s, &c)| (c > 0.0).then(|| s / c))
        .collect())
}

/// Squared errors against `gt/` on `source`'s test keyframes of predicting each mode's `means`
/// everywhere in its channel, pooled and per mode (nothing where a keyframe lacks gt or a mode
/// its mean).
pub(crate) fn baseline_error(
    source: &RunSource,
    means: &[Option<f64>],
    config: &TrainConfig,
) -> Result<(MaskedMse, Vec<MaskedMse>)> {
    let mut pooled = MaskedMse::default();
    let mut per_mode = vec![MaskedMse::default(); means.len()];
    for &k in &source.split.test {
        let Some(gt) = ground_truth(source, k, config)? else {
            return Ok((
                MaskedMse::default(),
                vec![MaskedMse::default(); means.len()],
            ));
        };
        for ((plane, mean), out) in gt.label.chunks(gt.pixels()).zip(means).zip(&mut per_mode) {
            let Some(mean) = mean else { continue };
            for &g in plane.iter().filter(|&&g| g > 0.0) {
                let squared = (g as f64 - mean).powi(2);
                out.add_squared_error(squared);
                pooled.add_squared_error(squared);
            }
        }
    }
    Ok((pooled, per_mode))
}
