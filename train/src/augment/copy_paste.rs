//! Copy-paste of COT regions between samples (paper §IV-B, after Ghiasi et al. 2021): a
//! connected region of one label value in a source sample is moved by a random affine map
//! (rotation, scale, translation) and pasted, RGB, depth and label, over the target, so that
//! training images show terrains side by side.

use super::Sample;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Copy-paste settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CopyPasteParams {
    /// Probability that a sample receives pastes.
    pub p: f64,
    /// Regions pasted into a chosen sample.
    pub times: usize,
    /// Largest rotation either way (degrees).
    pub rotation_deg: f64,
    /// Range of the translation as a share of the image size, either direction.
    pub translation: [f64; 2],
    /// Range of the scale.
    pub scale: [f64; 2],
}

impl Default for CopyPasteParams {
    fn default() -> Self {
        CopyPasteParams {
            p: 0.5,
            times: 2,
            rotation_deg: 70.0,
            translation: [0.1, 0.5],
            scale: [0.5, 0.8],
        }
    }
}

/// The 4-connected region of pixels with the same label value as `seed` in the first mode's
/// plane that labels `seed` (pixel indices of one plane).
pub fn label_region(s: &Sample, seed: usize) -> Vec<usize> {
    let n = s.pixels();
    let plane = (0..s.modes())
        .find(|p| s.label[p * n + seed] > 0.0)
        .unwrap_or(0);
    let labels = &s.label[plane * n..(plane + 1) * n];
    let value = labels[seed];
    let mut inside = vec![false; n];
    let mut stack = vec![seed];
    let mut region = Vec::new();
    inside[seed] = true;
    while let Some(i) = stack.pop() {
        region.push(i);
        let (x, y) = (i % s.width, i / s.width);
        let mut visit = |j: usize| {
            if !inside[j] && labels[j] == value {
                inside[j] = true;
                stack.push(j);
            }
        };
        if x > 0 {
            visit(i - 1);
        }
        if x + 1 < s.width {
            visit(i + 1);
        }
        if y > 0 {
            visit(i - s.width);
        }
        if y + 1 < s.height {
            visit(i + s.width);
        }
    }
    region
}

/// An affine map p -> centre + shift + scale * R(angle) (p - centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation (radians).
    pub angle: f64,
    /// Scale.
    pub scale: f64,
    /// Translation in pixels.
    pub shift: [f64; 2],
}

/// Pastes `region` of `source` into `target` moved by `placement` about the region's centroid;
/// returns how many target pixels were written.
pub fn paste(
    target: &mut Sample,
    source: &Sample,
    region: &[usize],
    placement: Placement,
) -> usize {
    if region.is_empty() {
        return 0;
    }
    let w = source.width;
    let mut mask = vec![false; source.label.len()];
    let (mut cx, mut cy) = (0.0, 0.0);
    for &i in region {
        mask[i] = true;
        cx += (i % w) as f64;
        cy += (i / w) as f64;
    }
    let n = region.len() as f64;
    let (cx, cy) = (cx / n, cy / n);
    let (sin, cos) = placement.angle.sin_cos();
    let forward = |x: f64, y: f64| {
        let (dx, dy) = (x - cx, y - cy);
        (
            cx + placement.shift[0] + placement.scale * (cos * dx - sin * dy),
            cy + placement.shift[1] + placement.scale * (sin * dx + cos * dy),
        )
    };
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for &i in region {
        let (x, y) = forward((i % w) as f64, (i / w) as f64);
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    let (tw, th) = (target.width as i64, target.height as i64);
    let mut written = 0;
    for ty in (y0.floor() as i64 - 1).max(0)..=(y1.ceil() as i64 + 1).min(th - 1) {
        for tx in (x0.floor() as i64 - 1).max(0)..=(x1.ceil() as i64 + 1).min(tw - 1) {
            let (dx, dy) = (
                tx as f64 - cx - placement.shift[0],
                ty as f64 - cy - placement.shift[1],
            );
            let sx = cx + (cos * dx + sin * dy) / placement.scale;
            let sy = cy + (-sin * dx + cos * dy) / placement.scale;
            let (sx, sy) = (sx.round(), sy.round());
            if sx < 0.0 || sy < 0.0 || sx >= w as f64 || sy >= source.height as f64 {
                continue;
            }
            let si = sy as usize * w + sx as usize;
            if !mask[si] {
                continue;
            }
            let ti = ty as usize * target.width + tx as usize;
            let n = source.pixels();
            for plane in 0..source.modes() {
                target.label[plane * n + ti] = source.label[plane * n + si];
            }
            target.depth[ti] = source.depth[si];
            target.rgb[ti * 3..ti * 3 + 3].copy_from_slice(&source.rgb[si * 3..si * 3 + 3]);
            written += 1;
        }
    }
    written
}

/// Pastes a random labelled region of `source` into `target` with a random placement; does
/// nothing when `source` has no label.
pub fn paste_random_region(
    target: &mut Sample,
    source: &Sample,
    params: &CopyPasteParams,
    rng: &mut impl Rng,
) -> usize {
    let n = source.pixels();
    let labelled: Vec<usize> = (0..n)
        .filter(|&i| (0..source.modes()).any(|p| source.label[p * n + i] > 0.0))
        .collect();
    if labelled.is_empty() {
        return 0;
    }
    let region = label_region(source, labelled[rng.random_range(0..labelled.len())]);
    let sign = |rng: &mut dyn rand::RngCore| if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let placement = Placement {
        angle: rng
            .random_range(-params.rotation_deg..=params.rotation_deg)
            .to_radians(),
        scale: rng.random_range(params.scale[0]..=params.scale[1]),
        shift: [
            sign(rng)
                * rng.random_range(params.translation[0]..=params.translation[1])
                * target.width as f64,
            sign(rng)
                * rng.random_range(params.translation[0]..=params.translation[1])
                * target.height as f64,
        ],
    };
    paste(target, source, &region, placement)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;

    fn blank(w: usize, h: usize) -> Sample {
        Sample {
            width: w,
            height: h,
            rgb: vec![0.0; w * h * 3],
            depth: vec![0.0; w * h],
            label: vec![0.0; w * h],
        }
    }

    #[test]
    fn the_region_is_the_connected_same_value_area() {
        let s = gradient(12, 12);
        let seed = 11 * 12 + 11;
        let region = label_region(&s, seed);
        assert!(region.iter().all(|&i| s.label[i] == 1.2));
        assert_eq!(region.len(), s.label.iter().filter(|&&l| l == 1.2).count());
    }

    #[test]
    fn an_identity_placement_copies_exactly_the_region() {
        let source = gradient(12, 12);
        let mut target = blank(12, 12);
        let region = label_region(&source, 11 * 12 + 11);
        let written = paste(
            &mut target,
            &source,
            &region,
            Placement {
                angle: 0.0,
                scale: 1.0,
                shift: [0.0, 0.0],
            },
        );
        assert_eq!(written, region.len());
        for i in 0..144 {
            let inside = region.contains(&i);
            assert_eq!(target.label[i] != 0.0, inside);
            if inside {
                assert_eq!(
                    (target.depth[i], &target.rgb[i * 3..i * 3 + 3]),
                    (source.depth[i], &source.rgb[i * 3..i * 3 + 3])
                );
            }
        }
    }

    #[test]
    fn a_shifted_half_scale_paste_lands_where_expected_with_a_quarter_of_the_area() {
        let mut source = blank(40, 40);
        for y in 10..30 {
            for x in 10..30 {
                source.label[y * 40 + x] = 0.9;
            }
        }
        let region = label_region(&source, 20 * 40 + 20);
        let mut target = blank(40, 40);
        let written = paste(
            &mut target,
            &source,
            &region,
            Placement {
                angle: 0.0,
                scale: 0.5,
                shift: [5.0, -3.0],
            },
        );
        assert!(
            (written as f64 - 100.0).abs() <= 25.0,
            "{written} pixels for a 10 x 10 square"
        );
        // The centroid (19.5, 19.5) moves to (24.5, 16.5).
        assert_eq!(target.label[16 * 40 + 24], 0.9);
        assert_eq!(target.label[16 * 40 + 32], 0.0);
        let rotated = paste(
            &mut blank(40, 40),
            &source,
            &region,
            Placement {
                angle: 45f64.to_radians(),
                scale: 0.5,
                shift: [0.0, 0.0],
            },
        );
        assert!((rotated as f64 - 100.0).abs() <= 25.0, "{rotated}");
    }
}
