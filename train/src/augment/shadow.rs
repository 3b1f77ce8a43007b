//! Synthetic cast shadows: soft-edged, elongated elliptical regions of the RGB image darkened by
//! a random factor, depth and labels untouched, so that a network learns that a shadow changes
//! the light on a terrain and not its COT (a model trained without it reads cast shadows as low
//! COT: in the synthetic worlds shadowed terrain is darker, like asphalt).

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
}

impl Default for ShadowParams {
    fn default() -> Self {
        ShadowParams {
            p: 0.0,
            max_count: 3,
            light: [0.35, 0.75],
            length: [0.15, 0.5],
            aspect: [0.2, 0.6],
        }
    }
}

/// Share of the semi-axes over which a shadow's edge fades from core to full light.
const PENUMBRA: f64 = 0.25;

/// With probability `p`, darkens 1 to `max_count` random elliptical regions of the RGB image.
pub fn cast_shadows(s: &mut Sample, params: &ShadowParams, rng: &mut impl Rng) {
    if params.p <= 0.0 || !rng.random_bool(params.p.min(1.0)) {
        return;
    }
    let (w, h) = (s.width as f64, s.height as f64);
    let mut light = vec![1.0f32; s.width * s.height];
    for _ in 0..rng.random_range(1..=params.max_count.max(1)) {
        let (cx, cy) = (rng.random_range(0.0..w), rng.random_range(0.0..h));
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
        };
        let ratios = |params: &ShadowParams, seed| {
            let mut s = original.clone();
            cast_shadows(
                &mut s,
                params,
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
}
