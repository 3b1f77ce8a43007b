//! The ablation sweep (paper Table II): the four label sets SL, SL-SAM, UN-SAM and C-SAM of one
//! dataset, each chosen model trained on each, all evaluated on the same test split against
//! `gt/` where the dataset has it (else against the C-SAM labels), written as `ablation.md` and
//! `ablation.csv` beside the runs.

use crate::confidence::config::ConfidenceConfig;
use crate::config::{ModelConfig, TrainConfig};
use crate::error::{OnFile, Result, TrainError};
use crate::evaluate::evaluate_run;
use crate::samples::label_set_dir;
use crate::sources::{labels_current, run_dataset};
use crate::trainer::{train, RunStart};
use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::worlds::WorldSource;
use cotnav_labels::{LabelSet, Labeller, MaskSource};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The sweep's config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AblationConfig {
    /// Sweep name: its folder is `output_dir/name`.
    pub name: String,
    /// Parent folder.
    pub output_dir: PathBuf,
    /// Label sets, in table order.
    pub sets: Vec<LabelSet>,
    /// Masks for SL-SAM and UN-SAM (and so C-SAM): sam or builtin.
    pub masks: MaskSource,
    /// Models, one table column each.
    pub models: Vec<ModelConfig>,
    /// Training config of every run (its `data.label_set`, `model`, `name` and `output_dir` are
    /// set by the sweep).
    pub train: TrainConfig,
    /// Confidence extension config for C-SAM.
    pub confidence: ConfidenceConfig,
}

impl Default for AblationConfig {
    fn default() -> Self {
        AblationConfig {
            name: "ablation".into(),
            output_dir: PathBuf::from("runs"),
            sets: LabelSet::ALL.to_vec(),
            masks: MaskSource::Builtin,
            models: vec![ModelConfig::default()],
            train: TrainConfig::default(),
            confidence: ConfidenceConfig::default(),
        }
    }
}

impl AblationConfig {
    /// Reads and checks a sweep config.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).on_file(path, "cannot be read")?;
        let config: AblationConfig = toml::from_str(&text).map_err(|e| {
            TrainError::Config(format!("{}: {}", path.display(), e.message().trim()))
        })?;
        if config.models.is_empty() || config.sets.is_empty() {
            return Err(TrainError::Config(format!(
                "{}: expected at least one model and one label set",
                path.display()
            )));
        }
        for model in &config.models {
            let mut probe = config.train.clone();
            probe.model = model.clone();
            probe
                .check()
                .map_err(|e| TrainError::Config(format!("{}: models: {e}", path.display())))?;
        }
        config.train.check()?;
        Ok(config)
    }
}

/// One cell of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationCell {
    /// Label set.
    pub set: LabelSet,
    /// Model column (`kind size`).
    pub model: String,
    /// Test MSE (against gt, or the C-SAM labels).
    pub mse: Option<f64>,
    /// Run folder.
    pub run: PathBuf,
}

/// What the sweep measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationSummary {
    /// What the MSE is against: `gt` or `c-sam labels`.
    pub metric: String,
    /// Labelled share of each set (mean over keyframes).
    pub labelled_pct: Vec<(LabelSet, f64)>,
    /// Every cell.
    pub cells: Vec<AblationCell>,
}

/// The labelled share every label set's `stats.json` holds (C-SAM's is the confidence
/// summary, the others [`cotnav_labels::stats::LabelStats`]).
#[derive(Deserialize)]
struct Labelled {
    labelled_pct: f64,
}

fn labelled_pct(dataset: &cotnav_data::Dataset, set: LabelSet) -> Result<f64> {
    let path = label_set_dir(dataset, set)?.join(cotnav_data::dataset::files::LABEL_STATS);
    let bytes = std::fs::read(&path).on_file(&path, "cannot be read")?;
    let stats: Labelled =
        serde_json::from_slice(&bytes).on_file(&path, "expected a label set's stats.json")?;
    Ok(stats.labelled_pct)
}

/// Runs the sweep (on the synthetic world `worlds` writes where the config names no dataset);
/// `on_run(set, model)` is called before each training. The sweep's folder (`runs/` and the
/// tables) is written in a staged folder and committed whole at the end, replacing an older
/// sweep of the same name only under [`Existing::Replace`]; the labels it makes go into the
/// dataset as each is done.
pub fn ablate(
    config: &AblationConfig,
    worlds: &dyn WorldSource,
    existing: Existing,
    on_run: &dyn Fn(LabelSet, &str),
) -> Result<AblationSummary> {
    let root = config.output_dir.join(&config.name);
    std::fs::create_dir_all(&config.output_dir).on_file(&config.output_dir, "cannot be created")?;
    let staged = StagedDir::create(&root, existing, "cotnav ablate")?;
    let mut base = config.train.clone();
    base.data.label_set = LabelSet::Sl;
    let dataset = run_dataset(&base, worlds)?;
    let masks = config.masks;
    let labeller = Labeller::new(&dataset, config.train.labels.clone())?;
    // C-SAM extends SL-SAM, so SL-SAM is made whenever C-SAM is asked for.
    let c_sam = config.sets.contains(&LabelSet::CSam);
    for set in [LabelSet::Sl, LabelSet::SlSam, LabelSet::UnSam] {
        let wanted = config.sets.contains(&set) || (set == LabelSet::SlSam && c_sam);
        if wanted && !labels_current(&config.train, &dataset, set) {
            labeller.write_set(set, masks, false, Existing::Replace, &|| {})?;
        }
    }
    if c_sam && label_set_dir(&dataset, LabelSet::CSam).is_err() {
        let mut confidence = config.confidence.clone();
        confidence.masks = Some(config.masks);
        crate::confidence::pipeline::run(
            &dataset.root,
            &confidence,
            crate::confidence::pipeline::Outputs {
                existing: Existing::Replace,
                preview: false,
            },
            &|_, _, _| {},
        )?;
    }
    let has_gt = dataset
        .keyframes
        .first()
        .is_some_and(|k| dataset.gt_path(k).is_file());
    let mut cells = Vec::new();
    for &set in &config.sets {
        for model in &config.models {
            let column = format!("{} {}", model.kind, model.size);
            on_run(set, &column);
            let mut run = config.train.clone();
            run.data.label_set = set;
            run.data.dataset = Some(dataset.root.clone());
            run.model = model.clone();
            run.output_dir = staged.path().join("runs");
            run.name = format!("{set}-{}-{}", model.kind, model.size);
            let summary = train(&run, worlds, RunStart::New, &|_, _, _| {})?;
            let run_dir = run.output_dir.join(&run.name);
            // The run's config.toml names the folder it will live in once the sweep commits.
            let recorded = TrainConfig {
                output_dir: root.join("runs"),
                ..run.clone()
            };
            cotnav_data::atomic::write_file_atomic(
                &run_dir.join("config.toml"),
                recorded.to_toml()?.as_bytes(),
            )?;
            let mse = if has_gt {
                summary.figures.test_mse_gt
            } else {
                evaluate_run(
                    &run_dir,
                    None,
                    &["data.label_set=c-sam".to_string()],
                    worlds,
                )?
                .mse_labels
            };
            cells.push(AblationCell {
                set,
                model: column,
                mse,
                run: root.join("runs").join(&run.name),
            });
        }
    }
    let labelled = config
        .sets
        .iter()
        .map(|&s| Ok((s, labelled_pct(&dataset, s)?)))
        .collect::<Result<Vec<_>>>()?;
    let summary = AblationSummary {
        metric: if has_gt { "gt" } else { "c-sam labels" }.into(),
        labelled_pct: labelled,
        cells,
    };
    let (markdown, csv) = tables(config, &summary);
    let dir = staged.path();
    cotnav_data::atomic::write_file_atomic(&dir.join("ablation.md"), markdown.as_bytes())?;
    cotnav_data::atomic::write_file_atomic(&dir.join("ablation.csv"), csv.as_bytes())?;
    staged.commit()?;
    Ok(summary)
}

/// `ablation.md` and `ablation.csv`: a row per label set, its labelled share, a column per model.
pub fn tables(config: &AblationConfig, summary: &AblationSummary) -> (String, String) {
    let columns: Vec<String> = config
        .models
        .iter()
        .map(|m| format!("{} {}", m.kind, m.size))
        .collect();
    let cell = |set: LabelSet, column: &str| {
        summary
            .cells
            .iter()
            .find(|c| c.set == set && c.model == column)
            .and_then(|c| c.mse)
    };
    let mut md = format!(
        "# Ablation `{}` (paper Table II)\n\nTest-split MSE against {} ({}x{} inputs, {} label-set runs per model, seed {}, dataset `{}`).\n\n| labels | labelled % | {} |\n|---|---:|{}\n",
        config.name,
        summary.metric,
        config.train.height,
        config.train.width,
        config.sets.len(),
        config.train.seed,
        config
            .train
            .data
            .dataset
            .as_ref()
            .map_or(format!("synthetic {} seed {}", config.train.data.synthetic_preset, config.train.data.synthetic_seed), |d| d.display().to_string()),
        columns.join(" | "),
        "---:|".repeat(columns.len()),
    );
    let mut csv = format!(
        "labels,labelled_pct,{}\n",
        columns
            .iter()
            .map(|c| format!("mse_{}", c.replace(' ', "_")))
            .collect::<Vec<_>>()
            .join(",")
    );
    for &(set, pct) in &summary.labelled_pct {
        let values: Vec<Option<f64>> = columns.iter().map(|c| cell(set, c)).collect();
        md += &format!(
            "| {} | {pct:.1} | {} |\n",
            set.name().to_uppercase(),
            values
                .iter()
                .map(|v| v.map_or("-".into(), |v| format!("{v:.4}")))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        csv += &format!(
            "{set},{pct:.3},{}\n",
            values
                .iter()
                .map(|v| v.map_or(String::new(), |v| format!("{v:.6}")))
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    (md, csv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_sweep_configs_parse() {
        let configs = std::env::var_os("CARGO_MANIFEST_DIR")
            .map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
            .join("../configs");
        let demo = AblationConfig::read(&configs.join("ablation-demo.toml")).unwrap();
        assert_eq!(demo.sets.len(), 4);
        assert_eq!((demo.train.height, demo.train.width), (96, 160));
        let text = std::fs::read_to_string(configs.join("ablation-paper.toml")).unwrap();
        let paper: AblationConfig = toml::from_str(&text).unwrap();
        // Table I's four networks, in its order, each at the paper's size.
        let kinds: Vec<_> = paper.models.iter().map(|m| m.kind).collect();
        assert_eq!(kinds, cotnav_model::ModelKind::COT_NETWORKS);
        assert!(paper
            .models
            .iter()
            .all(|m| m.size == cotnav_model::ModelSize::Paper));
        assert_eq!((paper.train.height, paper.train.width), (480, 640));
    }
}
