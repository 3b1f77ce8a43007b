//! C-SAM's mask turning (paper §III-D): the unlabelled masks that the confidence model scores at
//! or below its threshold are obstacles, so their unknown pixels become non-traversable on top of
//! the SL-SAM labels. The scoring itself (the nested autoencoder) is cotnav-train's.

use crate::extend::{KeyframeLabels, LabelKind};
use crate::masks::Mask;

/// One keyframe after turning.
#[derive(Debug, Clone, PartialEq)]
pub struct Turned {
    /// The C-SAM labels.
    pub labels: KeyframeLabels,
    /// Pixels turned non-traversable.
    pub pixels: u64,
    /// Of them, pixels whose gt is the non-traversable COT (with gt).
    pub on_obstacles: u64,
    /// Of them, pixels without gt (sky, out of range; with gt).
    pub without_gt: u64,
}

/// The labels of a COT plane (0 unknown, at least `non_traversable_cot` an obstacle, else a
/// traversable COT) of `width` x `height` pixels.
pub fn labels_of(
    cot: &[f32],
    width: usize,
    height: usize,
    non_traversable_cot: f32,
) -> KeyframeLabels {
    let mut labels = KeyframeLabels::unknown(width, height);
    for ((kind, c), &v) in labels.kind.iter_mut().zip(labels.cot.iter_mut()).zip(cot) {
        *c = v;
        *kind = if v == 0.0 {
            LabelKind::Unknown
        } else if v >= non_traversable_cot {
            LabelKind::Obstacle
        } else {
            LabelKind::Path
        };
    }
    labels
}

/// Turns the unknown pixels of `turned` masks of the SL-SAM COT plane `sl_sam` into
/// `non_traversable_cot`, counting them against the keyframe's `gt` COT image where given.
pub fn turn_masks(
    sl_sam: &[f32],
    (width, height): (usize, usize),
    turned: &[&Mask],
    non_traversable_cot: f32,
    gt: Option<&[u16]>,
) -> Turned {
    let wall = cotnav_data::images::encode_cot(non_traversable_cot as f64);
    let mut cot = sl_sam.to_vec();
    let (mut pixels, mut on_obstacles, mut without_gt) = (0, 0, 0);
    for mask in turned {
        for &p in &mask.pixels {
            if cot[p as usize] == 0.0 {
                cot[p as usize] = non_traversable_cot;
                pixels += 1;
                if let Some(gt) = gt {
                    on_obstacles += u64::from(gt[p as usize] == wall);
                    without_gt += u64::from(gt[p as usize] == 0);
                }
            }
        }
    }
    Turned {
        labels: labels_of(&cot, width, height, non_traversable_cot),
        pixels,
        on_obstacles,
        without_gt,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3 x 2 plane: a path pixel, an obstacle, unknowns; one turned mask over a path pixel and
    /// two unknown ones, one of which gt calls an obstacle and one sky.
    #[test]
    fn only_unknown_pixels_of_turned_masks_become_obstacles() {
        let sl_sam = [0.8, 2.0, 0.0, 0.0, 0.0, 0.0];
        let mask = Mask {
            pixels: vec![0, 2, 3],
        };
        let gt = [800, 2000, 2000, 0, 600, 600];
        let t = turn_masks(&sl_sam, (3, 2), &[&mask], 2.0, Some(&gt));
        assert_eq!(t.labels.cot, vec![0.8, 2.0, 2.0, 2.0, 0.0, 0.0]);
        assert_eq!(
            t.labels.kind,
            vec![
                LabelKind::Path,
                LabelKind::Obstacle,
                LabelKind::Obstacle,
                LabelKind::Obstacle,
                LabelKind::Unknown,
                LabelKind::Unknown
            ]
        );
        assert_eq!((t.pixels, t.on_obstacles, t.without_gt), (2, 1, 1));
        let none = turn_masks(&sl_sam, (3, 2), &[], 2.0, None);
        assert_eq!(none.labels.cot, sl_sam.to_vec());
        assert_eq!(none.pixels, 0);
    }
}
