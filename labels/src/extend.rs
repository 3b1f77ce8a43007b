//! Label extension over segmentation masks (paper §III-D, assumption 3: similar terrain, similar
//! COT): SL-SAM, and UN-SAM that takes every still-unknown pixel as non-traversable.

use crate::masks::MaskSet;

/// What a label pixel says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelKind {
    /// No label (COT 0 in the PNG).
    Unknown,
    /// Traversable, with a path COT.
    Path,
    /// Non-traversable (`non_traversable_cot`).
    Obstacle,
}

/// A keyframe's labels: kind and COT per pixel (COT 0 where unknown).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyframeLabels {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Kind per pixel.
    pub kind: Vec<LabelKind>,
    /// COT per pixel.
    pub cot: Vec<f32>,
}

impl KeyframeLabels {
    /// All unknown.
    pub fn unknown(width: usize, height: usize) -> Self {
        KeyframeLabels {
            width,
            height,
            kind: vec![LabelKind::Unknown; width * height],
            cot: vec![0.0; width * height],
        }
    }

    /// Shares of labelled, traversable and non-traversable pixels.
    pub fn shares(&self) -> (f64, f64, f64) {
        let n = self.kind.len().max(1) as f64;
        let path = self.kind.iter().filter(|k| **k == LabelKind::Path).count() as f64;
        let wall = self
            .kind
            .iter()
            .filter(|k| **k == LabelKind::Obstacle)
            .count() as f64;
        ((path + wall) / n, path / n, wall / n)
    }
}

/// SL-SAM: for each mask, larger first so smaller ones refine, the path score (share of its
/// pixels with a path label) and wall score (share non-traversable) of the original labels
/// decide: path score above `min_mask_score` and the wall score gives the mask the mean path COT
/// of the intersection, the reverse makes it non-traversable; originally labelled pixels keep
/// their labels.
pub fn extend_with_masks(
    sl: &KeyframeLabels,
    masks: &MaskSet,
    min_mask_score: f64,
    non_traversable_cot: f32,
) -> KeyframeLabels {
    let mut order: Vec<usize> = (0..masks.masks.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(masks.masks[i].area()));
    let mut out = sl.clone();
    for i in order {
        let mask = &masks.masks[i];
        if mask.pixels.is_empty() {
            continue;
        }
        let (mut path, mut wall, mut cot_sum) = (0usize, 0usize, 0.0f64);
        for &p in &mask.pixels {
            match sl.kind[p as usize] {
                LabelKind::Path => {
                    path += 1;
                    cot_sum += sl.cot[p as usize] as f64;
                }
                LabelKind::Obstacle => wall += 1,
                LabelKind::Unknown => {}
            }
        }
        let area = mask.area() as f64;
        let (path_score, wall_score) = (path as f64 / area, wall as f64 / area);
        let fill = if path_score > min_mask_score && path_score > wall_score {
            Some((LabelKind::Path, (cot_sum / path as f64) as f32))
        } else if wall_score > min_mask_score && wall_score > path_score {
            Some((LabelKind::Obstacle, non_traversable_cot))
        } else {
            None
        };
        if let Some((kind, cot)) = fill {
            for &p in &mask.pixels {
                if sl.kind[p as usize] == LabelKind::Unknown {
                    out.kind[p as usize] = kind;
                    out.cot[p as usize] = cot;
                }
            }
        }
    }
    out
}

/// SL-SAM with the pixels `aside` (indices) left out of the extension: the masks extend the
/// other pixels' labels, and the pixels aside keep their own (the far field beyond the depth
/// range, [`crate::LabelParams::far_field_m`]); with none aside, [`extend_with_masks`].
pub fn extend_with_masks_beside(
    sl: &KeyframeLabels,
    masks: &MaskSet,
    aside: &[usize],
    min_mask_score: f64,
    non_traversable_cot: f32,
) -> KeyframeLabels {
    if aside.is_empty() {
        return extend_with_masks(sl, masks, min_mask_score, non_traversable_cot);
    }
    let mut near = sl.clone();
    for &i in aside {
        near.kind[i] = LabelKind::Unknown;
        near.cot[i] = 0.0;
    }
    let mut out = extend_with_masks(&near, masks, min_mask_score, non_traversable_cot);
    for &i in aside.iter().filter(|&&i| sl.kind[i] != LabelKind::Unknown) {
        out.kind[i] = sl.kind[i];
        out.cot[i] = sl.cot[i];
    }
    out
}

/// UN-SAM: SL-SAM with every unknown pixel non-traversable.
pub fn unknown_as_non_traversable(
    labels: &KeyframeLabels,
    non_traversable_cot: f32,
) -> KeyframeLabels {
    let mut out = labels.clone();
    for (k, c) in out.kind.iter_mut().zip(out.cot.iter_mut()) {
        if *k == LabelKind::Unknown {
            *k = LabelKind::Obstacle;
            *c = non_traversable_cot;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::masks::Mask;

    #[test]
    fn masks_extend_by_their_scores_larger_first_keeping_original_labels() {
        // A 10 x 1 image: pixels 0-1 path (COT 1.0 and 1.4), pixel 9 non-traversable.
        let mut sl = KeyframeLabels::unknown(10, 1);
        sl.kind[0] = LabelKind::Path;
        sl.cot[0] = 1.0;
        sl.kind[1] = LabelKind::Path;
        sl.cot[1] = 1.4;
        sl.kind[9] = LabelKind::Obstacle;
        sl.cot[9] = 2.0;
        let masks = MaskSet {
            width: 10,
            height: 1,
            masks: vec![
                // Small, applied last: path score 1/3 beats nothing.
                Mask {
                    pixels: vec![1, 2, 3],
                },
                // Large: path 2/8 = 0.25, wall 1/8: takes the mean path COT 1.2.
                Mask {
                    pixels: vec![0, 1, 2, 3, 4, 5, 6, 9],
                },
                // Wall score 1/2 > 0.1 and > path 0: non-traversable.
                Mask { pixels: vec![8, 9] },
                // Only unknown pixels: stays unknown.
                Mask { pixels: vec![7] },
            ],
        };
        let out = extend_with_masks(&sl, &masks, 0.1, 2.0);
        let kinds: Vec<LabelKind> = out.kind.clone();
        use LabelKind::*;
        assert_eq!(
            kinds,
            vec![Path, Path, Path, Path, Path, Path, Path, Unknown, Obstacle, Obstacle]
        );
        assert_eq!(out.cot[0], 1.0, "original labels stay");
        assert_eq!(out.cot[1], 1.4);
        assert!(
            (out.cot[4] - 1.2).abs() < 1e-6,
            "large mask: mean of 1.0 and 1.4"
        );
        assert!(
            (out.cot[2] - 1.4).abs() < 1e-6,
            "the smaller mask refines with its own mean (1.4)"
        );
        assert_eq!(out.cot[8], 2.0);
        assert_eq!(out.cot[7], 0.0);
        let un = unknown_as_non_traversable(&out, 2.0);
        assert_eq!(un.kind[7], Obstacle);
        assert_eq!(un.shares().0, 1.0);
    }

    #[test]
    fn a_mask_under_the_minimum_score_stays_unknown() {
        let mut sl = KeyframeLabels::unknown(20, 1);
        sl.kind[0] = LabelKind::Path;
        sl.cot[0] = 0.8;
        let masks = MaskSet {
            width: 20,
            height: 1,
            masks: vec![Mask {
                pixels: (0..20).collect(),
            }],
        };
        let out = extend_with_masks(&sl, &masks, 0.1, 2.0);
        assert_eq!(out, sl, "path score 0.05 is under 0.1");
    }
}
