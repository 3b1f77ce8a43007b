//! `suite.md` and `suite.csv`: per world the labels' figures and each run's ratio, per label set
//! the median, mean, worst and spread over worlds (each world by its worst run), and the
//! per-terrain table of the median world.

use super::{SuitePlan, SuiteRun, SuiteSummary};
use crate::config::{LrSchedule, OptimConfig, TrainConfig};
use crate::error::Result;
use crate::loss::CotLoss;
use crate::terrain_error::TerrainRow;
use cotnav_labels::LabelSet;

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
        "\nPer terrain on the median world ({world}), mean over its runs:\n\n| surface | true COT | MAE | in sun | in shadow | shadow / sun | in sun where the shadows are | shadow / sun there | the shadows unshadowed | shadow / unshadowed | predicted in sun | predicted in shadow | predicted there unshadowed |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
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
        let (sun_there, shadow_there) = (
            mean(&|t| t.mae_sun_matched),
            mean(&|t| t.mae_shadow_matched),
        );
        let unshadowed = mean(&|t| t.mae_shadow_unshadowed);
        md += &format!(
            "| {surface} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            rows[0]
                .true_cot
                .map_or("obstacle".into(), |c| format!("{c:.2}")),
            show(mean(&|t| Some(t.mae)), 4),
            show(sun, 4),
            show(shadow, 4),
            show(sun.zip(shadow).map(|(a, b)| b / a), 2),
            show(sun_there, 4),
            show(sun_there.zip(shadow_there).map(|(a, b)| b / a), 2),
            show(unshadowed, 4),
            show(unshadowed.zip(shadow).map(|(a, b)| b / a), 2),
            show(mean(&|t| t.predicted_sun), 2),
            show(mean(&|t| t.predicted_shadow), 2),
            show(mean(&|t| t.predicted_shadow_unshadowed), 2),
        );
    }
    md
}

/// `suite.md` and `suite.csv`.
pub fn tables(plan: &SuitePlan, summary: &SuiteSummary) -> (String, String) {
    let r = &plan.recipe;
    let mut md = format!(
        "# Suite: {} worlds x {} run seeds\n\nRecipe: {} {} at {}x{}, batch {}, {}, lr {}{}, label sets {}; synthetic preset `{}`; worlds of seeds {}.\n{}Every figure below is of the run's best validation checkpoint on its own test split; ratio = test MSE vs gt / MSE of predicting the training labels' mean COT.\n\n",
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
        optim_words(&r.optim),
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
        changed_settings(r),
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

/// The keys under `prefix` whose value in `table` differs from `defaults`, as `key = value`
/// (TOML), nested tables followed down; a key the defaults set and `table` leaves out as
/// `key unset`.
fn changed_keys(prefix: &str, table: &toml::Table, defaults: &toml::Table) -> Vec<String> {
    let mut changed: Vec<String> = table
        .iter()
        .flat_map(|(key, value)| {
            let name = format!("{prefix}.{key}");
            match (value, defaults.get(key)) {
                (toml::Value::Table(inner), Some(toml::Value::Table(default))) => {
                    changed_keys(&name, inner, default)
                }
                (value, Some(default)) if value == default => Vec::new(),
                (value, _) => vec![format!("{name} = {value}")],
            }
        })
        .collect();
    changed.extend(
        defaults
            .keys()
            .filter(|key| !table.contains_key(*key))
            .map(|key| format!("{prefix}.{key} unset")),
    );
    changed
}

/// The recipe's settings of augmentation, network and labels that are not the defaults of
/// [`TrainConfig`] (`model.kind` and `model.size` are named beside them), so a suite says what
/// it tried: "" when there are none.
fn changed_settings(recipe: &TrainConfig) -> String {
    let defaults = TrainConfig::default();
    let table = |c: &TrainConfig| toml::Table::try_from(c).expect("a config is a TOML table");
    let (ours, theirs) = (table(recipe), table(&defaults));
    let section = |name: &str| -> Vec<String> {
        match (ours.get(name), theirs.get(name)) {
            (Some(toml::Value::Table(a)), Some(toml::Value::Table(b))) => changed_keys(name, a, b),
            _ => Vec::new(),
        }
    };
    let changed: Vec<String> = ["augment", "model", "labels"]
        .into_iter()
        .flat_map(section)
        .filter(|k| !k.starts_with("model.kind ") && !k.starts_with("model.size "))
        .collect();
    if changed.is_empty() {
        String::new()
    } else {
        format!("Set apart from the defaults: `{}`.\n", changed.join("`, `"))
    }
}

/// ", cosine schedule, 20 warm-up steps, masked MSE" and the like; empty for the paper's
/// constant rate and masked MAE.
fn optim_words(optim: &OptimConfig) -> String {
    let mut words = match optim.schedule {
        LrSchedule::Constant => String::new(),
        LrSchedule::Cosine => ", cosine schedule".into(),
    };
    if optim.warmup_steps > 0 {
        words += &format!(", {} warm-up steps", optim.warmup_steps);
    }
    if optim.loss == CotLoss::Mse {
        words += ", masked MSE";
    }
    words
}

pub(super) fn write_tables(plan: &SuitePlan, summary: &SuiteSummary) -> Result<()> {
    let (md, csv) = tables(plan, summary);
    cotnav_data::atomic::write_file_atomic(&plan.out.join("suite.md"), md.as_bytes())?;
    cotnav_data::atomic::write_file_atomic(&plan.out.join("suite.csv"), csv.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::confidence::config::ConfidenceConfig;
    use crate::suite::{SuiteWorld, WorldLabels};
    use cotnav_data::worlds::WorldLook;
    use std::path::PathBuf;

    #[test]
    fn the_recipe_line_names_every_setting_apart_from_the_defaults() {
        let mut recipe = TrainConfig::default();
        assert_eq!(changed_settings(&recipe), "");
        recipe.model.size = cotnav_model::ModelSize::Small;
        recipe.optim.epochs = 8;
        assert_eq!(changed_settings(&recipe), "", "named elsewhere in the line");
        recipe.labels.felzenszwalb.colour =
            cotnav_labels::masks::felzenszwalb::SegmentColour::LogRgb;
        recipe.augment.shadow.p = 0.5;
        recipe.labels.far_field_m = Some(20.0);
        assert_eq!(
            changed_settings(&recipe),
            "Set apart from the defaults: `augment.shadow.p = 0.5`, `labels.far_field_m = 20.0`, \
             `labels.felzenszwalb.colour = \"log-rgb\"`.\n"
        );
    }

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

    #[test]
    fn the_recipe_line_names_the_schedule_and_a_loss_other_than_the_papers() {
        let mut optim = OptimConfig::default();
        assert_eq!(optim_words(&optim), "");
        optim.schedule = LrSchedule::Cosine;
        optim.warmup_steps = 10;
        optim.loss = CotLoss::Mse;
        assert_eq!(
            optim_words(&optim),
            ", cosine schedule, 10 warm-up steps, masked MSE"
        );
    }
}
