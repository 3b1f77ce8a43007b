//! The recordings a run trains and tests on: the configured dataset folders (or the synthetic
//! world generated and labelled on first use), each with its seeded split and label set, and
//! those held out whole.

use crate::config::TrainConfig;
use crate::error::{Result, TrainError};
use crate::samples::{label_set_dir, mode_gt_dirs, mode_label_dirs};
use crate::split::{split_keyframes, Split};
use cotnav_data::atomic::Existing;
use cotnav_data::dataset::files;
use cotnav_data::mode::Mode;
use cotnav_data::worlds::{WorldLook, WorldRequest, WorldSource};
use cotnav_data::Dataset;
use cotnav_labels::stats::LabelStats;
use cotnav_labels::LabelSet;
use std::path::PathBuf;
use std::sync::Arc;

/// One recording of a run: its dataset, the labels it is trained or tested on, and the split of
/// its keyframes.
#[derive(Debug, Clone)]
pub struct RunSource {
    /// The recording.
    pub dataset: Arc<Dataset>,
    /// Folders of the run's label set, one per locomotion mode (for a held-out recording
    /// without it, `gt/` per mode).
    pub labels: Vec<PathBuf>,
    /// Whether `labels` is the run's label set (not `gt/` standing in for it).
    pub has_label_set: bool,
    /// Its keyframes' split; a held-out recording has every keyframe in `test`.
    pub split: Split,
    /// Held out whole (`data.test_datasets`).
    pub held_out: bool,
}

/// Where a run's dataset lives: `data.dataset`, else the synthetic world's cache folder.
pub fn dataset_root(config: &TrainConfig) -> PathBuf {
    match &config.data.dataset {
        Some(root) => root.clone(),
        None => config.data.cache_dir.join(format!(
            "{}-seed{}",
            config.data.synthetic_preset, config.data.synthetic_seed
        )),
    }
}

/// What a run of a config makes before its first step, on the synthetic world (no
/// `data.dataset`): the world itself on first use, and its labels where the cached ones are
/// missing or were written with other `[labels]` settings.
#[derive(Debug, Clone, PartialEq)]
pub enum Preparation {
    /// The synthetic world is generated into this folder.
    World(PathBuf),
    /// The world's labels of this set are made again with the config's `[labels]`, since
    /// those in its folder are missing or were made with other settings.
    Labels(PathBuf, LabelSet),
}

impl std::fmt::Display for Preparation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Preparation::World(root) => write!(
                f,
                "generating the synthetic world into {} and labelling it (once; later runs reuse it)",
                root.display()
            ),
            Preparation::Labels(root, set) => write!(
                f,
                "labelling {} with `{set}` again: its labels are missing or were made with other [labels] settings",
                root.display()
            ),
        }
    }
}

/// What `run_dataset` will make for `config` before training (empty where everything is
/// there, and always for a configured dataset, whose labels are used as they are).
pub fn preparation(config: &TrainConfig) -> Vec<Preparation> {
    if config.data.dataset.is_some() || !config.data.datasets.is_empty() {
        return Vec::new();
    }
    let root = dataset_root(config);
    let set = config.data.label_set;
    if !root.join(files::SPEC).is_file() {
        return vec![Preparation::World(root)];
    }
    match Dataset::open(&root) {
        Ok(dataset) if labels_to_make(config, &dataset) => vec![Preparation::Labels(root, set)],
        _ => Vec::new(),
    }
}

/// Whether a run of `config` makes its label set on `dataset`: a set cotnav labels itself
/// (not one that needs a trained model) whose labels there cannot be used as they are.
fn labels_to_make(config: &TrainConfig, dataset: &Dataset) -> bool {
    let set = config.data.label_set;
    !set.needs_model() && !labels_current(config, dataset, set)
}

/// The dataset of a run: the configured folder, or the synthetic world `worlds` writes (and
/// labelled with the configured set) into the cache on first use.
pub fn run_dataset(config: &TrainConfig, worlds: &dyn WorldSource) -> Result<Dataset> {
    if let Some(root) = &config.data.dataset {
        return Ok(Dataset::open(root)?);
    }
    let root = dataset_root(config);
    if !root.join(files::SPEC).is_file() {
        let request = WorldRequest {
            preset: config.data.synthetic_preset.clone(),
            seed: config.data.synthetic_seed,
            look: WorldLook::Procedural,
        };
        worlds
            .write_world(&request, &root, &config.data.cache_dir)
            .map_err(|source| TrainError::World {
                what: format!(
                    "data.synthetic_preset = \"{}\", data.synthetic_seed = {}",
                    request.preset, request.seed
                ),
                source,
            })?;
    }
    let dataset = Dataset::open(&root)?;
    let set = config.data.label_set;
    if set.needs_model() {
        if label_set_dir(&dataset, set).is_err() {
            return Err(TrainError::Input(format!(
                "data.label_set: `{set}` comes from `cotnav confidence {}` (a trained autoencoder); run it first",
                root.display()
            )));
        }
    } else if labels_to_make(config, &dataset) {
        cotnav_labels::Labeller::new(&dataset, config.labels.clone())?.write_set(
            set,
            cotnav_labels::MaskSource::Builtin,
            false,
            Existing::Replace,
            &|| {},
        )?;
    }
    Ok(dataset)
}

/// Whether `dataset`'s labels of `set` can be used by a run of `config`: every keyframe's
/// labels there and, on the synthetic world (no `data.dataset`), written with `config.labels`
/// (by its `stats.json`); a dataset folder's own labels are used as they are.
pub(crate) fn labels_current(config: &TrainConfig, dataset: &Dataset, set: LabelSet) -> bool {
    let Ok(dir) = label_set_dir(dataset, set) else {
        return false;
    };
    config.data.dataset.is_some()
        || LabelStats::read(&dir.join(files::LABEL_STATS))
            .is_ok_and(|stats| stats.params == config.labels)
}

/// A recording held out whole: every keyframe is a test keyframe, evaluated against the run's
/// label set or, without it, `gt/`.
pub(crate) fn held_out_source(dataset: Dataset, label_set: LabelSet) -> Result<RunSource> {
    let (labels, has_label_set) = match label_set_dir(&dataset, label_set) {
        Ok(labels) => (mode_label_dirs(&dataset, &labels), true),
        Err(_) => {
            let gt = dataset.root.join(files::GT);
            if !gt.is_dir() {
                return Err(TrainError::Input(format!(
                    "{}: neither `{label_set}` labels nor gt/ to evaluate against",
                    dataset.root.display()
                )));
            }
            (mode_gt_dirs(&dataset), false)
        }
    };
    let n = dataset.keyframes.len();
    Ok(RunSource {
        dataset: Arc::new(dataset),
        labels,
        has_label_set,
        split: Split {
            train: Vec::new(),
            validation: Vec::new(),
            test: (0..n).collect(),
        },
        held_out: true,
    })
}

/// The locomotion modes a run's network predicts: those of its recordings, which must all
/// list the same modes in the same order; empty for single-mode recordings (one channel).
/// `configured` (`model.modes`), when given, must be them.
pub(crate) fn run_modes(sources: &[RunSource], configured: &[Mode]) -> Result<Vec<Mode>> {
    let Some(first) = sources.first() else {
        return Ok(Vec::new());
    };
    let modes = first.dataset.spec.mode_names();
    for source in &sources[1..] {
        let other = source.dataset.spec.mode_names();
        if other != modes {
            return Err(TrainError::Input(format!(
                "{}: modes [{}] where {} has [{}]; expected every recording of a run to list the same [modes] names",
                source.dataset.root.display(),
                join(&other),
                first.dataset.root.display(),
                join(&modes)
            )));
        }
    }
    let modes = if modes.len() > 1 { modes } else { Vec::new() };
    if !configured.is_empty() && configured != modes.as_slice() {
        return Err(TrainError::Config(format!(
            "model.modes: [{}], but the recordings' modes are [{}]",
            join(configured),
            join(&first.dataset.spec.mode_names())
        )));
    }
    Ok(modes)
}

fn join(modes: &[Mode]) -> String {
    modes
        .iter()
        .map(|m| m.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Fewest keyframes of a recording that is split for training.
pub const MIN_KEYFRAMES: usize = 3;

/// The recordings of a run: `data.dataset` and `data.datasets` (or, without any, the synthetic
/// world), each split 80/10/10 by keyframe (the first by the run's seed, the others by seeds
/// derived from it), then `data.test_datasets` held out whole.
pub fn run_sources(config: &TrainConfig, worlds: &dyn WorldSource) -> Result<Vec<RunSource>> {
    let data = &config.data;
    let roots: Vec<&PathBuf> = data.dataset.iter().chain(&data.datasets).collect();
    let trained: Vec<Dataset> = if roots.is_empty() {
        vec![run_dataset(config, worlds)?]
    } else {
        roots
            .iter()
            .map(|r| Dataset::open(r))
            .collect::<std::result::Result<_, _>>()?
    };
    let mut sources = Vec::new();
    for (i, dataset) in trained.into_iter().enumerate() {
        let n = dataset.keyframes.len();
        if n < MIN_KEYFRAMES {
            return Err(TrainError::Input(format!(
                "{}: {n} keyframe(s); a trained recording needs at least {MIN_KEYFRAMES} (one each for the train, validation and test splits): record longer, or give it in data.test_datasets to only test on it",
                dataset.root.display()
            )));
        }
        let labels = mode_label_dirs(&dataset, &label_set_dir(&dataset, data.label_set)?);
        let seed = match i {
            0 => config.seed,
            i => cotnav_data::seed::hash(config.seed, i as i64, 0x5350),
        };
        sources.push(RunSource {
            split: split_keyframes(dataset.keyframes.len(), seed),
            dataset: Arc::new(dataset),
            labels,
            has_label_set: true,
            held_out: false,
        });
    }
    for root in &data.test_datasets {
        sources.push(held_out_source(Dataset::open(root)?, data.label_set)?);
    }
    Ok(sources)
}

/// The depth a run's network sees as 1: the first recording's camera range (the export writes
/// it into the ONNX metadata).
pub(crate) fn depth_scale(sources: &[RunSource]) -> f32 {
    sources[0].dataset.spec.camera.max_depth_m as f32
}

/// (recording, keyframe) of one part of every recording's split.
pub(crate) fn picks(sources: &[RunSource], part: fn(&Split) -> &Vec<usize>) -> Vec<(usize, usize)> {
    sources
        .iter()
        .enumerate()
        .flat_map(|(i, s)| part(&s.split).iter().map(move |&k| (i, k)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_labels::LabelParams;

    fn stats_of(dataset: &Dataset) -> LabelStats {
        let dir = dataset.root.join(files::LABELS).join(LabelSet::Sl.name());
        LabelStats::read(&dir.join(files::LABEL_STATS)).unwrap()
    }

    #[test]
    fn the_synthetic_worlds_labels_are_remade_when_the_label_parameters_change() {
        let dir = tempfile::tempdir().unwrap();
        let mut config = TrainConfig::parse("", "test", &[]).unwrap();
        config.data.cache_dir = dir.path().to_path_buf();
        config.data.synthetic_preset = "tiny".into();
        config.data.label_set = LabelSet::Sl;
        let root = dataset_root(&config);
        assert_eq!(preparation(&config), [Preparation::World(root.clone())]);
        let dataset = run_dataset(&config, &cotnav_synth::SynthWorlds).unwrap();
        assert_eq!(preparation(&config), []);
        let paper = stats_of(&dataset);
        assert_eq!(paper.params, LabelParams::default());
        let far = 3.0 * dataset.spec.camera.max_depth_m;
        let far_config = TrainConfig::parse("", "test", &[format!("labels.far_field_m={far}")])
            .map(|c| TrainConfig {
                data: config.data.clone(),
                ..c
            })
            .unwrap();
        assert_eq!(
            preparation(&far_config),
            [Preparation::Labels(root, LabelSet::Sl)]
        );
        let dataset = run_dataset(&far_config, &cotnav_synth::SynthWorlds).unwrap();
        assert_eq!(preparation(&far_config), []);
        let wide = stats_of(&dataset);
        assert_eq!(wide.params.far_field_m, Some(far));
        assert!(
            wide.labelled_pct > paper.labelled_pct,
            "{} vs {}",
            wide.labelled_pct,
            paper.labelled_pct
        );
        // The same folder given as a dataset of the user's: its labels are used as they are.
        let mut own = config.clone();
        own.data.dataset = Some(dataset.root.clone());
        assert_eq!(preparation(&own), []);
        let dataset = run_dataset(&own, &cotnav_synth::SynthWorlds).unwrap();
        assert_eq!(stats_of(&dataset).params.far_field_m, Some(far));
    }
}
