//! `cotnav map`: the global BEV COT map of a dataset (paper §III-G) from a trained run's
//! predictions, a label set or the ground truth.

use anyhow::{bail, Context, Result};
use cotnav_data::atomic::Existing;
use cotnav_data::Dataset;
use cotnav_labels::path_cot::driven_cot_by_mode;
use cotnav_labels::stats::LabelStats;
use cotnav_labels::LabelSet;
use cotnav_map::build::{map_dataset, map_from_pngs};
use cotnav_map::cot_map::CotMap;
use cotnav_map::map_files::write_modes;
use cotnav_map::true_raster::{accuracy, read, read_mode};
use cotnav_train::checkpoint::trained_network;
use cotnav_train::predict::predict_keyframes;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// The COT a network's output saturates at (non-traversable), the map's for a run.
pub const NETWORK_NON_TRAVERSABLE: f64 = 2.0;

/// Arguments of `cotnav map`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder.
    dataset: PathBuf,
    /// COT from this trained run's predictions.
    #[arg(long, conflicts_with_all = ["labels", "gt"])]
    run: Option<PathBuf>,
    /// COT from this label set (labels/<SET>/).
    #[arg(long, conflicts_with = "gt")]
    labels: Option<LabelSet>,
    /// COT from the synthetic world's ground truth (gt/).
    #[arg(long)]
    gt: bool,
    /// Cell size in metres.
    #[arg(long, default_value_t = 0.1)]
    resolution: f64,
    /// Output folder (cot.npy, map.json, cot.png), written whole: a plan of an older map there
    /// goes with it.
    #[arg(long)]
    out: PathBuf,
    /// Replace an existing map folder that cotnav wrote.
    #[arg(long)]
    force: bool,
}

/// Runs `cotnav map`.
pub fn run(args: Args) -> Result<()> {
    if !(args.resolution.is_finite() && args.resolution > 0.0) {
        bail!(
            "--resolution {}; expected a positive number of metres",
            args.resolution
        );
    }
    let dataset = Dataset::open(&args.dataset)?;
    let bar = ProgressBar::new(dataset.keyframes.len() as u64).with_style(
        ProgressStyle::with_template("mapping [{bar:30}] {pos}/{len} keyframes, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let progress = |done: usize| bar.set_position(done as u64);
    let (mut maps, modes, source, non_traversable) = if let Some(run) = &args.run {
        let trained = trained_network(run, &[])?;
        let device = trained.config.device()?;
        let modes = trained.config.model.modes.clone();
        if !modes.is_empty() && modes != dataset.spec.mode_names() {
            bail!(
                "{}: the run predicts modes {:?}, the dataset has {:?}",
                run.display(),
                modes,
                dataset.spec.mode_names()
            );
        }
        // One layer per mode, each from its COT channel (the network runs once per mode).
        let maps = (0..modes.len().max(1))
            .map(|mode| {
                bar.set_position(0);
                let mut predict =
                    |chunk: &[usize]| predict_keyframes(&trained, &dataset, chunk, mode, &device);
                map_dataset(&dataset, args.resolution, &mut predict, &progress)
            })
            .collect::<cotnav_data::error::Result<Vec<_>>>()?;
        (
            maps,
            modes,
            format!("run {}", run.display()),
            NETWORK_NON_TRAVERSABLE,
        )
    } else {
        let dir = match (args.labels, args.gt) {
            (Some(set), _) => cotnav_train::samples::label_set_dir(&dataset, set)?,
            (None, true) => dataset.root.join(cotnav_data::dataset::files::GT),
            (None, false) => bail!("give one of --run DIR, --labels SET or --gt"),
        };
        if !dir.is_dir() {
            bail!(
                "{}: no such folder (--gt needs a synthetic world)",
                dir.display()
            );
        }
        // A dataset of several modes: a layer per mode, from each mode's folder.
        let modes = dataset.spec.mode_names();
        let dirs = match (modes.len() > 1, args.gt) {
            (false, _) => vec![dir.clone()],
            (true, true) => cotnav_train::samples::mode_gt_dirs(&dataset),
            (true, false) => cotnav_train::samples::mode_label_dirs(&dataset, &dir),
        };
        let maps = dirs
            .iter()
            .map(|d| {
                bar.set_position(0);
                map_from_pngs(&dataset, d, args.resolution, &progress)
            })
            .collect::<cotnav_data::error::Result<Vec<_>>>()?;
        let source = match &args.labels {
            Some(set) => format!("labels/{set}"),
            None => "gt".into(),
        };
        let modes = if modes.len() > 1 { modes } else { Vec::new() };
        (maps, modes, source, non_traversable_cot(&dir))
    };
    bar.finish_and_clear();
    // Each layer gets the path driven in its mode (a single-mode map: the whole path).
    let driven = driven_cot_by_mode(&dataset, &cotnav_labels::LabelParams::default().path)?;
    let multimodal = !modes.is_empty();
    for (m, map) in maps.iter_mut().enumerate() {
        let in_mode: Vec<([f64; 2], f64)> = driven
            .iter()
            .filter(|d| !multimodal || d.2 == m)
            .map(|&(xy, cot, _)| (xy, cot))
            .collect();
        map.mark_driven(&in_mode, dataset.spec.robot.width_m / 2.0);
    }
    let world = dataset.root.join(cotnav_data::dataset::files::WORLD);
    let mut truths = Vec::new();
    if world.join("cot.npy").is_file() {
        for (m, map) in maps.iter().enumerate() {
            let raster = match modes.get(m) {
                Some(mode) => read_mode(&world, mode)?,
                None => read(&world)?,
            };
            if (raster.resolution - args.resolution).abs() < 1e-9 {
                truths.push(accuracy(map, &raster));
            }
        }
    }
    let layers: Vec<&CotMap> = maps.iter().collect();
    let info = write_modes(
        &args.out,
        Existing::from_force(args.force),
        &layers,
        &modes,
        dataset.spec.modes.switch_energy_m,
        &source,
        dataset.keyframes.len(),
        non_traversable,
        truths.first().copied(),
    )?;
    for (mode, t) in modes.iter().zip(&truths).skip(1) {
        println!(
            "  mode {mode}: against world/cot_{mode}.npy: MAE {:.4} over {} cells, {:.1} % within 0.1",
            t.mae, t.compared_cells, t.within_0_1_pct
        );
    }
    let truth = truths.first().copied();
    let against = truth.map_or(String::new(), |t| {
        format!(
            "; against the true raster: MAE {:.4} over {} cells ({:.1} % of the world), {:.1} % within 0.1",
            t.mae, t.compared_cells, t.coverage_pct, t.within_0_1_pct
        )
    });
    println!(
        "wrote {}: {} x {} cells of {} m from {} ({} keyframes), {} observed{against}",
        args.out.display(),
        info.cols,
        info.rows,
        info.resolution_m,
        source,
        info.keyframes,
        info.observed_cells
    );
    Ok(())
}

/// The non-traversable COT of a label set (its stats.json params), else 2.0 (`gt/`).
fn non_traversable_cot(dir: &Path) -> f64 {
    LabelStats::read(&dir.join(cotnav_data::dataset::files::LABEL_STATS))
        .map_or(2.0, |s| s.params.non_traversable_cot)
}

/// Parses "x,y" in metres.
pub fn point(text: &str) -> Result<(f64, f64)> {
    let parse = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let (x, y) = text
        .split_once(',')
        .and_then(|(x, y)| Some((parse(x)?, parse(y)?)))
        .with_context(|| format!("`{text}`: expected x,y in metres"))?;
    Ok((x, y))
}
