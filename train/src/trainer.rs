//! The training loop (DESIGN.md §Training): seeded 80/10/10 split, per-epoch shuffles and
//! per-step augmentation RNGs derived from the seed (so a resumed run takes exactly the batches
//! of an uninterrupted one), AdamW on the masked MAE, validation MSE per epoch, atomic
//! checkpoints of model, optimizer and step, and test metrics against labels and `gt/`.

use crate::augment::Sample;
use crate::batch::Batch;
use crate::config::TrainConfig;
use crate::event_log::EventLog;
use crate::loader::{BatchLoader, BatchPlan, KeyframeSamples, SampleSource};
use crate::metrics::MaskedMse;
use crate::network::Network;
use crate::samples::{label_set_dir, load_sample};
use crate::split::{split_keyframes, Split};
use crate::step::train_step;
use crate::terrain_error::{TerrainMae, TerrainRow};
use anyhow::{bail, Context, Result};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;
use cotnav_data::Dataset;
use cotnav_kernels::FusedAdamW;
use cotnav_labels::LabelSet;
use cotnav_model::CotNetwork;
use cotnav_synth::render::Sunlight;
use cotnav_synth::surface::NO_SURFACE;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Progress of a run, saved with each checkpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Steps done.
    pub step: usize,
    /// Best validation MSE so far.
    pub best_validation_mse: Option<f64>,
}

/// Figures of a finished run (its `metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Steps done.
    pub steps: usize,
    /// Wall time of this invocation's training loop, validation and checkpoints included (s).
    pub train_seconds: f64,
    /// Step of the checkpoint the test figures are of: the best by validation MSE (the last
    /// step when there was no validation split).
    pub evaluated_step: usize,
    /// Loss of each step.
    pub losses: Vec<f32>,
    /// Test-split MSE against the labels.
    pub test_mse_labels: Option<f64>,
    /// Test-split MSE against `gt/` (all pixels with gt != 0).
    pub test_mse_gt: Option<f64>,
    /// MSE against `gt/` of predicting the training labels' mean COT everywhere.
    pub baseline_mse_gt: Option<f64>,
    /// Test-split MSE against `gt/` on the pixels the label set labels: how well the labels
    /// were learnt.
    #[serde(default)]
    pub test_mse_gt_labelled: Option<f64>,
    /// Test-split MSE against `gt/` on the pixels the label set leaves unknown: how well the
    /// network extrapolates past its labels (no loss ever reaches them).
    #[serde(default)]
    pub test_mse_gt_unlabelled: Option<f64>,
    /// Test-split MSE against `gt/` on the pixels with a depth return, the only ones a BEV map
    /// can place (the far field beyond the camera's range has none).
    #[serde(default)]
    pub test_mse_gt_with_depth: Option<f64>,
    /// Test-split MAE against `gt/` per surface class, where the dataset has `gt/class/`.
    pub test_mae_per_terrain: Vec<TerrainRow>,
    /// Median ms of one forward pass at batch 1 on the run's backend.
    pub inference_ms_per_frame: Option<f64>,
    /// The test figures of each recording (with one recording, the figures above again).
    pub per_dataset: Vec<DatasetFigures>,
}

/// Test figures of one recording of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetFigures {
    /// The recording's folder.
    pub dataset: PathBuf,
    /// Held out whole (`data.test_datasets`) rather than split by keyframe.
    pub held_out: bool,
    /// Test keyframes.
    pub test_keyframes: usize,
    /// MSE against the labels.
    pub test_mse_labels: Option<f64>,
    /// MSE against `gt/`.
    pub test_mse_gt: Option<f64>,
    /// MSE against `gt/` of predicting the training labels' mean COT.
    pub baseline_mse_gt: Option<f64>,
    /// MAE against `gt/` per surface class.
    pub test_mae_per_terrain: Vec<TerrainRow>,
}

/// One recording of a run: its dataset, the labels it is trained or tested on, and the split of
/// its keyframes.
#[derive(Debug, Clone)]
pub struct RunSource {
    /// The recording.
    pub dataset: Arc<Dataset>,
    /// Folder of the run's label set (for a held-out recording without it, `gt/`).
    pub labels: PathBuf,
    /// Whether `labels` is the run's label set (not `gt/` standing in for it).
    pub has_label_set: bool,
    /// Its keyframes' split; a held-out recording has every keyframe in `test`.
    pub split: Split,
    /// Held out whole (`data.test_datasets`).
    pub held_out: bool,
}

/// The crop offset of `fit`: `offset`, or centred.
fn crop_offset(
    (w, h): (usize, usize),
    (height, width): (usize, usize),
    offset: Option<(usize, usize)>,
) -> (usize, usize) {
    offset.unwrap_or((w.saturating_sub(width) / 2, h.saturating_sub(height) / 2))
}

/// Crops `plane` (`w` x `h`, `channels` values per pixel) at `(dx, dy)` to `height` x `width`,
/// filling with `fill` where it is smaller.
fn crop_plane<T: Copy>(
    plane: &[T],
    (w, h, channels): (usize, usize, usize),
    (height, width): (usize, usize),
    (dx, dy): (usize, usize),
    fill: T,
) -> Vec<T> {
    let mut out = vec![fill; width * height * channels];
    let (rows, cols) = (height.min(h - dy), width.min(w - dx));
    for y in 0..rows {
        let src = ((y + dy) * w + dx) * channels;
        let dst = y * width * channels;
        out[dst..dst + cols * channels].copy_from_slice(&plane[src..src + cols * channels]);
    }
    out
}

/// Crops (at `offset`, or centred) or zero-pads a sample to `height` x `width`.
pub fn fit(s: &Sample, height: usize, width: usize, offset: Option<(usize, usize)>) -> Sample {
    let at = crop_offset((s.width, s.height), (height, width), offset);
    let crop = |plane: &[f32], channels| {
        crop_plane(
            plane,
            (s.width, s.height, channels),
            (height, width),
            at,
            0.0,
        )
    };
    Sample {
        width,
        height,
        rgb: crop(&s.rgb, 3),
        depth: crop(&s.depth, 1),
        label: crop(&s.label, 1),
    }
}

/// A run folder `output_dir/name` with its checkpoint files.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// The model and optimizer files of checkpoint `tag` at `step`.
    fn checkpoint_files(&self, tag: &str, step: usize) -> (PathBuf, PathBuf) {
        (
            self.file(&format!("{tag}-{step:08}.model.bpk")),
            self.file(&format!("{tag}-{step:08}.optim.bpk")),
        )
    }

    /// Writes checkpoint `tag`: model and optimizer files named by the step, then
    /// `{tag}.state.json`, renamed into place last, which commits them; older files of the tag
    /// are removed after. A run killed at any point leaves a complete checkpoint.
    fn write_checkpoint(
        &self,
        tag: &str,
        model: &Network,
        optimizer: &ModuleOptimizer,
        state: &TrainState,
    ) -> Result<()> {
        let (model_path, optim_path) = self.checkpoint_files(tag, state.step);
        let tmp = self.file(&format!(".{tag}.model.bpk.tmp"));
        let mut store = BurnpackStore::from_file(&tmp)
            .overwrite(true)
            .auto_extension(false);
        // `valid` first merges batch norms' pending running-statistics updates.
        model
            .valid()
            .save_into(&mut store)
            .map_err(|e| anyhow::anyhow!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &model_path)?;
        let tmp = self.file(&format!(".{tag}.optim.bpk.tmp"));
        optimizer
            .save(&tmp)
            .map_err(|e| anyhow::anyhow!("{}: {e:?}", tmp.display()))?;
        std::fs::rename(&tmp, &optim_path)?;
        cotnav_data::atomic::write_file_atomic(
            &self.file(&format!("{tag}.state.json")),
            serde_json::to_string_pretty(state)?.as_bytes(),
        )?;
        let keep = [model_path, optim_path];
        let prefix = format!("{tag}-");
        for entry in std::fs::read_dir(&self.root)? {
            let path = entry?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.starts_with(&prefix) && name.ends_with(".bpk") && !keep.contains(&path) {
                std::fs::remove_file(&path)?;
            }
        }
        Ok(())
    }

    /// The model file of checkpoint `tag`, if one was written.
    pub fn model_file(&self, tag: &str) -> Result<Option<PathBuf>> {
        let state_path = self.file(&format!("{tag}.state.json"));
        if !state_path.is_file() {
            return Ok(None);
        }
        let state: TrainState = serde_json::from_slice(&std::fs::read(&state_path)?)
            .with_context(|| format!("{}", state_path.display()))?;
        Ok(Some(self.checkpoint_files(tag, state.step).0))
    }

    /// The tensors of checkpoint `tag`'s model by name, as stored (parameter ids in the file
    /// are random, so runs compare by name).
    pub fn weights(&self, tag: &str) -> Result<Vec<(String, Vec<u8>)>> {
        use burn::store::ModuleStore;
        let path = self
            .model_file(tag)?
            .with_context(|| format!("{}: no `{tag}` checkpoint", self.root.display()))?;
        let mut store = BurnpackStore::from_file(&path).auto_extension(false);
        let tensors = store
            .get_all_tensors()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        tensors
            .iter()
            .map(|(k, t)| {
                let bytes = t
                    .to_bytes()
                    .map_err(|e| anyhow::anyhow!("{}: {k}: {e:?}", path.display()))?;
                Ok((k.clone(), bytes.to_vec()))
            })
            .collect()
    }

    fn read_checkpoint(
        &self,
        tag: &str,
        model: Network,
        optimizer: ModuleOptimizer,
    ) -> Result<Option<(Network, ModuleOptimizer, TrainState)>> {
        let state_path = self.file(&format!("{tag}.state.json"));
        if !state_path.is_file() {
            return Ok(None);
        }
        let state: TrainState = serde_json::from_slice(&std::fs::read(&state_path)?)
            .with_context(|| format!("{}", state_path.display()))?;
        let (path, optim_path) = self.checkpoint_files(tag, state.step);
        let model = load_weights(model, &path)?;
        let optimizer = optimizer
            .load(&optim_path)
            .map_err(|e| anyhow::anyhow!("{}: {e:?}", optim_path.display()))?;
        Ok(Some((model, optimizer, state)))
    }
}

/// Serialises seeding and drawing: burn's random source is global, and parameters are
/// initialised lazily, so two runs initialising at once would draw each other's numbers.
static INITIALISATION: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Seeds `device` and runs `draw` while no other caller of this function draws random numbers;
/// `draw` must materialise whatever it initialises (e.g. with a forward pass).
pub fn seeded<T>(device: &Device, seed: u64, draw: impl FnOnce() -> T) -> T {
    let _guard = INITIALISATION.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    draw()
}

/// The run's network, initialised from the seed alone and materialised by one forward pass.
/// The pass runs on a validation copy: a training pass would leave a pending batch-norm
/// statistics update that burn merges lazily, over the statistics a resumed run loads.
fn initial_network(config: &TrainConfig, device: &Device) -> Network {
    seeded(device, config.seed, || {
        let model = Network::new(&config.model, device);
        let zeros = |c: usize| {
            burn::tensor::Tensor::<4>::zeros([1, c, config.height, config.width], device)
        };
        let _ = model.valid().cot(zeros(3), zeros(1)).into_data();
        model
    })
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

/// The dataset of a run: the configured folder, or the synthetic world generated (and labelled
/// with the configured set) into the cache on first use.
pub fn run_dataset(config: &TrainConfig) -> Result<Dataset> {
    if let Some(root) = &config.data.dataset {
        return Ok(Dataset::open(root)?);
    }
    let preset: cotnav_synth::Preset = config
        .data
        .synthetic_preset
        .parse()
        .map_err(|e: String| anyhow::anyhow!("data.synthetic_preset: {e}"))?;
    let root = dataset_root(config);
    if !root.join("dataset.toml").is_file() {
        let synth = cotnav_synth::SynthConfig::preset(preset, config.data.synthetic_seed);
        cotnav_synth::SynthPlan::new(&synth, None)?.write(&root, true, &|| {})?;
    }
    let dataset = Dataset::open(&root)?;
    let set = config.data.label_set;
    if label_set_dir(&dataset, set).is_err() {
        if set.needs_model() {
            bail!(
                "data.label_set: `{set}` comes from `cotnav confidence {}` (a trained autoencoder); run it first",
                root.display()
            );
        }
        let labeller =
            cotnav_labels::Labeller::new(&dataset, cotnav_labels::LabelParams::default())?;
        labeller.write_set(set, cotnav_labels::MaskSource::Builtin, false, &|| {})?;
    }
    Ok(dataset)
}

/// A recording held out whole: every keyframe is a test keyframe, evaluated against the run's
/// label set or, without it, `gt/`.
fn held_out_source(dataset: Dataset, label_set: LabelSet) -> Result<RunSource> {
    let (labels, has_label_set) = match label_set_dir(&dataset, label_set) {
        Ok(labels) => (labels, true),
        Err(_) => {
            let gt = dataset.root.join(cotnav_data::dataset::files::GT);
            if !gt.is_dir() {
                bail!(
                    "{}: neither `{label_set}` labels nor gt/ to evaluate against",
                    dataset.root.display()
                );
            }
            (gt, false)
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

/// The recordings of a run: `data.dataset` and `data.datasets` (or, without any, the synthetic
/// world), each split 80/10/10 by keyframe (the first by the run's seed, the others by seeds
/// derived from it), then `data.test_datasets` held out whole.
pub fn run_sources(config: &TrainConfig) -> Result<Vec<RunSource>> {
    let data = &config.data;
    let roots: Vec<&PathBuf> = data.dataset.iter().chain(&data.datasets).collect();
    let trained: Vec<Dataset> = if roots.is_empty() {
        vec![run_dataset(config)?]
    } else {
        roots
            .iter()
            .map(|r| Dataset::open(r))
            .collect::<std::result::Result<_, _>>()?
    };
    let mut sources = Vec::new();
    for (i, dataset) in trained.into_iter().enumerate() {
        let labels = label_set_dir(&dataset, data.label_set)?;
        let seed = match i {
            0 => config.seed,
            i => cotnav_synth::noise::hash(config.seed, i as i64, 0x5350),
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
fn depth_scale(sources: &[RunSource]) -> f32 {
    sources[0].dataset.spec.camera.max_depth_m as f32
}

/// (recording, keyframe) of one part of every recording's split.
fn picks(sources: &[RunSource], part: fn(&Split) -> &Vec<usize>) -> Vec<(usize, usize)> {
    sources
        .iter()
        .enumerate()
        .flat_map(|(i, s)| part(&s.split).iter().map(move |&k| (i, k)))
        .collect()
}

/// Trains a run; with `resume`, continues from the run's latest checkpoint. `on_step(step,
/// total, loss)` reports progress.
pub fn train(
    config: &TrainConfig,
    resume: bool,
    on_step: &dyn Fn(usize, usize, f32),
) -> Result<TrainSummary> {
    config.check()?;
    let sources = run_sources(config)?;
    let train_picks = picks(&sources, |s| &s.train);
    if train_picks.is_empty() {
        bail!(
            "{}: too few keyframes to train on",
            sources[0].dataset.root.display()
        );
    }
    let run = RunDir {
        root: config.output_dir.join(&config.name),
    };
    std::fs::create_dir_all(&run.root)?;
    cotnav_data::atomic::write_file_atomic(&run.file("config.toml"), config.to_toml()?.as_bytes())?;
    let device = config.device()?.autodiff();
    let mut model = initial_network(config, &device);
    let mut optimizer = FusedAdamW::new(config.optim.weight_decay as f32).init();
    let mut state = TrainState::default();
    if resume {
        if let Some((m, o, s)) = run.read_checkpoint("latest", model, optimizer)? {
            (model, optimizer, state) = (m, o, s);
        } else {
            bail!("{}: no checkpoint to resume from", run.root.display());
        }
    }
    let plan = BatchPlan {
        samples: KeyframeSamples {
            sources: sources
                .iter()
                .map(|s| SampleSource {
                    dataset: s.dataset.clone(),
                    labels: s.labels.clone(),
                })
                .collect(),
        },
        batch_size: config.optim.batch_size.min(train_picks.len()),
        train: train_picks,
        config: config.clone(),
    };
    let per_epoch = plan.steps_per_epoch();
    let total = config
        .optim
        .steps
        .unwrap_or(config.optim.epochs * per_epoch);
    let max_depth = depth_scale(&sources);
    let validation = picks(&sources, |s| &s.validation);
    let mut losses = Vec::new();
    let mut log = EventLog::new(&run.file("logs"));
    let loader = BatchLoader::new(plan, state.step, total);
    let started = std::time::Instant::now();
    while state.step < total {
        let samples = loader.next_batch()?;
        let batch = Batch::from_samples(&samples, max_depth, &device);
        let lr = config.optim.lr_at(state.step, total);
        let (m, loss) = train_step(model, &mut optimizer, &batch, lr);
        model = m;
        losses.push(loss);
        state.step += 1;
        log.scalar("train/loss", loss, state.step);
        log.scalar("train/lr", lr as f32, state.step);
        on_step(state.step, total, loss);
        let epoch_end = state.step % per_epoch == 0 || state.step == total;
        if epoch_end || state.step % config.optim.checkpoint_every == 0 {
            if epoch_end {
                let mse = evaluate_picks(&model, &sources, &validation, config, false)?
                    .labels
                    .value();
                if let Some(&pick) = validation.first() {
                    let (rgb, w, h) = prediction_image(&model, &sources, pick, config)?;
                    log.image("validation/prediction", &rgb, w, h, state.step);
                }
                if let Some(mse) = mse {
                    log.scalar("validation/mse", mse as f32, state.step);
                    if state.best_validation_mse.is_none_or(|best| mse < best) {
                        state.best_validation_mse = Some(mse);
                        run.write_checkpoint("best", &model, &optimizer, &state)?;
                    }
                }
            }
            run.write_checkpoint("latest", &model, &optimizer, &state)?;
            log.flush();
        }
    }
    let train_seconds = started.elapsed().as_secs_f64();
    // The test figures are those of the best validation checkpoint, as `cotnav eval` reports.
    let mut evaluated_step = state.step;
    if let Some((best, _, at)) = run.read_checkpoint("best", model.clone(), optimizer)? {
        (model, evaluated_step) = (best, at.step);
    }
    let mean = training_mean(&sources)?;
    let mut pooled = Evaluation::default();
    let mut per_dataset = Vec::new();
    for (i, source) in sources.iter().enumerate() {
        let test: Vec<(usize, usize)> = source.split.test.iter().map(|&k| (i, k)).collect();
        let mut found = evaluate_picks(&model, &sources, &test, config, true)?;
        if !source.has_label_set {
            // Its `labels` are gt/ standing in: no figure against the label set.
            found.labels = MaskedMse::default();
        }
        if let Some(mean) = mean {
            found.baseline = baseline_error(source, mean, config)?;
        }
        per_dataset.push(DatasetFigures {
            dataset: source.dataset.root.clone(),
            held_out: source.held_out,
            test_keyframes: test.len(),
            test_mse_labels: found.labels.value(),
            test_mse_gt: found.gt.value(),
            baseline_mse_gt: found.baseline.value(),
            test_mae_per_terrain: found.terrain.rows(),
        });
        pooled.merge(&found);
    }
    let all_tests = picks(&sources, |s| &s.test);
    let probe = all_tests
        .first()
        .or(picks(&sources, |s| &s.train).first())
        .copied();
    let summary = TrainSummary {
        steps: state.step,
        train_seconds,
        evaluated_step,
        losses,
        test_mse_labels: pooled.labels.value(),
        test_mse_gt: pooled.gt.value(),
        baseline_mse_gt: pooled.baseline.value(),
        test_mse_gt_labelled: pooled.gt_labelled.value(),
        test_mse_gt_unlabelled: pooled.gt_unlabelled.value(),
        test_mse_gt_with_depth: pooled.gt_with_depth.value(),
        test_mae_per_terrain: pooled.terrain.rows(),
        inference_ms_per_frame: probe
            .map(|pick| inference_ms(&model, &sources, pick, config))
            .transpose()?,
        per_dataset,
    };
    cotnav_data::atomic::write_file_atomic(
        &run.file("metrics.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    let shown: Vec<(usize, usize)> = all_tests.iter().take(4).copied().collect();
    let picture = crate::report::grid(&model, &sources, &shown, config)?;
    crate::report::write_report(&run.root, config, &summary, &picture)?;
    Ok(summary)
}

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

/// Loads the burnpack checkpoint at `path` into `model`, refusing one that does not fit it.
pub fn load_weights<M: ModuleSnapshot>(mut model: M, path: &Path) -> Result<M> {
    if !path.is_file() {
        bail!("{}: no such checkpoint file", path.display());
    }
    let mut store = BurnpackStore::from_file(path).auto_extension(false);
    let applied = model
        .load_from(&mut store)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if !applied.missing.is_empty() || !applied.errors.is_empty() || applied.applied.is_empty() {
        bail!(
            "{}: the checkpoint does not fit the network ({} tensors missing, {} errors)",
            path.display(),
            applied.missing.len(),
            applied.errors.len()
        );
    }
    Ok(model)
}

/// A trained run's network: its config, and the checkpoint it was read from.
pub struct TrainedNetwork {
    /// The run's config (with any overrides).
    pub config: TrainConfig,
    /// The network, on the config's device.
    pub model: Network,
    /// `best` or `latest`.
    pub tag: &'static str,
    /// Step of the checkpoint.
    pub step: usize,
}

/// The network of the run in `run_dir` at its `best` checkpoint, else `latest`.
pub fn trained_network(run_dir: &Path, overrides: &[String]) -> Result<TrainedNetwork> {
    let config = TrainConfig::read(&run_dir.join("config.toml"), overrides)?;
    let run = RunDir {
        root: run_dir.to_path_buf(),
    };
    let device = config.device()?;
    let fresh = || Network::new(&config.model, &device);
    let optimizer = || FusedAdamW::new(1e-4).init();
    for tag in ["best", "latest"] {
        if let Some((model, _, state)) = run.read_checkpoint(tag, fresh(), optimizer())? {
            return Ok(TrainedNetwork {
                config,
                model,
                tag,
                step: state.step,
            });
        }
    }
    bail!("{}: no checkpoint (best or latest)", run_dir.display())
}

/// Re-evaluates the `best` checkpoint of the run in `run_dir` (else `latest`): on the run's own
/// recordings their test splits (and held-out recordings whole), on any other `dataset` every
/// keyframe; `overrides` change the saved config first (`data.label_set=c-sam` evaluates
/// against another label set).
pub fn evaluate_run(
    run_dir: &Path,
    dataset: Option<&Path>,
    overrides: &[String],
) -> Result<EvalSummary> {
    let TrainedNetwork { config, model, .. } = trained_network(run_dir, overrides)?;
    let sources = match dataset {
        Some(root) => vec![held_out_source(
            Dataset::open(root)?,
            config.data.label_set,
        )?],
        None => run_sources(&config)?,
    };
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
fn ground_truth(source: &RunSource, k: usize, config: &TrainConfig) -> Result<Option<Sample>> {
    let dataset = &source.dataset;
    let keyframe = &dataset.keyframes[k];
    if !dataset.gt_path(keyframe).is_file() {
        return Ok(None);
    }
    let gt_dir = dataset.root.join(cotnav_data::dataset::files::GT);
    Ok(Some(fit(
        &load_sample(dataset, keyframe, &gt_dir)?,
        config.height,
        config.width,
        None,
    )))
}

/// Keyframe `k` of `source`, centre-cropped to the input size.
fn centred_sample(source: &RunSource, k: usize, config: &TrainConfig) -> Result<Sample> {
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

/// One keyframe alone, centre-cropped to the input size, as a batch on the run's device.
fn centred_batch(
    sources: &[RunSource],
    (i, k): (usize, usize),
    config: &TrainConfig,
) -> Result<Batch> {
    let sample = centred_sample(&sources[i], k, config)?;
    Ok(Batch::from_samples(
        &[sample],
        depth_scale(sources),
        &config.device()?,
    ))
}

/// The predicted COT of one keyframe on the paper's colour scale (0.5 to 2.0), as an RGB image
/// (bytes, width, height).
fn prediction_image(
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
        .try_to_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let rgb = cot
        .iter()
        .flat_map(|&c| cotnav_data::colormap::cot_color(c as f64, 0.5, 2.0))
        .collect();
    Ok((rgb, config.width as u32, config.height as u32))
}

/// What `evaluate_picks` measures.
#[derive(Debug, Clone, Default)]
struct Evaluation {
    /// Masked MSE against the labels.
    labels: MaskedMse,
    /// MSE against `gt/` (pixels with gt != 0).
    gt: MaskedMse,
    /// MSE against `gt/` on the pixels the label set labels, and on those it leaves unknown
    /// (recordings with a label set only).
    gt_labelled: MaskedMse,
    gt_unlabelled: MaskedMse,
    /// MSE against `gt/` on the pixels with a depth return: those a map can place.
    gt_with_depth: MaskedMse,
    /// MAE against `gt/` per surface class, where `gt/class/` exists.
    terrain: TerrainMae,
    /// MSE against `gt/` of the mean-COT baseline (filled by the caller).
    baseline: MaskedMse,
}

impl Evaluation {
    /// Adds another recording's figures.
    fn merge(&mut self, other: &Evaluation) {
        self.labels.merge(&other.labels);
        self.gt.merge(&other.gt);
        self.gt_labelled.merge(&other.gt_labelled);
        self.gt_unlabelled.merge(&other.gt_unlabelled);
        self.gt_with_depth.merge(&other.gt_with_depth);
        self.terrain.merge(&other.terrain);
        self.baseline.merge(&other.baseline);
    }
}

/// A per-pixel `gt/<layer>/` image of keyframe `k` (`class`: surface; `shadow`: sunlight),
/// cropped like `fit` does (padding with `fill`).
fn gt_layer(
    dataset: &Dataset,
    k: usize,
    config: &TrainConfig,
    layer: &str,
    fill: u8,
) -> Result<Option<Vec<u8>>> {
    let keyframe = &dataset.keyframes[k];
    let path = dataset
        .root
        .join(cotnav_data::dataset::files::GT)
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
fn evaluate_picks(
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
    for chunk in picks.chunks(config.optim.batch_size.max(1)) {
        let samples = chunk
            .par_iter()
            .map(|&(i, k)| centred_sample(&sources[i], k, config))
            .collect::<Result<Vec<_>>>()?;
        let batch = Batch::from_samples(&samples, max_depth, &device);
        let prediction = model.cot(batch.rgb.clone(), batch.depth.clone());
        out.labels.add(prediction.clone(), batch.label.clone());
        if !against_gt {
            continue;
        }
        let gts: Vec<Sample> = chunk
            .iter()
            .map(|&(i, k)| ground_truth(&sources[i], k, config))
            .collect::<Result<Option<Vec<_>>>>()?
            .unwrap_or_default();
        if gts.len() != chunk.len() {
            continue;
        }
        let gt = Batch::from_samples(&gts, max_depth, &device).label;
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
        out.gt.add(prediction.clone(), gt);
        let predicted: Vec<f32> = prediction
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let pixels = config.height * config.width;
        for (n, (&(i, k), gt)) in chunk.iter().zip(&gts).enumerate() {
            let dataset = &sources[i].dataset;
            if let Some(class) = gt_layer(dataset, k, config, "class", NO_SURFACE)? {
                let sunlight = gt_layer(dataset, k, config, "shadow", Sunlight::Sky as u8)?;
                out.terrain.add(
                    &predicted[n * pixels..(n + 1) * pixels],
                    &gt.label,
                    &class,
                    sunlight.as_deref(),
                );
            }
        }
    }
    Ok(out)
}

/// Median milliseconds of one forward pass at batch 1 (after two warm-up passes), the
/// inference figure of a run.
fn inference_ms(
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

/// The mean COT of the training labels of every recording, the baseline's one prediction.
fn training_mean(sources: &[RunSource]) -> Result<Option<f64>> {
    let (mut sum, mut count) = (0.0f64, 0.0f64);
    for source in sources {
        for &k in &source.split.train {
            let s = load_sample(
                &source.dataset,
                &source.dataset.keyframes[k],
                &source.labels,
            )?;
            for &l in s.label.iter().filter(|&&l| l > 0.0) {
                sum += l as f64;
                count += 1.0;
            }
        }
    }
    Ok((count > 0.0).then(|| sum / count))
}

/// Squared errors against `gt/` on `source`'s test keyframes of predicting `mean` everywhere
/// (nothing where a keyframe lacks gt).
fn baseline_error(source: &RunSource, mean: f64, config: &TrainConfig) -> Result<MaskedMse> {
    let mut out = MaskedMse::default();
    for &k in &source.split.test {
        let Some(gt) = ground_truth(source, k, config)? else {
            return Ok(MaskedMse::default());
        };
        for &g in gt.label.iter().filter(|&&g| g > 0.0) {
            out.add_squared_error((g as f64 - mean).powi(2));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(dir: &Path, name: &str, steps: usize) -> TrainConfig {
        let mut config = TrainConfig::parse("", "test", &[]).unwrap();
        config.name = name.into();
        config.output_dir = dir.join("runs");
        config.data.cache_dir = dir.join("cache");
        config.data.synthetic_preset = "tiny".into();
        config.data.label_set = cotnav_labels::LabelSet::Sl;
        config.model.kind = cotnav_model::ModelKind::AsymFormer;
        config.height = 32;
        config.width = 64;
        config.optim.batch_size = 2;
        config.optim.steps = Some(steps);
        config.optim.lr = 1e-3;
        config.optim.checkpoint_every = 100;
        config
    }

    #[test]
    fn a_run_is_reproducible_and_a_resumed_run_ends_with_the_same_weights() {
        let dir = tempfile::tempdir().unwrap();
        let full = train(&tiny(dir.path(), "full", 6), false, &|_, _, _| {}).unwrap();
        let again = train(&tiny(dir.path(), "again", 6), false, &|_, _, _| {}).unwrap();
        assert_eq!(full.losses, again.losses, "same config, same loss curve");
        assert_eq!(full.steps, 6);
        let first = train(&tiny(dir.path(), "split", 3), false, &|_, _, _| {}).unwrap();
        assert_eq!(first.losses[..], full.losses[..3]);
        let resumed = train(&tiny(dir.path(), "split", 6), true, &|_, _, _| {}).unwrap();
        assert_eq!(
            resumed.losses[..],
            full.losses[3..],
            "the resumed steps see the same batches"
        );
        let tensors = |run: &str| {
            let root = dir.path().join("runs").join(run);
            RunDir { root }.weights("latest").unwrap()
        };
        let (resumed_weights, full_weights) = (tensors("split"), tensors("full"));
        assert!(resumed_weights.len() > 100);
        for ((name, a), (_, b)) in resumed_weights.iter().zip(&full_weights) {
            assert!(a == b, "{name} differs after resume");
        }
        assert!(full.test_mse_gt.is_some() && full.baseline_mse_gt.is_some());
        let best: TrainState = serde_json::from_slice(
            &std::fs::read(dir.path().join("runs/full/best.state.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            full.evaluated_step, best.step,
            "the test figures are the best's"
        );
        assert!(best.step >= 1 && best.step <= 6);
        assert!(
            dir.path().join("runs/full/config.toml").is_file()
                && dir.path().join("runs/full/metrics.json").is_file()
                && dir.path().join("runs/full/report.md").is_file()
        );
    }

    #[test]
    fn the_report_has_a_metrics_table_and_a_five_column_grid() {
        let dir = tempfile::tempdir().unwrap();
        let summary = train(&tiny(dir.path(), "report", 2), false, &|_, _, _| {}).unwrap();
        let run = dir.path().join("runs/report");
        let text = std::fs::read_to_string(run.join("report.md")).unwrap();
        let gt = format!(
            "| MSE vs ground truth | {:.4} |",
            summary.test_mse_gt.unwrap()
        );
        assert!(text.contains(&gt), "{text}");
        let first = &summary.test_mae_per_terrain[0];
        let row = format!("| {} | ", first.surface);
        assert!(text.contains(&row), "{text}");
        let pixels: u64 = summary.test_mae_per_terrain.iter().map(|r| r.pixels).sum();
        assert!(pixels > 0 && first.mae.is_finite());
        assert!(summary.inference_ms_per_frame.unwrap() > 0.0);
        let grid = cotnav_data::images::read_rgb(&run.join("report.png"), None).unwrap();
        let tests = split_keyframes(30, 1).test.len().min(4) as u32;
        assert_eq!(grid.dimensions(), (5 * 64, tests * 32));
    }

    #[test]
    fn fit_crops_at_the_offset_and_pads_with_zeros() {
        let s = Sample {
            width: 3,
            height: 2,
            rgb: (0..18).map(|v| v as f32).collect(),
            depth: (0..6).map(|v| v as f32).collect(),
            label: (10..16).map(|v| v as f32).collect(),
        };
        let crop = fit(&s, 1, 2, Some((1, 1)));
        assert_eq!(crop.depth, vec![4.0, 5.0]);
        assert_eq!(crop.label, vec![14.0, 15.0]);
        assert_eq!(crop.rgb, vec![12.0, 13.0, 14.0, 15.0, 16.0, 17.0]);
        let padded = fit(&s, 3, 4, None);
        assert_eq!(
            padded.depth,
            vec![0., 1., 2., 0., 3., 4., 5., 0., 0., 0., 0., 0.]
        );
    }

    #[test]
    fn several_recordings_train_together_and_one_without_labels_is_tested_against_gt() {
        let dir = tempfile::tempdir().unwrap();
        let world = |seed: u64, label: bool| {
            let root = dir.path().join(format!("world{seed}"));
            let synth = cotnav_synth::SynthConfig::preset(cotnav_synth::Preset::Tiny, seed);
            cotnav_synth::SynthPlan::new(&synth, None)
                .unwrap()
                .write(&root, false, &|| {})
                .unwrap();
            if label {
                let dataset = Dataset::open(&root).unwrap();
                cotnav_labels::Labeller::new(&dataset, Default::default())
                    .unwrap()
                    .write_set(
                        cotnav_labels::LabelSet::Sl,
                        cotnav_labels::MaskSource::Builtin,
                        false,
                        &|| {},
                    )
                    .unwrap();
            }
            root
        };
        let mut config = tiny(dir.path(), "three", 2);
        config.data.datasets = vec![world(2, true), world(3, true)];
        config.data.test_datasets = vec![world(4, false)];
        let summary = train(&config, false, &|_, _, _| {}).unwrap();
        let per: Vec<(bool, usize)> = summary
            .per_dataset
            .iter()
            .map(|d| (d.held_out, d.test_keyframes))
            .collect();
        assert_eq!(per, [(false, 3), (false, 3), (true, 30)]);
        let held = &summary.per_dataset[2];
        assert_eq!(
            held.test_mse_labels, None,
            "gt/ stands in for the missing labels"
        );
        assert!(held.test_mse_gt.unwrap() > 0.0 && held.baseline_mse_gt.unwrap() > 0.0);
        // The pooled figure lies between the recordings' own.
        let gts: Vec<f64> = summary
            .per_dataset
            .iter()
            .filter_map(|d| d.test_mse_gt)
            .collect();
        let pooled = summary.test_mse_gt.unwrap();
        let (lo, hi) = gts
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &g| (a.min(g), b.max(g)));
        assert!(
            lo <= pooled && pooled <= hi,
            "{pooled} outside [{lo}, {hi}]"
        );
        let report = std::fs::read_to_string(dir.path().join("runs/three/report.md")).unwrap();
        assert!(report.contains("world4 (held out) | 30 | - |"), "{report}");
    }

    #[test]
    fn resuming_without_a_checkpoint_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let err = train(&tiny(dir.path(), "none", 2), true, &|_, _, _| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains("no checkpoint to resume from"), "{err}");
    }
}
