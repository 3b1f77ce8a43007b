//! `labels/<set>/stats.json`: how much of the dataset a label set covers (the paper's
//! "% labelled" column of Table II), overall and per keyframe.

use super::extend::KeyframeLabels;
use super::{LabelParams, LabelSet, MaskSource};
use crate::atomic::write_file_atomic;
use crate::error::{DataError, Result};
use serde::Serialize;
use std::path::Path;

/// Coverage of one keyframe, in percent of its pixels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyframeStats {
    /// Keyframe id.
    pub id: u32,
    /// Labelled pixels.
    pub labelled_pct: f64,
    /// Traversable (path COT) pixels.
    pub traversable_pct: f64,
    /// Non-traversable pixels.
    pub non_traversable_pct: f64,
}

impl KeyframeStats {
    /// The coverage of `labels`.
    pub fn of(id: u32, labels: &KeyframeLabels) -> Self {
        let (l, t, n) = labels.shares();
        KeyframeStats {
            id,
            labelled_pct: 100.0 * l,
            traversable_pct: 100.0 * t,
            non_traversable_pct: 100.0 * n,
        }
    }
}

/// Coverage of a label set over the dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelStats {
    /// The set.
    pub set: LabelSet,
    /// Mask source of the extension, if any.
    pub masks: Option<MaskSource>,
    /// Number of keyframes.
    pub keyframes: usize,
    /// Labelled pixels, percent of all pixels.
    pub labelled_pct: f64,
    /// Traversable pixels, percent.
    pub traversable_pct: f64,
    /// Non-traversable pixels, percent.
    pub non_traversable_pct: f64,
    /// Trajectory samples with a path COT, percent.
    pub path_cot_coverage_pct: f64,
    /// Parameters used.
    pub params: LabelParams,
    /// Per keyframe, in keyframe order.
    pub per_keyframe: Vec<KeyframeStats>,
}

impl LabelStats {
    /// Totals of per-keyframe figures (all keyframes have the same size).
    pub fn new(
        set: LabelSet,
        masks: Option<MaskSource>,
        per_keyframe: Vec<KeyframeStats>,
        path_coverage: f64,
        params: &LabelParams,
    ) -> Self {
        let n = per_keyframe.len().max(1) as f64;
        let mean = |f: fn(&KeyframeStats) -> f64| per_keyframe.iter().map(f).sum::<f64>() / n;
        LabelStats {
            set,
            masks,
            keyframes: per_keyframe.len(),
            labelled_pct: mean(|k| k.labelled_pct),
            traversable_pct: mean(|k| k.traversable_pct),
            non_traversable_pct: mean(|k| k.non_traversable_pct),
            path_cot_coverage_pct: 100.0 * path_coverage,
            params: params.clone(),
            per_keyframe,
        }
    }

    /// Writes the stats as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
        write_file_atomic(path, text.as_bytes())
    }
}
