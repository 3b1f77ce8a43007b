//! `labels/<set>/stats.json`: how much of the dataset a label set covers (the paper's
//! "% labelled" column of Table II), overall and per keyframe.

use super::extend::{KeyframeLabels, LabelKind};
use super::{LabelParams, LabelSet, MaskSource};
use cotnav_data::atomic::write_file_atomic;
use cotnav_data::error::{DataError, Result};
use cotnav_data::images::COT_SCALE;
use cotnav_data::mode::Mode;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Coverage of one keyframe, in percent of its pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// Agreement of labels with `gt/` (synthetic worlds), over pixels whose ground truth is known:
/// a histogram of |label - gt| on path pixels in steps of 0.001 COT, and how many
/// non-traversable labels fall on gt obstacles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GtAgreement {
    histogram: Vec<u64>,
    walls: u64,
    walls_on_obstacles: u64,
}

impl GtAgreement {
    /// Adds one keyframe: its labels and its 16-bit gt image.
    pub fn add(&mut self, labels: &KeyframeLabels, gt: &[u16], non_traversable_cot: f64) {
        if self.histogram.is_empty() {
            self.histogram = vec![0; 65536];
        }
        let wall = cotnav_data::images::encode_cot(non_traversable_cot);
        for ((kind, &cot), &g) in labels.kind.iter().zip(&labels.cot).zip(gt) {
            if g == 0 {
                continue;
            }
            match kind {
                LabelKind::Path => {
                    let l = cotnav_data::images::encode_cot(cot as f64);
                    self.histogram[l.abs_diff(g) as usize] += 1;
                }
                LabelKind::Obstacle => {
                    self.walls += 1;
                    self.walls_on_obstacles += u64::from(g == wall);
                }
                LabelKind::Unknown => {}
            }
        }
    }

    /// Merges another keyframe's figures.
    pub fn merge(mut self, other: GtAgreement) -> GtAgreement {
        if self.histogram.is_empty() {
            return other;
        }
        for (a, b) in self.histogram.iter_mut().zip(&other.histogram) {
            *a += b;
        }
        self.walls += other.walls;
        self.walls_on_obstacles += other.walls_on_obstacles;
        self
    }

    /// The summary figures.
    pub fn summary(&self) -> GtSummary {
        let path_pixels: u64 = self.histogram.iter().sum();
        let mut seen = 0;
        let mut median = None;
        for (i, &n) in self.histogram.iter().enumerate() {
            seen += n;
            if median.is_none() && 2 * seen >= path_pixels && path_pixels > 0 {
                median = Some(i as f64 / COT_SCALE);
            }
        }
        let within: u64 = self.histogram.iter().take(251).sum();
        let sum: f64 = self
            .histogram
            .iter()
            .enumerate()
            .map(|(i, &n)| i as f64 * n as f64)
            .sum();
        let share = |a: u64, b: u64| {
            if b == 0 {
                None
            } else {
                Some(100.0 * a as f64 / b as f64)
            }
        };
        GtSummary {
            path_pixels,
            path_median_abs_error: median,
            path_mean_abs_error: (path_pixels > 0).then(|| sum / COT_SCALE / path_pixels as f64),
            path_within_0_25_pct: share(within, path_pixels),
            non_traversable_pixels: self.walls,
            non_traversable_on_obstacles_pct: share(self.walls_on_obstacles, self.walls),
        }
    }
}

/// How a label set agrees with the synthetic world's ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GtSummary {
    /// Path-labelled pixels with known ground truth.
    pub path_pixels: u64,
    /// Median |label - gt| over them.
    pub path_median_abs_error: Option<f64>,
    /// Mean |label - gt| over them.
    pub path_mean_abs_error: Option<f64>,
    /// Share of them within 0.25 COT of gt, percent.
    pub path_within_0_25_pct: Option<f64>,
    /// Non-traversable-labelled pixels with known ground truth.
    pub non_traversable_pixels: u64,
    /// Share of them on gt obstacles, percent.
    pub non_traversable_on_obstacles_pct: Option<f64>,
}

/// Coverage of a label set over the dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Agreement with `gt/`, for synthetic worlds.
    pub ground_truth: Option<GtSummary>,
    /// Parameters used.
    pub params: LabelParams,
    /// Per keyframe, in keyframe order (the first mode's).
    pub per_keyframe: Vec<KeyframeStats>,
    /// With several modes, each mode's coverage and agreement with its own gt, in the dataset's
    /// mode order (the first repeats the figures above); empty for one mode.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub modes: Vec<ModeLabelStats>,
}

/// One mode's labels of a set: how much they cover and how they agree with that mode's gt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeLabelStats {
    /// The mode.
    pub mode: Mode,
    /// Labelled pixels, percent of all pixels.
    pub labelled_pct: f64,
    /// Traversable (path COT) pixels, percent.
    pub traversable_pct: f64,
    /// Agreement with the mode's gt, for synthetic worlds.
    pub ground_truth: Option<GtSummary>,
}

impl ModeLabelStats {
    /// The figures of `mode` from its keyframes' figures and its gt agreement.
    pub fn new(
        mode: &Mode,
        per_keyframe: &[KeyframeStats],
        ground_truth: &Option<GtSummary>,
    ) -> Self {
        let n = per_keyframe.len().max(1) as f64;
        ModeLabelStats {
            mode: mode.clone(),
            labelled_pct: per_keyframe.iter().map(|k| k.labelled_pct).sum::<f64>() / n,
            traversable_pct: per_keyframe.iter().map(|k| k.traversable_pct).sum::<f64>() / n,
            ground_truth: ground_truth.clone(),
        }
    }
}

impl LabelStats {
    /// Totals of per-keyframe figures (all keyframes have the same size).
    pub fn new(
        set: LabelSet,
        masks: Option<MaskSource>,
        per_keyframe: Vec<KeyframeStats>,
        path_coverage: f64,
        ground_truth: Option<GtSummary>,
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
            ground_truth,
            params: params.clone(),
            per_keyframe,
            modes: Vec::new(),
        }
    }

    /// Reads a set's `stats.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
        serde_json::from_slice(&bytes).map_err(|e| {
            DataError::format(
                path,
                "stats",
                format!("expected the stats.json of a label set: {e}"),
            )
        })
    }

    /// Writes the stats as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
        write_file_atomic(path, text.as_bytes())
    }
}
