//! Colour jitter (torchvision's `ColorJitter`): brightness, contrast, saturation and hue, each
//! with a random factor, applied in a random order, values clamped to [0, 1].

use super::Sample;
use rand::seq::SliceRandom;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Jitter strengths: factors are drawn from [1 - s, 1 + s], the hue shift from [-hue, hue].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JitterParams {
    /// Brightness strength.
    pub brightness: f64,
    /// Contrast strength.
    pub contrast: f64,
    /// Saturation strength.
    pub saturation: f64,
    /// Hue shift, in turns (at most 0.5).
    pub hue: f64,
}

impl Default for JitterParams {
    fn default() -> Self {
        JitterParams {
            brightness: 0.2,
            contrast: 0.2,
            saturation: 0.2,
            hue: 0.05,
        }
    }
}

fn gray(p: &[f32]) -> f32 {
    0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]
}

fn blend(rgb: &mut [f32], other: impl Fn(&[f32]) -> [f32; 3], factor: f32) {
    for p in rgb.chunks_exact_mut(3) {
        let o = other(p);
        for c in 0..3 {
            p[c] = (factor * p[c] + (1.0 - factor) * o[c]).clamp(0.0, 1.0);
        }
    }
}

/// Multiplies RGB by `factor`.
pub fn adjust_brightness(s: &mut Sample, factor: f32) {
    blend(&mut s.rgb, |_| [0.0; 3], factor);
}

/// Blends RGB with the image's mean grey level.
pub fn adjust_contrast(s: &mut Sample, factor: f32) {
    let mean = s.rgb.chunks_exact(3).map(gray).sum::<f32>() / (s.width * s.height).max(1) as f32;
    blend(&mut s.rgb, |_| [mean; 3], factor);
}

/// Blends each pixel with its grey level.
pub fn adjust_saturation(s: &mut Sample, factor: f32) {
    blend(&mut s.rgb, |p| [gray(p); 3], factor);
}

/// Rotates the hue of every pixel by `shift` turns.
pub fn adjust_hue(s: &mut Sample, shift: f32) {
    for p in s.rgb.chunks_exact_mut(3) {
        let (r, g, b) = (p[0], p[1], p[2]);
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        let delta = max - min;
        if delta <= 0.0 {
            continue;
        }
        let h = if max == r {
            ((g - b) / delta).rem_euclid(6.0)
        } else if max == g {
            (b - r) / delta + 2.0
        } else {
            (r - g) / delta + 4.0
        } / 6.0;
        let h = (h + shift).rem_euclid(1.0) * 6.0;
        let (s_, v) = (delta / max, max);
        let i = h.floor();
        let f = h - i;
        let (pp, q, t) = (
            v * (1.0 - s_),
            v * (1.0 - s_ * f),
            v * (1.0 - s_ * (1.0 - f)),
        );
        let out = match i as i32 {
            0 => [v, t, pp],
            1 => [q, v, pp],
            2 => [pp, v, t],
            3 => [pp, q, v],
            4 => [t, pp, v],
            _ => [v, pp, q],
        };
        p.copy_from_slice(&out);
    }
}

/// Applies the four adjustments with random factors in a random order.
pub fn color_jitter(s: &mut Sample, params: &JitterParams, rng: &mut impl Rng) {
    let mut order = [0, 1, 2, 3];
    order.shuffle(rng);
    let factor = |strength: f64, rng: &mut dyn rand::RngCore| -> f32 {
        if strength <= 0.0 {
            1.0
        } else {
            rng.random_range((1.0 - strength).max(0.0)..=1.0 + strength) as f32
        }
    };
    for op in order {
        match op {
            0 => adjust_brightness(s, factor(params.brightness, rng)),
            1 => adjust_contrast(s, factor(params.contrast, rng)),
            2 => adjust_saturation(s, factor(params.saturation, rng)),
            _ if params.hue > 0.0 => {
                adjust_hue(s, rng.random_range(-params.hue..=params.hue) as f32)
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;
    use rand::SeedableRng;

    fn pixel(rgb: [f32; 3]) -> Sample {
        Sample {
            width: 1,
            height: 1,
            rgb: rgb.to_vec(),
            depth: vec![1.0],
            label: vec![0.0],
        }
    }

    #[test]
    fn each_adjustment_matches_a_hand_computed_value() {
        let mut s = pixel([0.5, 0.25, 0.1]);
        adjust_brightness(&mut s, 1.2);
        assert!((s.rgb[0] - 0.6).abs() < 1e-6 && (s.rgb[2] - 0.12).abs() < 1e-6);
        let mut s = pixel([0.5, 0.25, 0.1]);
        adjust_saturation(&mut s, 0.0);
        let g = 0.299 * 0.5 + 0.587 * 0.25 + 0.114 * 0.1;
        assert!(s.rgb.iter().all(|v| (v - g).abs() < 1e-6));
        let mut s = pixel([1.0, 0.0, 0.0]);
        adjust_hue(&mut s, 1.0 / 3.0);
        assert!(
            (s.rgb[1] - 1.0).abs() < 1e-5 && s.rgb[0].abs() < 1e-5,
            "red turns green: {:?}",
            s.rgb
        );
        let mut s = gradient(4, 2);
        let mean = s.rgb.chunks_exact(3).map(gray).sum::<f32>() / 8.0;
        adjust_contrast(&mut s, 0.0);
        assert!(s.rgb.iter().all(|v| (v - mean).abs() < 1e-6));
    }

    #[test]
    fn zero_strength_jitter_is_the_identity_and_depth_never_changes() {
        let original = gradient(6, 5);
        let mut s = original.clone();
        let none = JitterParams {
            brightness: 0.0,
            contrast: 0.0,
            saturation: 0.0,
            hue: 0.0,
        };
        color_jitter(
            &mut s,
            &none,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(s, original);
        color_jitter(
            &mut s,
            &JitterParams::default(),
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        );
        assert_ne!(s.rgb, original.rgb);
        assert_eq!((s.depth, s.label), (original.depth, original.label));
    }
}
