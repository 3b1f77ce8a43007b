//! The training data pipeline (docs/architecture.md §Training, paper §IV-B): the keyframes of a dataset
//! as a burn [`Dataset`] of samples (RGB, depth, label, decoded once per use), and a loader whose
//! worker thread prepares (decodes, crops, augments) the batches of the coming steps while the
//! current step trains. A batch depends only on the seed and its step number, so the batches,
//! in order, are those of a single-threaded run and a resumed run continues with the next one.

use crate::augment::augment_batch;
use crate::augment::shadow::shadowed_copy;
use crate::config::TrainConfig;
use crate::samples::load_sample;
use crate::samples::Sample;
use burn::data::dataset::Dataset as BurnDataset;
use cotnav_data::error::DataError;
use cotnav_data::seed::hash;
use cotnav_data::Dataset;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

/// Batches prepared ahead of the step that trains on them.
const PREFETCH: usize = 2;

/// One recording's keyframes with one label set.
#[derive(Debug, Clone)]
pub struct SampleSource {
    /// The dataset.
    pub dataset: Arc<Dataset>,
    /// Folders of the label set, one per locomotion mode.
    pub labels: Vec<PathBuf>,
}

/// The keyframes of a run's recordings as samples, recording after recording, each in keyframe
/// order; a sample is named by (recording, keyframe index).
#[derive(Debug, Clone)]
pub struct KeyframeSamples {
    /// The recordings.
    pub sources: Vec<SampleSource>,
}

impl KeyframeSamples {
    /// The sample of keyframe `k` of recording `source`.
    pub fn sample(&self, (source, k): (usize, usize)) -> Result<Sample, DataError> {
        let s = &self.sources[source];
        load_sample(&s.dataset, &s.dataset.keyframes[k], &s.labels)
    }

    /// Image size of recording `source`.
    pub fn image_size(&self, source: usize) -> (u32, u32) {
        self.sources[source].dataset.image_size()
    }
}

impl BurnDataset<Sample, DataError> for KeyframeSamples {
    fn get(&self, mut index: usize) -> Result<Sample, DataError> {
        for (i, s) in self.sources.iter().enumerate() {
            let n = s.dataset.keyframes.len();
            if index < n {
                return self.sample((i, index));
            }
            index -= n;
        }
        Err(DataError::format(
            self.sources
                .first()
                .map_or_else(PathBuf::new, |s| s.dataset.root.clone()),
            "keyframe index",
            format!(
                "{index} past the last keyframe; expected fewer than {}",
                self.len()
            ),
        ))
    }

    fn len(&self) -> usize {
        self.sources.iter().map(|s| s.dataset.keyframes.len()).sum()
    }
}

/// Which samples each training step takes, and how they are cropped and augmented.
#[derive(Debug, Clone)]
pub struct BatchPlan {
    /// The samples.
    pub samples: KeyframeSamples,
    /// (recording, keyframe index) of the training split.
    pub train: Vec<(usize, usize)>,
    /// Samples per batch.
    pub batch_size: usize,
    /// The run's config (seed, input size, augmentations).
    pub config: TrainConfig,
}

impl BatchPlan {
    /// Steps in one pass over the training split.
    pub fn steps_per_epoch(&self) -> usize {
        self.train.len().div_ceil(self.batch_size)
    }

    /// The batch of `step`: the epoch's shuffle (seeded by the epoch), a random crop to the
    /// input size and the augmentations (seeded by the step).
    pub fn batch(&self, step: usize) -> Result<Vec<Sample>, DataError> {
        let (b, config) = (self.batch_size, &self.config);
        let per_epoch = self.steps_per_epoch();
        let mut order = self.train.clone();
        let epoch = step / per_epoch;
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(hash(
            config.seed,
            epoch as i64,
            0x5348,
        )));
        let start = (step % per_epoch) * b;
        let picks: Vec<(usize, usize)> =
            order.iter().cycle().skip(start).take(b).copied().collect();
        let mut rng = ChaCha8Rng::seed_from_u64(hash(config.seed, step as i64, 0x4155));
        let offsets: Vec<(usize, usize)> = picks
            .iter()
            .map(|&(source, _)| {
                let (w, h) = self.samples.image_size(source);
                (
                    rng.random_range(0..=(w as usize).saturating_sub(config.width)),
                    rng.random_range(0..=(h as usize).saturating_sub(config.height)),
                )
            })
            .collect();
        let mut samples = picks
            .par_iter()
            .zip(offsets)
            .map(|(&pick, offset)| {
                Ok(crate::samples::fit(
                    &self.samples.sample(pick)?,
                    config.height,
                    config.width,
                    Some(offset),
                ))
            })
            .collect::<Result<Vec<_>, DataError>>()?;
        augment_batch(
            &mut samples,
            &config.augment,
            config.labels.non_traversable_cot as f32,
            &mut rng,
        );
        if config.augment.shadow.consistency > 0.0 {
            let copies: Vec<Sample> = samples
                .iter()
                .map(|s| shadowed_copy(s, &config.augment.shadow, &mut rng))
                .collect();
            samples.extend(copies);
        }
        Ok(samples)
    }
}

/// The batches of steps `first..end` of a plan, prepared by a worker thread.
pub struct BatchLoader {
    batches: Receiver<Result<Vec<Sample>, DataError>>,
}

impl BatchLoader {
    /// Starts the worker; it stops when the loader is dropped.
    pub fn new(plan: BatchPlan, first: usize, end: usize) -> Self {
        let (sender, batches) = sync_channel(PREFETCH);
        std::thread::spawn(move || {
            for step in first..end {
                if sender.send(plan.batch(step)).is_err() {
                    break;
                }
            }
        });
        BatchLoader { batches }
    }

    /// The next batch, or the error that stopped the worker.
    pub fn next_batch(&self) -> crate::Result<Vec<Sample>> {
        match self.batches.recv() {
            Ok(batch) => Ok(batch?),
            Err(_) => Err(crate::TrainError::LoaderStopped),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(dir: &std::path::Path) -> BatchPlan {
        let mut config = TrainConfig::parse("", "test", &[]).unwrap();
        config.data.cache_dir = dir.to_path_buf();
        config.data.synthetic_preset = "tiny".into();
        config.data.label_set = cotnav_labels::LabelSet::Sl;
        config.height = 32;
        config.width = 64;
        let dataset = crate::sources::run_dataset(&config, &cotnav_synth::SynthWorlds).unwrap();
        let labels = crate::samples::label_set_dir(&dataset, cotnav_labels::LabelSet::Sl).unwrap();
        let train = crate::split::split_keyframes(dataset.keyframes.len(), 1)
            .train
            .into_iter()
            .map(|k| (0, k))
            .collect();
        BatchPlan {
            samples: KeyframeSamples {
                sources: vec![SampleSource {
                    dataset: Arc::new(dataset),
                    labels: vec![labels],
                }],
            },
            train,
            batch_size: 3,
            config,
        }
    }

    #[test]
    fn the_worker_yields_the_batches_of_the_plan_in_step_order() {
        let dir = tempfile::tempdir().unwrap();
        let plan = plan(dir.path());
        assert_eq!(plan.samples.len(), 30);
        assert_eq!(plan.steps_per_epoch(), 8);
        let loader = BatchLoader::new(plan.clone(), 5, 9);
        for step in 5..9 {
            let batch = loader.next_batch().unwrap();
            let direct = plan.batch(step).unwrap();
            assert_eq!(batch.len(), 3);
            assert_eq!((batch[0].width, batch[0].height), (64, 32));
            for (a, b) in batch.iter().zip(&direct) {
                assert!(a.rgb == b.rgb && a.depth == b.depth && a.label == b.label);
            }
        }
        let err = loader.next_batch().unwrap_err().to_string();
        assert!(err.contains("no batch left"), "{err}");
        assert!(plan.batch(0).unwrap()[0].rgb != plan.batch(1).unwrap()[0].rgb);
    }

    #[test]
    fn with_the_shadow_consistency_a_batch_ends_with_a_darkened_copy_of_each_sample() {
        let dir = tempfile::tempdir().unwrap();
        let mut plan = plan(dir.path());
        let plain = plan.batch(4).unwrap();
        plan.config.augment.shadow.consistency = 1.0;
        let batch = plan.batch(4).unwrap();
        assert_eq!(batch.len(), 6);
        // The originals are the batch without the consistency, draw for draw.
        assert_eq!(&batch[..3], &plain[..]);
        for (original, copy) in batch[..3].iter().zip(&batch[3..]) {
            assert_eq!(
                (&copy.depth, &copy.label),
                (&original.depth, &original.label)
            );
            assert!(copy.rgb.iter().zip(&original.rgb).all(|(c, o)| c <= o));
            let darker = copy
                .rgb
                .iter()
                .zip(&original.rgb)
                .filter(|(c, o)| c < o)
                .count();
            assert!(darker > 0, "every copy has a shadow");
        }
    }

    #[test]
    fn a_corrupt_image_stops_the_loader_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let plan = plan(dir.path());
        let dataset = &plan.samples.sources[0].dataset;
        let keyframe = &dataset.keyframes[plan.train[0].1];
        let rgb = dataset.root.join(&keyframe.rgb);
        std::fs::write(&rgb, b"not a png").unwrap();
        let loader = BatchLoader::new(plan.clone(), 0, plan.steps_per_epoch());
        let err = (0..plan.steps_per_epoch())
            .find_map(|_| loader.next_batch().err())
            .expect("the corrupt image is in one batch of the epoch")
            .to_string();
        assert!(err.contains(&rgb.display().to_string()), "{err}");
    }
}
