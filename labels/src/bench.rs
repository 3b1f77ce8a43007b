//! The figure of `cotnav bench label`: keyframes/s of writing one label set of a dataset, with
//! the once-per-dataset setup (path COT, ribbon, cloud index) timed apart.

use crate::stats::LabelStats;
use crate::{LabelParams, LabelSet, Labeller, MaskSource, Result};
use cotnav_data::atomic::Existing;
use cotnav_data::Dataset;
use std::time::Instant;

/// Times of labelling one dataset.
#[derive(Debug, Clone)]
pub struct LabelTimes {
    /// Seconds of [`Labeller::new`]: path COT, ribbon and cloud index, once per dataset.
    pub setup_s: f64,
    /// Seconds of writing the set (every keyframe).
    pub label_s: f64,
    /// The set's figures.
    pub stats: LabelStats,
}

/// Writes `set` of `dataset` (replacing one cotnav wrote) with the default parameters and masks from `source`,
/// timed.
pub fn time_labelling(dataset: &Dataset, set: LabelSet, source: MaskSource) -> Result<LabelTimes> {
    let started = Instant::now();
    let labeller = Labeller::new(dataset, LabelParams::default())?;
    let setup_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let stats = labeller.write_set(set, source, false, Existing::Replace, &|| {})?;
    Ok(LabelTimes {
        setup_s,
        label_s: started.elapsed().as_secs_f64(),
        stats,
    })
}
