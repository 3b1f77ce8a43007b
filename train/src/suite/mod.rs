//! The evaluation suite (`cotnav suite`): one training recipe tried on many synthetic worlds
//! (other seeds, and other looks through variant texture sets or the user's own), several run
//! seeds each, so that a default is chosen by its worst world and not by the one it was
//! developed on. Per world it writes the label figures (SL path accuracy against `gt/`, the
//! labelled shares, C-SAM's turned masks) and per run the test MSE against `gt/`, the mean-COT
//! baseline, their ratio and the MAE per terrain in sun and in shadow; `suite.md` and
//! `suite.csv` summarise them with mean, median and worst.

use crate::confidence::config::ConfidenceConfig;
use crate::confidence::pipeline::ConfidenceSummary;
use crate::config::TrainConfig;
use crate::error::{OnFile, Result, TrainError};
use crate::summary::{DatasetFigures, TrainSummary};
use crate::terrain_error::TerrainRow;
use crate::trainer::{train, RunStart};
use cotnav_data::atomic::Existing;
use cotnav_data::dataset::files;
use cotnav_data::worlds::WorldLook;
use cotnav_data::worlds::{WorldRequest, WorldSource};
use cotnav_data::Dataset;
use cotnav_labels::ceiling::labels_alone_ratio;
use cotnav_labels::stats::{GtSummary, LabelStats};
use cotnav_labels::{LabelSet, Labeller, MaskSource};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One world of the suite.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteWorld {
    /// Seed of the layout, drive, lighting and sensor noise.
    pub seed: u64,
    /// Its look.
    pub look: WorldLook,
}

impl SuiteWorld {
    /// The folder name of the world.
    pub fn name(&self) -> String {
        format!("seed{}-{}", self.seed, self.look.label())
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct SuitePlan {
    /// The recipe: every run is this config with its dataset, label set, seed, name and output
    /// folder set by the suite.
    pub recipe: TrainConfig,
    /// Worlds, in table order.
    pub worlds: Vec<SuiteWorld>,
    /// Run seeds (split, shuffles, augmentations, initial weights) tried on every world.
    pub run_seeds: Vec<u64>,
    /// Label sets trained on.
    pub label_sets: Vec<LabelSet>,
    /// Settings of C-SAM (used when `label_sets` has c-sam, or with `c_sam`).
    pub confidence: ConfidenceConfig,
    /// Make C-SAM labels on every world even if no run trains on them (for their figures).
    pub c_sam: bool,
    /// Train one world at a time, each on its own test split.
    pub per_world: bool,
    /// Also train on the first `n` worlds together and test on the others, held out whole.
    pub cross: Option<usize>,
    /// Folder of the suite: `worlds/`, `textures/`, `runs/`, `suite.md`, `suite.csv`.
    pub out: PathBuf,
}

impl SuitePlan {
    /// `count` worlds of seeds `first_seed`, `first_seed + 1`, ...: even positions keep the
    /// procedural look, odd ones take the `textures` folders in turn, or variant sets 1, 2, ...
    /// without any.
    pub fn worlds(count: usize, first_seed: u64, textures: &[PathBuf]) -> Vec<SuiteWorld> {
        (0..count)
            .map(|i| {
                let look = if i % 2 == 0 {
                    WorldLook::Procedural
                } else if textures.is_empty() {
                    WorldLook::Variant(i as u64 / 2 + 1)
                } else {
                    WorldLook::Folder(textures[(i / 2) % textures.len()].clone())
                };
                SuiteWorld {
                    seed: first_seed + i as u64,
                    look,
                }
            })
            .collect()
    }
}

/// Label figures of one world.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorldLabels {
    /// SL's agreement with `gt/`.
    pub sl: Option<GtSummary>,
    /// Labelled share of each label set made, percent.
    pub labelled_pct: Vec<(LabelSet, f64)>,
    /// Each label set's ratio by itself: the labels where known and their mean elsewhere, over
    /// the mean everywhere, against gt on every keyframe (`cotnav_labels::ceiling`).
    pub labels_alone_ratio: Vec<(LabelSet, f64)>,
    /// C-SAM: share of the turned pixels with gt that are gt obstacles, percent.
    pub c_sam_turned_on_gt_obstacles_pct: Option<f64>,
    /// C-SAM: masks turned non-traversable.
    pub c_sam_turned_masks: Option<usize>,
}

/// One training run of the suite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuiteRun {
    /// World name.
    pub world: String,
    /// Label set trained on.
    pub label_set: LabelSet,
    /// Run seed.
    pub seed: u64,
    /// Steps trained.
    pub steps: usize,
    /// Wall time of the training loop (s).
    pub train_seconds: f64,
    /// Test MSE against gt.
    pub test_mse_gt: Option<f64>,
    /// MSE of the mean-COT baseline.
    pub baseline_mse_gt: Option<f64>,
    /// Test MSE against the labels.
    pub test_mse_labels: Option<f64>,
    /// MAE per terrain (with sun and shadow).
    pub terrain: Vec<TerrainRow>,
}

impl SuiteRun {
    /// Test MSE vs gt over the baseline's.
    pub fn ratio(&self) -> Option<f64> {
        match (self.test_mse_gt, self.baseline_mse_gt) {
            (Some(m), Some(b)) if b > 0.0 => Some(m / b),
            _ => None,
        }
    }
}

/// Everything the suite measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuiteSummary {
    /// Worlds with their label figures, in table order.
    pub worlds: Vec<(String, WorldLabels)>,
    /// Every run on one world.
    pub runs: Vec<SuiteRun>,
    /// Runs trained on several worlds: one entry per (run, held-out world), its `world` the
    /// held-out one.
    pub cross: Vec<SuiteRun>,
}

/// Progress of the suite, for the command line.
pub trait SuiteProgress {
    /// A world is being generated or labelled.
    fn world(&self, name: &str, what: &str);
    /// A run starts.
    fn run(&self, name: &str, index: usize, total: usize);
}

fn world_dataset(
    plan: &SuitePlan,
    world: &SuiteWorld,
    worlds: &dyn WorldSource,
) -> Result<Dataset> {
    let root = plan.out.join("worlds").join(world.name());
    if !root.join(files::SPEC).is_file() {
        let request = WorldRequest {
            preset: plan.recipe.data.synthetic_preset.clone(),
            seed: world.seed,
            look: world.look.clone(),
        };
        worlds
            .write_world(&request, &root, &plan.out)
            .map_err(|source| TrainError::World {
                what: format!("world {}", world.name()),
                source,
            })?;
    }
    Ok(Dataset::open(&root)?)
}

/// Writes the label sets a world needs unless they are there with today's parameters; returns
/// the names of those written now (runs on them are redone).
fn world_labels(
    plan: &SuitePlan,
    dataset: &Dataset,
    progress: &dyn SuiteProgress,
    name: &str,
) -> Result<(WorldLabels, Vec<LabelSet>)> {
    let wants = |set: LabelSet| plan.label_sets.contains(&set);
    let c_sam = plan.c_sam || wants(LabelSet::CSam);
    let params = plan.recipe.labels.clone();
    let labels_dir = dataset.root.join(files::LABELS);
    let mut written = Vec::new();
    let mut labelled_pct = Vec::new();
    let mut alone = Vec::new();
    let mut sl = None;
    let labeller = Labeller::new(dataset, params.clone())?;
    for set in [LabelSet::Sl, LabelSet::SlSam, LabelSet::UnSam] {
        let needed = set == LabelSet::Sl || wants(set) || (set == LabelSet::SlSam && c_sam);
        if !needed {
            continue;
        }
        let stats_path = labels_dir.join(set.name()).join(files::LABEL_STATS);
        let stats = match LabelStats::read(&stats_path) {
            Ok(stats) if stats.params == params => stats,
            _ => {
                progress.world(name, &format!("labelling {}", set.name()));
                written.push(set);
                labeller.write_set(set, MaskSource::Builtin, false, Existing::Replace, &|| {})?
            }
        };
        if set == LabelSet::Sl {
            sl = stats.ground_truth.clone();
        }
        labelled_pct.push((set, stats.labelled_pct));
        if let Some(r) = labels_alone_ratio(dataset, &labels_dir.join(set.name()))? {
            alone.push((set, r));
        }
    }
    let (mut turned_share, mut turned_masks) = (None, None);
    if c_sam {
        let stats_path = labels_dir
            .join(LabelSet::CSam.name())
            .join(files::LABEL_STATS);
        let read = || -> Option<ConfidenceSummary> {
            serde_json::from_slice(&std::fs::read(&stats_path).ok()?).ok()
        };
        let fresh = !written.contains(&LabelSet::SlSam);
        let summary = match read() {
            Some(s) if fresh && s.config == plan.confidence => s,
            _ => {
                progress.world(name, "training the autoencoder for c-sam");
                written.push(LabelSet::CSam);
                crate::confidence::pipeline::run(
                    &dataset.root,
                    &plan.confidence,
                    crate::confidence::pipeline::Outputs {
                        existing: Existing::Replace,
                        preview: false,
                    },
                    &|_, _, _| {},
                )?
            }
        };
        turned_share = summary.turned_on_gt_obstacles_pct;
        turned_masks = Some(summary.masks.turned);
        labelled_pct.push((LabelSet::CSam, summary.labelled_pct));
        if let Some(r) = labels_alone_ratio(dataset, &labels_dir.join(LabelSet::CSam.name()))? {
            alone.push((LabelSet::CSam, r));
        }
    }
    Ok((
        WorldLabels {
            sl,
            labelled_pct,
            labels_alone_ratio: alone,
            c_sam_turned_on_gt_obstacles_pct: turned_share,
            c_sam_turned_masks: turned_masks,
        },
        written,
    ))
}

/// The saved figures of a run in `dir` whose config is `config`, if it finished (a key added to
/// cotnav since takes its default in the saved config).
fn finished_run(dir: &Path, config: &TrainConfig) -> Option<TrainSummary> {
    let text = std::fs::read_to_string(dir.join("config.toml")).ok()?;
    let saved: TrainConfig = crate::config::parse_with_overrides(&text, "config.toml", &[]).ok()?;
    if &saved != config {
        return None;
    }
    serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).ok()?).ok()
}

/// Runs the suite: worlds generated (or reused), labelled, every recipe run trained (a run
/// whose folder holds the figures of the same config on unchanged labels is reused, so a killed
/// suite continues), and `suite.md` / `suite.csv` written.
pub fn run_suite(
    plan: &SuitePlan,
    worlds: &dyn WorldSource,
    progress: &dyn SuiteProgress,
) -> Result<SuiteSummary> {
    if plan.worlds.is_empty() || plan.run_seeds.is_empty() || plan.label_sets.is_empty() {
        return Err(TrainError::Config(
            "the suite needs at least one world, one run seed and one label set".to_string(),
        ));
    }
    if let Some(n) = plan.cross.filter(|&n| n == 0 || n >= plan.worlds.len()) {
        return Err(TrainError::Config(format!(
            "cross {n}: expected to train on 1 to {} of the {} worlds and hold out the rest",
            plan.worlds.len().saturating_sub(1),
            plan.worlds.len()
        )));
    }
    plan.recipe.check()?;
    std::fs::create_dir_all(&plan.out).on_file(&plan.out, "cannot be created")?;
    let cross = plan.cross;
    let per_world = if plan.per_world { plan.worlds.len() } else { 0 };
    let total =
        (per_world + usize::from(cross.is_some())) * plan.label_sets.len() * plan.run_seeds.len();
    let mut summary = SuiteSummary {
        worlds: Vec::new(),
        runs: Vec::new(),
        cross: Vec::new(),
    };
    let mut roots = Vec::new();
    let mut relabelled = Vec::new();
    for world in &plan.worlds {
        let name = world.name();
        progress.world(&name, "generating");
        let dataset = world_dataset(plan, world, worlds)?;
        let (labels, written) = world_labels(plan, &dataset, progress, &name)?;
        summary.worlds.push((name, labels));
        roots.push(dataset.root.clone());
        relabelled.push(written);
    }
    let mut index = 0;
    let mut train_run = |config: &TrainConfig, fresh: bool| -> Result<TrainSummary> {
        index += 1;
        progress.run(&config.name, index, total);
        let dir = config.output_dir.join(&config.name);
        match finished_run(&dir, config).filter(|_| !fresh) {
            Some(result) => Ok(result),
            None => train(config, worlds, RunStart::Replace, &|_, _, _| {}),
        }
    };
    let run_config = |set: LabelSet, seed: u64, name: String| {
        let mut config = plan.recipe.clone();
        config.data.label_set = set;
        config.seed = seed;
        config.output_dir = plan.out.join("runs");
        config.name = name;
        config
    };
    for (w, world) in plan.worlds.iter().enumerate().take(per_world) {
        let name = world.name();
        for &set in &plan.label_sets {
            for &seed in &plan.run_seeds {
                let mut config = run_config(set, seed, format!("{name}-{set}-run{seed}"));
                config.data.dataset = Some(roots[w].clone());
                let result = train_run(&config, relabelled[w].contains(&set))?;
                summary
                    .runs
                    .push(suite_run(&name, set, seed, &result, &result.per_dataset[0]));
                write_tables(plan, &summary)?;
            }
        }
    }
    if let Some(n) = cross {
        for &set in &plan.label_sets {
            for &seed in &plan.run_seeds {
                let mut config = run_config(set, seed, format!("cross{n}-{set}-run{seed}"));
                config.data.datasets = roots[..n].to_vec();
                config.data.test_datasets = roots[n..].to_vec();
                let fresh = relabelled.iter().any(|r| r.contains(&set));
                let result = train_run(&config, fresh)?;
                for (world, figures) in plan.worlds[n..].iter().zip(&result.per_dataset[n..]) {
                    let run = suite_run(&world.name(), set, seed, &result, figures);
                    summary.cross.push(run);
                }
                write_tables(plan, &summary)?;
            }
        }
    }
    write_tables(plan, &summary)?;
    Ok(summary)
}

/// The suite's row of `world`, one of the recordings of a run: the run's steps and time, the
/// world's test figures.
fn suite_run(
    world: &str,
    set: LabelSet,
    seed: u64,
    result: &TrainSummary,
    figures: &DatasetFigures,
) -> SuiteRun {
    SuiteRun {
        world: world.to_string(),
        label_set: set,
        seed,
        steps: result.steps,
        train_seconds: result.train_seconds,
        test_mse_gt: figures.figures.test_mse_gt,
        baseline_mse_gt: figures.figures.baseline_mse_gt,
        test_mse_labels: figures.figures.test_mse_labels,
        terrain: figures.figures.test_mae_per_terrain.clone(),
    }
}

mod tables;

use tables::write_tables;
pub use tables::{median_world, tables};
