//! The one writer of a label set's keyframes, whichever set it is (SL, SL-SAM, UN-SAM, C-SAM):
//! `labels/<set>/<id>.png` (16-bit, COT = value / 1000, 0 unknown), and the keyframe's figures.

use crate::extend::KeyframeLabels;
use crate::stats::{GtAgreement, KeyframeStats};
use crate::Result;
use cotnav_data::images::{encode_cot, Gray16Image};
use cotnav_data::keyframe::Keyframe;
use std::path::Path;

/// Writes `labels` of `keyframe` as `dir/<stem>.png` (atomically) and returns its shares and,
/// with its `gt` COT image, its agreement with the truth (obstacles at `non_traversable_cot`).
pub fn write_keyframe(
    dir: &Path,
    keyframe: &Keyframe,
    labels: &KeyframeLabels,
    gt: Option<&[u16]>,
    non_traversable_cot: f64,
) -> Result<(KeyframeStats, GtAgreement)> {
    let image = Gray16Image::from_raw(
        labels.width as u32,
        labels.height as u32,
        labels.cot.iter().map(|&c| encode_cot(c as f64)).collect(),
    )
    .expect("one COT per pixel");
    let path = dir.join(format!("{}.png", keyframe.file_stem()));
    cotnav_data::images::write_gray16(&path, &image)?;
    let mut agreement = GtAgreement::default();
    if let Some(gt) = gt {
        agreement.add(labels, gt, non_traversable_cot);
    }
    Ok((KeyframeStats::of(keyframe.id, labels), agreement))
}
