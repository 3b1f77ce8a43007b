//! The training loop (docs/architecture.md §Training): seeded 80/10/10 split, per-epoch shuffles and
//! per-step augmentation RNGs derived from the seed (so a resumed run takes exactly the batches
//! of an uninterrupted one), AdamW on the masked MAE (or MSE, `optim.loss`), validation MSE per epoch, checkpoints
//! ([`crate::checkpoint`]) and the run's test figures ([`crate::evaluate`]) in `metrics.json`
//! and `report.md`.

use crate::batch::Batch;
use crate::checkpoint::{RunDir, TrainState};
use crate::config::TrainConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::evaluate::{
    baseline_error, evaluate_picks, inference_ms, prediction_image, training_means, Evaluation,
};
use crate::event_log::EventLog;
use crate::loader::{BatchLoader, BatchPlan, KeyframeSamples, SampleSource};
use crate::metrics::MaskedMse;
use crate::network::seeded;
use crate::network::Network;
use crate::sources::{depth_scale, picks, run_modes, run_sources};
use crate::step::shadow_consistent_loss;
use crate::summary::{DatasetFigures, TrainSummary};
use crate::training_loop::{run_steps, Objective};
use burn::module::Module;
use burn::tensor::Device;
use cotnav_data::atomic::{check_output_folder, Existing, StagedDir, MARKER};
use cotnav_data::worlds::WorldSource;
use cotnav_kernels::FusedAdamW;
use cotnav_model::CotNetwork;

/// The run's network, initialised from the seed alone and materialised by one forward pass.
/// The pass runs on a validation copy: a training pass would leave a pending batch-norm
/// statistics update that burn merges lazily, over the statistics a resumed run loads.
fn initial_network(config: &TrainConfig, device: &Device) -> Network {
    seeded(device, config.seed, || {
        let model = crate::network::network(&config.model, device);
        let zeros = |c: usize| {
            burn::tensor::Tensor::<4>::zeros([1, c, config.height, config.width], device)
        };
        let _ = model.valid().cot(zeros(3), zeros(1)).into_data();
        model
    })
}

/// A COT network's training: batches from the loader's threads, the masked loss and the configured
/// learning-rate schedule.
struct CotObjective<'a> {
    loader: BatchLoader,
    max_depth: f32,
    device: Device,
    config: &'a TrainConfig,
    total: usize,
}

impl Objective for CotObjective<'_> {
    type Model = Network;
    type Batch = Batch;

    fn batch(&mut self, _step: usize) -> Result<Batch> {
        let samples = self.loader.next_batch()?;
        let shadow = &self.config.augment.shadow;
        Ok(Batch {
            // The loader appends a shadowed copy of each sample when the consistency is on.
            shadowed_copies: if shadow.consistency > 0.0 {
                samples.len() / 2
            } else {
                0
            },
            ..Batch::from_samples(
                &samples,
                self.max_depth,
                self.config.model.light,
                &self.device,
            )
        })
    }

    fn loss(&self, model: &Network, batch: &Batch) -> burn::tensor::Tensor<1> {
        shadow_consistent_loss(
            model,
            batch,
            self.config.optim.loss,
            self.config.augment.shadow.consistency,
        )
    }

    fn lr(&self, step: usize) -> f64 {
        self.config.optim.lr_at(step, self.total)
    }
}

/// How a run starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunStart {
    /// In a folder that does not exist yet (it gets the output marker; a killed run resumes).
    New,
    /// From the run folder's latest checkpoint.
    Resume,
    /// Replacing a run folder cotnav wrote (`--force`): the new run trains in a staged folder
    /// that replaces the old one in one rename when it finishes; a killed run leaves the old.
    Replace,
}

/// Keys a resumed run may change: how long it trains.
const RESUMABLE_CHANGES: [&str; 2] = ["optim.steps", "optim.epochs"];

/// Refuses to resume the run whose config is saved at `saved` under `config` when they differ
/// in anything but [`RESUMABLE_CHANGES`], naming the keys.
fn refuse_changed_config(saved: &std::path::Path, config: &TrainConfig) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(saved) else {
        return Ok(());
    };
    let parse = |t: &str| t.parse::<toml::Table>().ok();
    let (Some(old), Some(new)) = (parse(&text), parse(&config.to_toml()?)) else {
        return Ok(());
    };
    let mut changed = Vec::new();
    differing_keys("", &old, &new, &mut changed);
    changed.retain(|k| !RESUMABLE_CHANGES.contains(&k.as_str()));
    if changed.is_empty() {
        return Ok(());
    }
    Err(TrainError::Config(format!(
        "{}: --resume with another {} than the run was trained with; only {} may change (or train anew with --force)",
        saved.display(),
        changed.join(", "),
        RESUMABLE_CHANGES.join(" and ")
    )))
}

/// The dotted keys whose values differ between two TOML tables.
fn differing_keys(prefix: &str, a: &toml::Table, b: &toml::Table, out: &mut Vec<String>) {
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for key in keys {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (a.get(key), b.get(key)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                differing_keys(&path, x, y, out)
            }
            (x, y) if x != y => out.push(path),
            _ => {}
        }
    }
}

/// Trains a run (a config without a dataset trains on the synthetic world `worlds` writes),
/// started as `start` says. `on_step(step, total, loss)` reports progress.
pub fn train(
    config: &TrainConfig,
    worlds: &dyn WorldSource,
    start: RunStart,
    on_step: &dyn Fn(usize, usize, f32),
) -> Result<TrainSummary> {
    config.check()?;
    let sources = run_sources(config, worlds)?;
    let mut config = config.clone();
    config.model.modes = run_modes(&sources, &config.model.modes)?;
    let config = &config;
    let train_picks = picks(&sources, |s| &s.train);
    if train_picks.is_empty() {
        return Err(TrainError::Input(format!(
            "{}: too few keyframes to train on",
            sources[0].dataset.root.display()
        )));
    }
    let target = config.output_dir.join(&config.name);
    let staged = match start {
        RunStart::New => {
            check_output_folder(&target, Existing::Refuse).map_err(|e| {
                TrainError::Input(format!(
                    "{e} (pass --resume to continue it, or --force to train it anew)"
                ))
            })?;
            std::fs::create_dir_all(&target).on_file(&target, "cannot be created")?;
            let marker = target.join(MARKER);
            std::fs::write(&marker, "train\n").on_file(&marker, "cannot be written")?;
            None
        }
        RunStart::Resume if !target.is_dir() => {
            return Err(TrainError::Input(format!(
                "{}: no checkpoint to resume from",
                target.display()
            )));
        }
        RunStart::Resume => None,
        RunStart::Replace => {
            std::fs::create_dir_all(&config.output_dir)
                .on_file(&config.output_dir, "cannot be created")?;
            Some(StagedDir::create(&target, Existing::Replace, "train")?)
        }
    };
    let run = RunDir {
        root: staged
            .as_ref()
            .map_or(target.clone(), |s| s.path().to_path_buf()),
    };
    if start == RunStart::Resume {
        refuse_changed_config(&run.file("config.toml"), config)?;
    }
    cotnav_data::atomic::write_file_atomic(&run.file("config.toml"), config.to_toml()?.as_bytes())?;
    let device = config.device()?.autodiff();
    let mut model = initial_network(config, &device);
    let mut optimizer = FusedAdamW::new(config.optim.weight_decay as f32).init();
    let mut state = TrainState::default();
    if start == RunStart::Resume {
        if let Some((m, o, s)) = run.read_checkpoint("latest", model, optimizer)? {
            (model, optimizer, state) = (m, o, s);
        } else {
            return Err(TrainError::Input(format!(
                "{}: no checkpoint to resume from",
                run.root.display()
            )));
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
    let mut log = EventLog::new(&run.file("logs"));
    let mut objective = CotObjective {
        loader: BatchLoader::new(plan, state.step, total),
        max_depth,
        device: device.clone(),
        config,
        total,
    };
    let started = std::time::Instant::now();
    let steps = state.step..total;
    model = run_steps(
        &mut objective,
        model,
        &mut optimizer,
        steps,
        &mut |done, model, optimizer, loss| {
            state.losses.push(loss);
            state.step = done;
            log.scalar("train/loss", loss, done);
            log.scalar("train/lr", config.optim.lr_at(done - 1, total) as f32, done);
            on_step(done, total, loss);
            let epoch_end = done % per_epoch == 0 || done == total;
            if epoch_end || done % config.optim.checkpoint_every == 0 {
                if epoch_end {
                    let mse = evaluate_picks(model, &sources, &validation, config, false)?
                        .labels
                        .value();
                    if let Some(&pick) = validation.first() {
                        let (rgb, w, h) = prediction_image(model, &sources, pick, config)?;
                        log.image("validation/prediction", &rgb, w, h, done);
                    }
                    if let Some(mse) = mse {
                        log.scalar("validation/mse", mse as f32, done);
                        if state.best_validation_mse.is_none_or(|best| mse < best) {
                            state.best_validation_mse = Some(mse);
                            run.write_checkpoint("best", model, optimizer, &state)?;
                        }
                    }
                }
                run.write_checkpoint("latest", model, optimizer, &state)?;
                log.flush();
            }
            Ok(())
        },
    )?;
    let train_seconds = started.elapsed().as_secs_f64();
    // The test figures are those of the best validation checkpoint, as `cotnav eval` reports.
    let mut evaluated_step = state.step;
    if let Some((best, _, at)) = run.read_checkpoint("best", model.clone(), optimizer)? {
        (model, evaluated_step) = (best, at.step);
    }
    let means = training_means(&sources)?;
    let mut pooled = Evaluation::default();
    let mut per_dataset = Vec::new();
    for (i, source) in sources.iter().enumerate() {
        let test: Vec<(usize, usize)> = source.split.test.iter().map(|&k| (i, k)).collect();
        let mut found = evaluate_picks(&model, &sources, &test, config, true)?;
        if !source.has_label_set {
            // Its `labels` are gt/ standing in: no figure against the label set.
            found.labels = MaskedMse::default();
        }
        let (pooled_baseline, mode_baselines) = baseline_error(source, &means, config)?;
        found.baseline = pooled_baseline;
        for (mode, baseline) in found.modes.iter_mut().zip(mode_baselines) {
            mode.2 = baseline;
        }
        per_dataset.push(DatasetFigures {
            dataset: source.dataset.root.clone(),
            held_out: source.held_out,
            test_keyframes: test.len(),
            figures: found.figures(),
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
        losses: state.losses.clone(),
        figures: pooled.figures(),
        inference_ms_per_frame: probe
            .map(|pick| inference_ms(&model, &sources, pick, config))
            .transpose()?,
        per_dataset,
    };
    cotnav_data::atomic::write_file_atomic(
        &run.file("metrics.json"),
        serde_json::to_string_pretty(&summary)
            .expect("the run summary serialises")
            .as_bytes(),
    )?;
    let shown: Vec<(usize, usize)> = all_tests.iter().take(4).copied().collect();
    let picture = crate::report::grid(&model, &sources, &shown, config)?;
    crate::report::write_report(&run.root, config, &summary, &picture)?;
    if let Some(staged) = staged {
        staged.commit()?;
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{fit, Sample};
    use crate::split::split_keyframes;
    use cotnav_data::Dataset;
    use std::path::Path;

    /// The synthetic world of `synth` written to `root`, with its SL labels if `label`.
    fn synthetic(root: &Path, synth: &cotnav_synth::SynthConfig, label: bool) -> Dataset {
        cotnav_synth::SynthPlan::new(synth, None)
            .unwrap()
            .write(root, false, &|| {})
            .unwrap();
        let dataset = Dataset::open(root).unwrap();
        if label {
            cotnav_labels::Labeller::new(&dataset, Default::default())
                .unwrap()
                .write_set(
                    cotnav_labels::LabelSet::Sl,
                    cotnav_labels::MaskSource::Builtin,
                    false,
                    Existing::Replace,
                    &|| {},
                )
                .unwrap();
        }
        dataset
    }

    /// Trains `config` as a new run on the synthetic worlds.
    fn new_run(config: &TrainConfig) -> TrainSummary {
        train(
            config,
            &cotnav_synth::SynthWorlds,
            RunStart::New,
            &|_, _, _| {},
        )
        .unwrap()
    }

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

    /// Trains (or, with `resume`, resumes) the tiny run `name` of `steps` steps under `dir`.
    fn run(dir: &Path, name: &str, steps: usize, start: RunStart) -> Result<TrainSummary> {
        train(
            &tiny(dir, name, steps),
            &cotnav_synth::SynthWorlds,
            start,
            &|_, _, _| {},
        )
    }

    /// Table I's DFormer and CMX train through the same loop: in a tiny run of each the masked
    /// MAE leaves the untrained network's (its first two steps) for well below it (at batch 2 the
    /// per-step loss is too noisy to show more in 32 steps), and the run is evaluated against
    /// the ground truth.
    #[test]
    fn dformer_and_cmx_tiny_train_and_their_loss_falls() {
        let dir = tempfile::tempdir().unwrap();
        for kind in [
            cotnav_model::ModelKind::DFormer,
            cotnav_model::ModelKind::Cmx,
        ] {
            let mut config = tiny(dir.path(), kind.name(), 32);
            config.model.kind = kind;
            let summary = new_run(&config);
            let l = &summary.losses;
            assert_eq!(l.len(), 32);
            assert!(l.iter().all(|v| v.is_finite()), "{kind}: {l:?}");
            let mean = |s: &[f32]| s.iter().sum::<f32>() / s.len() as f32;
            eprintln!(
                "{kind}: first 2 steps {}, last 8 {}",
                mean(&l[..2]),
                mean(&l[24..])
            );
            assert!(
                mean(&l[24..]) < 0.8 * mean(&l[..2]),
                "{kind}: the loss does not fall: {l:?}"
            );
            assert!(summary.figures.test_mse_gt.is_some(), "{kind}");
        }
    }

    #[test]
    fn a_run_is_reproducible_and_a_resumed_run_ends_with_the_same_weights() {
        let dir = tempfile::tempdir().unwrap();
        let full = run(dir.path(), "full", 6, RunStart::New).unwrap();
        let again = run(dir.path(), "again", 6, RunStart::New).unwrap();
        assert_eq!(full.losses, again.losses, "same config, same loss curve");
        assert_eq!(full.steps, 6);
        let first = run(dir.path(), "split", 3, RunStart::New).unwrap();
        assert_eq!(first.losses[..], full.losses[..3]);
        let resumed = run(dir.path(), "split", 6, RunStart::Resume).unwrap();
        assert_eq!(
            resumed.losses, full.losses,
            "the resumed steps see the same batches, and the curve keeps the steps before"
        );
        let tensors = |run: &str| {
            let root = dir.path().join("runs").join(run);
            RunDir { root }.weights("latest").unwrap()
        };
        let (resumed_weights, full_weights) = (tensors("split"), tensors("full"));
        assert!(resumed_weights.len() > 100 && resumed_weights.len() == full_weights.len());
        for ((name, a), (other, b)) in resumed_weights.iter().zip(&full_weights) {
            assert_eq!(name, other);
            assert!(a == b, "{name} differs after resume");
        }
        assert!(full.figures.test_mse_gt.is_some() && full.figures.baseline_mse_gt.is_some());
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
        let summary = run(dir.path(), "report", 2, RunStart::New).unwrap();
        let run = dir.path().join("runs/report");
        let text = std::fs::read_to_string(run.join("report.md")).unwrap();
        let gt = format!(
            "| MSE vs ground truth | {:.4} |",
            summary.figures.test_mse_gt.unwrap()
        );
        assert!(text.contains(&gt), "{text}");
        let first = &summary.figures.test_mae_per_terrain[0];
        let row = format!("| {} | ", first.surface);
        assert!(text.contains(&row), "{text}");
        let pixels: u64 = summary
            .figures
            .test_mae_per_terrain
            .iter()
            .map(|r| r.pixels)
            .sum();
        assert!(pixels > 0 && first.mae.is_finite());
        assert!(summary.inference_ms_per_frame.unwrap() > 0.0);
        let grid = cotnav_data::images::read_rgb(&run.join("report.png"), None).unwrap();
        let tests = split_keyframes(30, 1).test.len().min(4) as u32;
        let (header, footer) = (crate::report::HEADER, crate::report::FOOTER);
        assert_eq!(grid.dimensions(), (5 * 64, header + tests * 32 + footer));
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
            synthetic(&root, &synth, label);
            root
        };
        let mut config = tiny(dir.path(), "three", 2);
        config.data.datasets = vec![world(2, true), world(3, true)];
        config.data.test_datasets = vec![world(4, false)];
        let summary = new_run(&config);
        let per: Vec<(bool, usize)> = summary
            .per_dataset
            .iter()
            .map(|d| (d.held_out, d.test_keyframes))
            .collect();
        assert_eq!(per, [(false, 3), (false, 3), (true, 30)]);
        let held = &summary.per_dataset[2];
        assert_eq!(
            held.figures.test_mse_labels, None,
            "gt/ stands in for the missing labels"
        );
        assert!(
            held.figures.test_mse_gt.unwrap() > 0.0 && held.figures.baseline_mse_gt.unwrap() > 0.0
        );
        // The pooled figure lies between the recordings' own.
        let gts: Vec<f64> = summary
            .per_dataset
            .iter()
            .filter_map(|d| d.figures.test_mse_gt)
            .collect();
        let pooled = summary.figures.test_mse_gt.unwrap();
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
        let err = run(dir.path(), "none", 2, RunStart::Resume)
            .unwrap_err()
            .to_string();
        assert!(err.contains("no checkpoint to resume from"), "{err}");
    }

    #[test]
    fn a_multimodal_run_predicts_a_channel_per_mode_and_reports_each_against_its_gt() {
        use cotnav_synth::locomotion::{Locomotion, ModeSchedule};
        use cotnav_synth::{Preset, SynthConfig};
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("modes");
        let mut world = SynthConfig::preset(Preset::Tiny, 8);
        world.modes = ModeSchedule {
            modes: vec![Locomotion::Drive, Locomotion::Crawl],
            leg_m: 3.0,
            ..ModeSchedule::default()
        };
        let dataset = synthetic(&root, &world, true);
        let mut config = tiny(dir.path(), "modes", 2);
        config.data.dataset = Some(root.clone());
        config.model.kind = cotnav_model::ModelKind::UNetResNet;
        let summary = new_run(&config);
        let per_mode = &summary.figures.per_mode;
        let names: Vec<String> = per_mode.iter().map(|m| m.mode.to_string()).collect();
        assert_eq!(names, ["drive", "crawl"]);
        // The baseline per mode, recomputed from the files: the mode's mean training label
        // against its gt on the test keyframes (centre-cropped as the run evaluates).
        let sources = run_sources(&config, &cotnav_synth::SynthWorlds).unwrap();
        let source = &sources[0];
        let crop = |dir: &Path, k: usize| {
            let s =
                crate::samples::load_sample(&dataset, &dataset.keyframes[k], &[dir.to_path_buf()])
                    .unwrap();
            fit(&s, config.height, config.width, None).label
        };
        let labels = dir.path().join("modes/labels/sl");
        for (m, (labels_dir, gt_dir)) in [
            (labels.clone(), root.join("gt")),
            (labels.join("modes/crawl"), root.join("gt/modes/crawl")),
        ]
        .into_iter()
        .enumerate()
        {
            let train_labels: Vec<f32> = source
                .split
                .train
                .iter()
                .flat_map(|&k| {
                    let s = crate::samples::load_sample(
                        &dataset,
                        &dataset.keyframes[k],
                        std::slice::from_ref(&labels_dir),
                    )
                    .unwrap();
                    s.label.into_iter().filter(|&l| l > 0.0)
                })
                .collect();
            let mean =
                train_labels.iter().map(|&l| l as f64).sum::<f64>() / train_labels.len() as f64;
            let errors: Vec<f64> = source
                .split
                .test
                .iter()
                .flat_map(|&k| crop(&gt_dir, k))
                .filter(|&g| g > 0.0)
                .map(|g| (g as f64 - mean).powi(2))
                .collect();
            let expected = errors.iter().sum::<f64>() / errors.len() as f64;
            let got = per_mode[m].baseline_mse_gt.unwrap();
            assert!(
                (got - expected).abs() < 1e-9 * expected.max(1.0),
                "{m}: {got} vs {expected}"
            );
            assert!(per_mode[m].test_mse_gt.unwrap().is_finite());
        }
        // The two modes' truths differ, so do their baselines.
        assert_ne!(per_mode[0].baseline_mse_gt, per_mode[1].baseline_mse_gt);
        let saved = std::fs::read_to_string(dir.path().join("runs/modes/config.toml")).unwrap();
        let saved = TrainConfig::parse(&saved, "config.toml", &[]).unwrap();
        let names: Vec<&str> = saved.model.modes.iter().map(|m| m.as_str()).collect();
        assert_eq!(names, ["drive", "crawl"]);
        let evaluated = crate::evaluate::evaluate_run(
            &dir.path().join("runs/modes"),
            None,
            &[],
            &cotnav_synth::SynthWorlds,
        )
        .unwrap();
        assert_eq!(evaluated.mse_gt, summary.figures.test_mse_gt);
        // A dataset of other modes is refused by name, not fed to the wrong channels.
        let single = dir.path().join("single");
        synthetic(&single, &SynthConfig::preset(Preset::Tiny, 9), false);
        let err = crate::evaluate::evaluate_run(
            &dir.path().join("runs/modes"),
            Some(&single),
            &[],
            &cotnav_synth::SynthWorlds,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("model.modes: [drive, crawl]"), "{err}");
    }
}
