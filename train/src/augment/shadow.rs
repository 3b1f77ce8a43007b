//! Synthetic cast shadows: soft-edged, elongated elliptical regions of the RGB image darkened by
//! a random factor, depth and labels untouched, so that a network learns that a shadow changes
//! the light on a terrain and not its COT (without it, a model trained on the synthetic worlds
//! reads a cast shadow on a road as rougher ground: measured against the same frames rendered
//! without their shadows, `gt/unshadowed/`, in docs/suite.md).

use super::{draw, Sample};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Settings of the shadow augmentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShadowParams {
    /// Probability that a sample gets shadows.
    pub p: f64,
    /// Most shadows per sample (at least one when applied).
    pub max_count: usize,
    /// Range of the light left in a shadow's core (1 = no shadow).
    pub light: [f64; 2],
    /// Range of a shadow's long semi-axis, as a share of the image width.
    pub length: [f64; 2],
    /// Range of the short semi-axis over the long one.
    pub aspect: [f64; 2],
    /// Centre each shadow on a pixel with a path label (a COT below the non-traversable one)
    /// where the sample has one, instead of anywhere: cast shadows fall on the ground, and the
    /// darkened terrain keeps the COT the robot measured on it.
    pub on_path: bool,
    /// Weight of the shadow-consistency loss (0: off): each training sample also goes through
    /// the network with 1 to `max_count` shadows (`light`, `length`, `aspect`) cast anywhere on
    /// it, whatever `p`, and the mean squared difference between that prediction and the
    /// sample's own (held fixed) over every pixel, labelled or not, is added to the loss times
    /// this weight: a cast shadow changes the light on a terrain, not its COT, also where no
    /// label says what the COT is.
    pub consistency: f64,
}

impl Default for ShadowParams {
    fn default() -> Self {
        ShadowParams {
            p: 0.0,
            max_count: 3,
            light: [0.35, 0.75],
            length: [0.15, 0.5],
            aspect: [0.2, 0.6],
            on_path: false,
            consistency: 0.0,
        }
    }
}

/// Share of the semi-axes over which a shadow's edge fades from core to full light.
const PENUMBRA: f64 = 0.25;

/// With probability `p`, darkens 1 to `max_count` random elliptical regions of the RGB image
/// (with `on_path`, centred on pixels whose first-mode label lies in (0, `non_traversable_cot`)).
pub fn cast_shadows(
    s: &mut Sample,
    params: &ShadowParams,
    non_traversable_cot: f32,
    rng: &mut impl Rng,
) {
    if params.p <= 0.0 || !rng.random_bool(params.p.min(1.0)) {
        return;
    }
    let (w, h) = (s.width as f64, s.height as f64);
    let path: Vec<usize> = if params.on_path {
        (0..s.width * s.height)
            .filter(|&i| s.label[i] > 0.0 && s.label[i] < non_traversable_cot)
            .collect()
    } else {
        Vec::new()
    };
    let mut light = vec![1.0f32; s.width * s.height];
    for _ in 0..rng.random_range(1..=params.max_count.max(1)) {
        let (cx, cy) = match path.len() {
            0 => (rng.random_range(0.0..w), rng.random_range(0.0..h)),
            n => {
                let i = path[rng.random_range(0..n)];
                ((i % s.width) as f64 + 0.5, (i / s.width) as f64 + 0.5)
            }
        };
        let a = draw(rng, params.length) * w;
        let b = a * draw(rng, params.aspect);
        let angle = rng.random_range(0.0..PI);
        let core = draw(rng, params.light) as f32;
        let (sin, cos) = angle.sin_cos();
        for y in 0..s.height {
            for x in 0..s.width {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let (u, v) = ((dx * cos + dy * sin) / a, (-dx * sin + dy * cos) / b);
                let r = (u * u + v * v).sqrt();
                // 1 inside the core, falling linearly to 0 across the penumbra.
                let weight = ((1.0 - r) / PENUMBRA).clamp(0.0, 1.0) as f32;
                light[y * s.width + x] *= 1.0 - weight * (1.0 - core);
            }
        }
    }
    for (p, &l) in s.rgb.chunks_exact_mut(3).zip(&light) {
        for c in p {
            *c *= l;
        }
    }
}

/// A copy of `s` with 1 to `max_count` shadows cast anywhere on it (the shadow-consistency
/// loss's input, [`ShadowParams::consistency`]).
pub fn shadowed_copy(s: &Sample, params: &ShadowParams, rng: &mut impl Rng) -> Sample {
    let mut copy = s.clone();
    let always = ShadowParams {
        p: 1.0,
        on_path: false,
        ..params.clone()
    };
    cast_shadows(&mut copy, &always, f32::INFINITY, rng);
    copy
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;
    use rand::SeedableRng;

    #[test]
    fn a_shadow_darkens_its_core_by_the_drawn_factor_and_leaves_depth_and_labels() {
        let original = gradient(64, 48);
        let shadow = |length: f64| ShadowParams {
            p: 1.0,
            max_count: 1,
            light: [0.5, 0.5],
            length: [length, length],
            aspect: [1.0, 1.0],
            on_path: false,
            consistency: 0.0,
        };
        let ratios = |params: &ShadowParams, seed| {
            let mut s = original.clone();
            cast_shadows(
                &mut s,
                params,
                2.0,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            );
            assert_eq!((&s.depth, &s.label), (&original.depth, &original.label));
            s.rgb
                .iter()
                .zip(&original.rgb)
                .filter(|(_, b)| **b > 0.0)
                .map(|(a, b)| a / b)
                .collect::<Vec<f32>>()
        };
        // A disc of radius 2 widths: every pixel lies in its core, at half the light.
        assert!(ratios(&shadow(2.0), 9)
            .iter()
            .all(|r| (r - 0.5).abs() < 1e-6));
        // A disc of radius 0.3 widths: core at half, penumbra between, the rest untouched.
        let small = ratios(&shadow(0.3), 9);
        let count = |f: &dyn Fn(f32) -> bool| small.iter().filter(|&&r| f(r)).count();
        let core = count(&|r| (r - 0.5).abs() < 1e-6);
        let lit = count(&|r| (r - 1.0).abs() < 1e-6);
        let penumbra = count(&|r| r > 0.5 + 1e-6 && r < 1.0 - 1e-6);
        assert_eq!(
            core + lit + penumbra,
            small.len(),
            "every ratio in [0.5, 1]"
        );
        assert!(
            core > 0 && lit > 0 && penumbra > 0,
            "{core} {lit} {penumbra}"
        );
        assert_eq!(
            ratios(&shadow(0.3), 9),
            small,
            "the seed reproduces the shadow"
        );
        assert!(
            ratios(&ShadowParams::default(), 9)
                .iter()
                .all(|&r| r == 1.0),
            "off by default"
        );
    }

    #[test]
    fn shadows_on_the_path_are_centred_on_path_labels_and_spare_obstacles() {
        let (w, h) = (64, 48);
        let inside = |x: usize, y: usize, x0: usize, y0: usize, side: usize| {
            (x0..x0 + side).contains(&x) && (y0..y0 + side).contains(&y)
        };
        // Path COT 0.8 on a 4 x 4 patch at (50, 40), obstacles (2.0) on a 10 x 10 one at (5, 5).
        let sample = |with_path: bool| Sample {
            width: w,
            height: h,
            rgb: vec![1.0; w * h * 3],
            depth: vec![1.0; w * h],
            label: (0..w * h)
                .map(|i| match (i % w, i / w) {
                    (x, y) if with_path && inside(x, y, 50, 40, 4) => 0.8,
                    (x, y) if inside(x, y, 5, 5, 10) => 2.0,
                    _ => 0.0,
                })
                .collect(),
        };
        let params = |on_path| ShadowParams {
            p: 1.0,
            max_count: 3,
            light: [0.5, 0.5],
            length: [0.05, 0.05],
            aspect: [1.0, 1.0],
            on_path,
            consistency: 0.0,
        };
        let dark = |s: &Sample| -> Vec<(usize, usize)> {
            (0..w * h)
                .filter(|&i| s.rgb[3 * i] < 1.0)
                .map(|i| (i % w, i / w))
                .collect()
        };
        let mut anywhere_outside = 0;
        for seed in 0..10 {
            let rng = || rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut s = sample(true);
            cast_shadows(&mut s, &params(true), 2.0, &mut rng());
            let d = dark(&s);
            // A shadow of radius 3.2 px centred in the patch reaches at most 4 px beyond it.
            assert!(!d.is_empty());
            assert!(
                d.iter().all(|&(x, y)| inside(x, y, 46, 36, 12)),
                "seed {seed}: {d:?}"
            );
            let mut s = sample(true);
            cast_shadows(&mut s, &params(false), 2.0, &mut rng());
            anywhere_outside += dark(&s).iter().any(|&(x, y)| !inside(x, y, 46, 36, 12)) as usize;
            // Without path labels the shadows fall anywhere, as without `on_path`.
            let (mut a, mut b) = (sample(false), sample(false));
            cast_shadows(&mut a, &params(true), 2.0, &mut rng());
            cast_shadows(&mut b, &params(false), 2.0, &mut rng());
            assert_eq!(a, b);
        }
        assert!(anywhere_outside >= 8, "{anywhere_outside} of 10");
    }
}
