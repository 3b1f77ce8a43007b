//! The evaluation suite (`cotnav suite`): one training recipe tried on many synthetic worlds
//! (other seeds, and other looks through variant texture sets or the user's own), several run
//! seeds each, so that a default is chosen by its worst world and not by the one it was
//! developed on. Per world it writes the label figures (SL path accuracy against `gt/`, the
//! labelled shares, C-SAM's turned masks) and per run the test MSE against `gt/`, the mean-COT
//! baseline, their ratio and the MAE per terrain in sun and in shadow; `suite.md` and
//! `suite.csv` summarise them with mean, median and worst.

use crate::confidence::config::ConfidenceConfig;
use crate::confidence::pipeline::ConfidenceSummary;
use crate::config::{LrSchedule, OptimConfig, TrainConfig};
use crate::summary::{DatasetFigures, TrainSummary};
use crate::terrain_error::TerrainRow;
use crate::trainer::train;
use anyhow::{bail, Context, Result};
use cotnav_data::Dataset;
use cotnav_labels::ceiling::labels_alone_ratio;
use cotnav_labels::stats::{GtSummary, LabelStats};
use cotnav_labels::{LabelParams, LabelSet, Labeller, MaskSource};
use cotnav_synth::{Preset, SynthConfig, SynthPlan};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Where a world's surfaces get their look.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldLook {
    /// The built-in procedural textures of the world's seed.
    Procedural,
    /// Variant texture set `n` ([`cotnav_synth::texture::write_variant_set`]).
    Variant(u64),
    /// A folder of the user's `<surface>.png` textures.
    Folder(PathBuf),
}

impl WorldLook {
    /// A short name for folder names and tables.
    pub fn label(&self) -> String {
        match self {
            WorldLook::Procedural => "procedural".into(),
            WorldLook::Variant(n) => format!("variant-{n}"),
            WorldLook::Folder(dir) => format!(
                "textures-{}",
                dir.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ),
        }
    }
}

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

fn world_dataset(plan: &SuitePlan, world: &SuiteWorld, preset: Preset) -> Result<Dataset> {
    let root = plan.out.join("worlds").join(world.name());
    if !root.join("dataset.toml").is_file() {
        let textures = match &world.look {
            WorldLook::Procedural => None,
            WorldLook::Variant(n) => {
                let dir = plan.out.join("textures").join(world.look.label());
                cotnav_synth::texture::write_variant_set(*n, &dir)?;
                Some(dir)
            }
            WorldLook::Folder(dir) => Some(dir.clone()),
        };
        let config = SynthConfig::preset(preset, world.seed);
        SynthPlan::new(&config, textures.as_deref())?.write(&root, true, &|| {})?;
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
    let params = LabelParams::default();
    let labels_dir = dataset.root.join(cotnav_data::dataset::files::LABELS);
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
        let stats_path = labels_dir.join(set.name()).join("stats.json");
        let stats = match LabelStats::read(&stats_path) {
            Ok(stats) if stats.params == params => stats,
            _ => {
                progress.world(name, &format!("labelling {}", set.name()));
                written.push(set);
                labeller.write_set(set, MaskSource::Builtin, false, &|| {})?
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
        let stats_path = labels_dir.join(LabelSet::CSam.name()).join("stats.json");
        let read = || -> Option<ConfidenceSummary> {
            serde_json::from_slice(&std::fs::read(&stats_path).ok()?).ok()
        };
        let fresh = !written.contains(&LabelSet::SlSam);
        let summary = match read() {
            Some(s) if fresh && s.config == plan.confidence => s,
            _ => {
                progress.world(name, "training the autoencoder for c-sam");
                written.push(LabelSet::CSam);
                crate::confidence::pipeline::run(&dataset.root, &plan.confidence, &|_, _, _| {})?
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
pub fn run_suite(plan: &SuitePlan, progress: &dyn SuiteProgress) -> Result<SuiteSummary> {
    if plan.worlds.is_empty() || plan.run_seeds.is_empty() || plan.label_sets.is_empty() {
        bail!("the suite needs at least one world, one run seed and one label set");
    }
    if let Some(n) = plan.cross.filter(|&n| n == 0 || n >= plan.worlds.len()) {
        bail!(
            "cross {n}: expected to train on 1 to {} of the {} worlds and hold out the rest",
            plan.worlds.len().saturating_sub(1),
            plan.worlds.len()
        );
    }
    plan.recipe.check()?;
    let preset: Preset = plan
        .recipe
        .data
        .synthetic_preset
        .parse()
        .map_err(|e: String| anyhow::anyhow!("data.synthetic_preset: {e}"))?;
    std::fs::create_dir_all(&plan.out)
        .with_context(|| format!("{}: cannot be created", plan.out.display()))?;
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
        let dataset = world_dataset(plan, world, preset)?;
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
            None => train(config, false, &|_, _, _| {}),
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

/// Mean, median (the lower middle value) and largest of `values`.
fn spread(values: &[f64]) -> Option<(f64, f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
    Some((
        mean,
        sorted[(sorted.len() - 1) / 2],
        sorted[sorted.len() - 1],
    ))
}

fn show(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// Per world of `worlds`, the ratios of its `runs` on label set `set`.
fn world_ratios<'a>(
    runs: &[SuiteRun],
    worlds: &[&'a str],
    set: LabelSet,
) -> Vec<(&'a str, Vec<f64>)> {
    worlds
        .iter()
        .map(|&name| {
            let ratios = runs
                .iter()
                .filter(|r| r.world == name && r.label_set == set)
                .filter_map(SuiteRun::ratio)
                .collect();
            (name, ratios)
        })
        .collect()
}

/// The world whose worst-run ratio is the median one (the lower middle) among `runs` on `set`.
pub fn median_world<'a>(runs: &[SuiteRun], worlds: &[&'a str], set: LabelSet) -> Option<&'a str> {
    let mut worst: Vec<(&str, f64)> = world_ratios(runs, worlds, set)
        .into_iter()
        .filter_map(|(w, r)| r.iter().copied().reduce(f64::max).map(|m| (w, m)))
        .collect();
    worst.sort_by(|a, b| a.1.total_cmp(&b.1));
    worst.get(worst.len().checked_sub(1)? / 2).map(|(w, _)| *w)
}

/// The markdown of `runs` on `set` over `worlds`: ratio per run seed, worst and mean per world,
/// the median / mean / worst world, and the terrain errors (sun and shadow) of the median world.
fn model_section(plan: &SuitePlan, runs: &[SuiteRun], worlds: &[&str], set: LabelSet) -> String {
    let seeds: Vec<String> = plan.run_seeds.iter().map(|s| format!("run {s}")).collect();
    let mut md = format!(
        "| world | {} | worst | mean | test MSE vs gt (worst run) | baseline | training s (mean) |\n|---|{}---:|---:|---:|---:|---:|\n",
        seeds.join(" | "),
        "---:|".repeat(seeds.len())
    );
    let mut worsts = Vec::new();
    for (name, ratios) in world_ratios(runs, worlds, set) {
        let mine: Vec<&SuiteRun> = runs
            .iter()
            .filter(|x| x.world == name && x.label_set == set)
            .collect();
        let cells: Vec<String> = plan
            .run_seeds
            .iter()
            .map(|s| {
                show(
                    mine.iter().find(|x| x.seed == *s).and_then(|x| x.ratio()),
                    3,
                )
            })
            .collect();
        let worst_run = mine.iter().filter(|x| x.ratio().is_some()).max_by(|a, b| {
            a.ratio()
                .unwrap_or(0.0)
                .total_cmp(&b.ratio().unwrap_or(0.0))
        });
        let worst = ratios.iter().copied().reduce(f64::max);
        worsts.extend(worst);
        let seconds: Vec<f64> = mine.iter().map(|x| x.train_seconds).collect();
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} | {} |\n",
            cells.join(" | "),
            show(worst, 3),
            show(spread(&ratios).map(|s| s.0), 3),
            show(worst_run.and_then(|x| x.test_mse_gt), 4),
            show(worst_run.and_then(|x| x.baseline_mse_gt), 4),
            show(spread(&seconds).map(|s| s.0), 0),
        );
    }
    if let Some((mean, median, worst)) = spread(&worsts) {
        let best = worsts.iter().copied().fold(f64::INFINITY, f64::min);
        md += &format!(
            "\nOver worlds, each by its worst run: median ratio **{median:.3}**, mean {mean:.3}, worst **{worst:.3}**, spread {:.3} (best {best:.3}).\n",
            worst - best
        );
    }
    let Some(world) = median_world(runs, worlds, set) else {
        return md;
    };
    md += &format!(
        "\nPer terrain on the median world ({world}), mean over its runs:\n\n| surface | true COT | MAE | in sun | in shadow | shadow / sun |\n|---|---:|---:|---:|---:|---:|\n"
    );
    let mine: Vec<&SuiteRun> = runs
        .iter()
        .filter(|x| x.world == world && x.label_set == set)
        .collect();
    let mut surfaces: Vec<&str> = Vec::new();
    for row in mine.iter().flat_map(|x| &x.terrain) {
        if !surfaces.contains(&row.surface.as_str()) {
            surfaces.push(&row.surface);
        }
    }
    for surface in surfaces {
        let rows: Vec<&TerrainRow> = mine
            .iter()
            .flat_map(|x| &x.terrain)
            .filter(|t| t.surface == surface)
            .collect();
        let mean = |f: &dyn Fn(&TerrainRow) -> Option<f64>| {
            let v: Vec<f64> = rows.iter().filter_map(|t| f(t)).collect();
            spread(&v).map(|s| s.0)
        };
        let (sun, shadow) = (mean(&|t| t.mae_sun), mean(&|t| t.mae_shadow));
        md += &format!(
            "| {surface} | {} | {} | {} | {} | {} |\n",
            rows[0]
                .true_cot
                .map_or("obstacle".into(), |c| format!("{c:.2}")),
            show(mean(&|t| Some(t.mae)), 4),
            show(sun, 4),
            show(shadow, 4),
            show(sun.zip(shadow).map(|(a, b)| b / a), 2),
        );
    }
    md
}

/// `suite.md` and `suite.csv`.
pub fn tables(plan: &SuitePlan, summary: &SuiteSummary) -> (String, String) {
    let r = &plan.recipe;
    let mut md = format!(
        "# Suite: {} worlds x {} run seeds\n\nRecipe: {} {} at {}x{}, batch {}, {}, lr {}{}, label sets {}; synthetic preset `{}`; worlds of seeds {}.\nEvery figure below is of the run's best validation checkpoint on its own test split; ratio = test MSE vs gt / MSE of predicting the training labels' mean COT.\n\n",
        plan.worlds.len(),
        plan.run_seeds.len(),
        r.model.kind,
        r.model.size,
        r.height,
        r.width,
        r.optim.batch_size,
        r.optim
            .steps
            .map_or(format!("{} epochs", r.optim.epochs), |s| format!("{s} steps")),
        r.optim.lr,
        schedule_words(&r.optim),
        plan.label_sets
            .iter()
            .map(|s| s.name())
            .collect::<Vec<_>>()
            .join(", "),
        r.data.synthetic_preset,
        plan.worlds
            .iter()
            .map(|w| w.seed.to_string())
            .collect::<Vec<_>>()
            .join(", "),
    );
    md += "## Labels per world\n\n| world | SL path px within 0.25 of gt % | SL path median error | labelled % | labels alone: ratio | C-SAM turned px on gt obstacles % | C-SAM turned masks |\n|---|---:|---:|---|---|---:|---:|\n";
    for (name, labels) in &summary.worlds {
        let sl = labels.sl.as_ref();
        md += &format!(
            "| {name} | {} | {} | {} | {} | {} | {} |\n",
            show(sl.and_then(|g| g.path_within_0_25_pct), 1),
            show(sl.and_then(|g| g.path_median_abs_error), 3),
            per_set(&labels.labelled_pct, 1),
            per_set(&labels.labels_alone_ratio, 3),
            show(labels.c_sam_turned_on_gt_obstacles_pct, 1),
            labels
                .c_sam_turned_masks
                .map_or("-".into(), |n| n.to_string()),
        );
    }
    md += "\n\"Labels alone\" is the ratio of a predictor that reproduces the labels exactly where they are known and predicts their mean COT elsewhere, over all of the world's keyframes: a network beats it only by predicting the unlabelled pixels better than the mean.\n";
    let names: Vec<&str> = summary.worlds.iter().map(|(n, _)| n.as_str()).collect();
    for &set in &plan.label_sets {
        if !summary.runs.is_empty() {
            md += &format!("\n## Trained on one world's {set} labels, tested on its test split: test MSE vs gt / baseline\n\n");
            md += &model_section(plan, &summary.runs, &names, set);
        }
        if let Some(n) = plan.cross.filter(|_| !summary.cross.is_empty()) {
            md += &format!(
                "\n## Trained on the {set} labels of {} together, tested on each other world held out whole\n\n",
                names[..n].join(", ")
            );
            md += &model_section(plan, &summary.cross, &names[n..], set);
        }
    }
    let mut csv = String::from(
        "world,training,label_set,run_seed,steps,train_seconds,test_mse_gt,baseline_mse_gt,ratio,test_mse_labels,sl_path_within_0_25_pct,sl_path_median_abs_error,c_sam_turned_on_gt_obstacles_pct,labels_alone_ratio\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let rows = summary
        .runs
        .iter()
        .map(|r| (r, "own"))
        .chain(summary.cross.iter().map(|r| (r, "held-out")));
    for (run, training) in rows {
        let labels = summary
            .worlds
            .iter()
            .find(|(n, _)| n == &run.world)
            .map(|(_, l)| l);
        let sl = labels.and_then(|l| l.sl.as_ref());
        csv += &format!(
            "{},{training},{},{},{},{:.1},{},{},{},{},{},{},{},{}\n",
            run.world,
            run.label_set,
            run.seed,
            run.steps,
            run.train_seconds,
            opt(run.test_mse_gt),
            opt(run.baseline_mse_gt),
            opt(run.ratio()),
            opt(run.test_mse_labels),
            opt(sl.and_then(|g| g.path_within_0_25_pct)),
            opt(sl.and_then(|g| g.path_median_abs_error)),
            opt(labels.and_then(|l| l.c_sam_turned_on_gt_obstacles_pct)),
            opt(labels.and_then(|l| {
                l.labels_alone_ratio
                    .iter()
                    .find(|(s, _)| s == &run.label_set)
                    .map(|(_, r)| *r)
            })),
        );
    }
    (md, csv)
}

/// "sl 15.7, sl-sam 50.2": a figure per label set with `digits` decimals.
fn per_set(figures: &[(LabelSet, f64)], digits: usize) -> String {
    figures
        .iter()
        .map(|(set, v)| format!("{set} {v:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// ", cosine schedule, 20 warm-up steps" and the like; empty for the paper's constant rate.
fn schedule_words(optim: &OptimConfig) -> String {
    let mut words = match optim.schedule {
        LrSchedule::Constant => String::new(),
        LrSchedule::Cosine => ", cosine schedule".into(),
    };
    if optim.warmup_steps > 0 {
        words += &format!(", {} warm-up steps", optim.warmup_steps);
    }
    words
}

fn write_tables(plan: &SuitePlan, summary: &SuiteSummary) -> Result<()> {
    let (md, csv) = tables(plan, summary);
    cotnav_data::atomic::write_file_atomic(&plan.out.join("suite.md"), md.as_bytes())?;
    cotnav_data::atomic::write_file_atomic(&plan.out.join("suite.csv"), csv.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worlds_alternate_procedural_and_textured_looks() {
        let worlds = SuitePlan::worlds(5, 2, &[]);
        let names: Vec<String> = worlds.iter().map(SuiteWorld::name).collect();
        assert_eq!(
            names,
            [
                "seed2-procedural",
                "seed3-variant-1",
                "seed4-procedural",
                "seed5-variant-2",
                "seed6-procedural"
            ]
        );
        let own = SuitePlan::worlds(4, 10, &[PathBuf::from("/t/photos")]);
        assert_eq!(own[1].look, WorldLook::Folder(PathBuf::from("/t/photos")));
        assert_eq!(own[3].name(), "seed13-textures-photos");
    }

    #[test]
    fn the_median_world_is_chosen_by_each_worlds_worst_run() {
        let run = |world: &str, seed, mse| SuiteRun {
            world: world.into(),
            label_set: LabelSet::SlSam,
            seed,
            steps: 1,
            train_seconds: 1.0,
            test_mse_gt: Some(mse),
            baseline_mse_gt: Some(0.1),
            test_mse_labels: None,
            terrain: Vec::new(),
        };
        let labels = WorldLabels {
            sl: None,
            labelled_pct: Vec::new(),
            labels_alone_ratio: vec![(LabelSet::SlSam, 0.25)],
            c_sam_turned_on_gt_obstacles_pct: None,
            c_sam_turned_masks: None,
        };
        let summary = SuiteSummary {
            worlds: ["a", "b", "c"]
                .iter()
                .map(|w| (w.to_string(), labels.clone()))
                .collect(),
            cross: Vec::new(),
            // Worst ratios: a 0.9, b 0.3, c 0.5 (its best run, 0.1, does not count).
            runs: vec![
                run("a", 1, 0.09),
                run("a", 2, 0.02),
                run("b", 1, 0.03),
                run("b", 2, 0.03),
                run("c", 1, 0.01),
                run("c", 2, 0.05),
            ],
        };
        assert_eq!(
            median_world(&summary.runs, &["a", "b", "c"], LabelSet::SlSam),
            Some("c")
        );
        let plan = SuitePlan {
            recipe: TrainConfig::default(),
            worlds: SuitePlan::worlds(3, 2, &[]),
            run_seeds: vec![1, 2],
            label_sets: vec![LabelSet::SlSam],
            confidence: ConfidenceConfig::default(),
            c_sam: false,
            per_world: true,
            cross: None,
            out: PathBuf::from("unused"),
        };
        let (md, csv) = tables(&plan, &summary);
        assert!(
            md.contains("median ratio **0.500**, mean 0.567, worst **0.900**"),
            "{md}"
        );
        assert!(md.contains("| a | 0.900 | 0.200 | 0.900 | 0.550 |"), "{md}");
        assert_eq!(csv.lines().count(), 7);
        assert!(csv.contains("\nc,own,sl-sam,2,1,1.0,0.050000,0.100000,0.500000,"));
        assert!(
            csv.lines().skip(1).all(|l| l.ends_with(",0.250000")),
            "{csv}"
        );
        assert!(
            md.contains("| a | - | - |  | sl-sam 0.250 | - | - |"),
            "{md}"
        );
    }
}
