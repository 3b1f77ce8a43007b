//! `cotnav label`: writes a self-supervised label set of a dataset.

use anyhow::{Context, Result};
use cotnav_cli::keys::keys_help;
use cotnav_data::atomic::Existing;
use cotnav_data::dataset::files;
use cotnav_data::Dataset;
use cotnav_labels::stats::LabelStats;
use cotnav_labels::{LabelParams, LabelSet, Labeller, MaskSource};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Arguments of `cotnav label`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder.
    dir: PathBuf,
    /// Label set: sl, sl-sam or un-sam.
    #[arg(long, default_value = "sl")]
    set: LabelSet,
    /// Masks for the extension: sam (masks/ folder) or builtin (default: sam if masks/ exists).
    #[arg(long)]
    masks: Option<MaskSource>,
    /// Write overlays like the paper's Fig. 5 to labels/<set>/preview/.
    #[arg(long)]
    preview: bool,
    /// Draw every part of the trajectory in view, not only the stretch around each keyframe.
    #[arg(long)]
    all_visible_path: bool,
    /// TOML file of label parameters; `--help` lists every key.
    #[arg(long, long_help = keys_help("TOML file of label parameters.", &LabelParams::default()))]
    params: Option<PathBuf>,
    /// Replace an existing labels/<set>/ that cotnav wrote.
    #[arg(long)]
    force: bool,
}

/// Reads label parameters from a TOML file, or the defaults.
pub fn params(path: Option<&Path>) -> Result<LabelParams> {
    match path {
        None => Ok(LabelParams::default()),
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
            toml::from_str(&text)
                .with_context(|| format!("{}: expected label parameters", path.display()))
        }
    }
}

/// The mask source to use: the one asked for, else SAM when the dataset has masks.
pub fn mask_source(dataset: &Dataset, asked: Option<MaskSource>) -> MaskSource {
    asked.unwrap_or(if dataset.root.join(files::MASKS).is_dir() {
        MaskSource::Sam
    } else {
        MaskSource::Builtin
    })
}

/// Labels `dataset` with a progress bar.
pub fn label(
    labeller: &Labeller<'_>,
    set: LabelSet,
    source: MaskSource,
    preview: bool,
    existing: Existing,
) -> Result<LabelStats> {
    let bar = ProgressBar::new(labeller.dataset.keyframes.len() as u64).with_style(
        ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} keyframes, {per_sec}, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message(format!("labelling {}", set.name()));
    let stats = labeller.write_set(set, source, preview, existing, &|| bar.inc(1))?;
    bar.finish_and_clear();
    Ok(stats)
}

/// Runs `cotnav label`.
pub fn run(args: Args) -> Result<()> {
    let dataset = Dataset::open(&args.dir)?;
    let mut params = params(args.params.as_deref())?;
    params.all_visible_path |= args.all_visible_path;
    let source = mask_source(&dataset, args.masks);
    let labeller = Labeller::new(&dataset, params)?;
    let existing = Existing::from_force(args.force);
    let stats = label(&labeller, args.set, source, args.preview, existing)?;
    println!(
        "wrote {}: {} keyframes, {:.2}% labelled ({:.2}% traversable, {:.2}% non-traversable){}",
        labeller.set_dir(args.set).display(),
        stats.keyframes,
        stats.labelled_pct,
        stats.traversable_pct,
        stats.non_traversable_pct,
        match stats.masks {
            Some(MaskSource::Sam) => ", masks from SAM",
            Some(MaskSource::Builtin) => ", masks from the built-in segmenter",
            None => "",
        }
    );
    if let Some(gt) = &stats.ground_truth {
        let pct = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}%"));
        println!(
            "against gt/: path median |error| {}, {} within 0.25 COT ({} pixels); non-traversable on gt obstacles {}",
            gt.path_median_abs_error.map_or("-".into(), |v| format!("{v:.3}")),
            pct(gt.path_within_0_25_pct),
            gt.path_pixels,
            pct(gt.non_traversable_on_obstacles_pct)
        );
    }
    for mode in &stats.modes {
        let against = mode.ground_truth.as_ref().map_or(String::new(), |gt| {
            format!(
                "; against its gt: path median |error| {}, {} within 0.25 COT",
                gt.path_median_abs_error
                    .map_or("-".into(), |v| format!("{v:.3}")),
                gt.path_within_0_25_pct
                    .map_or("-".into(), |v| format!("{v:.1}%"))
            )
        });
        println!(
            "  mode {}: {:.2}% labelled ({:.2}% traversable){against}",
            mode.mode, mode.labelled_pct, mode.traversable_pct
        );
    }
    Ok(())
}
