//! The figure of `cotnav bench label`: keyframes/s of writing one label set of a dataset, with
//! the once-per-dataset setup (path COT, ribbon, cloud index) timed apart.

use crate::stats::LabelStats;
use crate::{LabelParams, LabelSet, Labeller, MaskSource, Result};
use cotnav_data::atomic::Existing;
use cotnav_data::timing::{repeat, Timing};
use cotnav_data::Dataset;

/// Times of labelling one dataset.
#[derive(Debug, Clone)]
pub struct LabelTimes {
    /// [`Labeller::new`]: path COT, ribbon and cloud index, once per dataset.
    pub setup: Timing,
    /// Writing the set (every keyframe).
    pub label: Timing,
    /// The set's figures.
    pub stats: LabelStats,
}

/// Writes `set` of `dataset` (replacing one cotnav wrote) with the default parameters and masks
/// from `source`: the setup and the writing each timed `runs` times after a warm-up run.
pub fn time_labelling(
    dataset: &Dataset,
    set: LabelSet,
    source: MaskSource,
    runs: usize,
) -> Result<LabelTimes> {
    let (setup, labeller) = repeat(1, runs, || Labeller::new(dataset, LabelParams::default()))?;
    let (label, stats) = repeat(1, runs, || {
        labeller.write_set(set, source, false, Existing::Replace, &|| {})
    })?;
    Ok(LabelTimes {
        setup,
        label,
        stats,
    })
}
