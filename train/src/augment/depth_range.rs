//! A shorter depth range: depth returns beyond a random distance removed (set to 0, no return),
//! RGB and labels untouched. Terrain beyond a camera's range has no depth, and the only labels
//! that reach it are mostly obstacles extended over their masks, so a network learns "no depth"
//! as "non-traversable"; cutting the range of a sample keeps the labels of the terrain that
//! loses its depth, so the network learns to read that terrain from RGB.

use super::{draw, Sample};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Settings of the depth-range augmentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthRangeParams {
    /// Probability that a sample's depth range is cut.
    pub p: f64,
    /// Range of the distance kept, as a share of the sample's farthest return.
    pub keep: [f64; 2],
}

impl Default for DepthRangeParams {
    fn default() -> Self {
        DepthRangeParams {
            p: 0.0,
            keep: [0.3, 0.9],
        }
    }
}

/// With probability `p`, removes every depth return farther than a share drawn from `keep` of
/// the sample's farthest return. Draws nothing from `rng` when `p` is 0.
pub fn cut_depth_range(s: &mut Sample, params: &DepthRangeParams, rng: &mut impl Rng) {
    if params.p <= 0.0 || !rng.random_bool(params.p.min(1.0)) {
        return;
    }
    let share = draw(rng, params.keep);
    let farthest = s.depth.iter().copied().fold(0.0f32, f32::max);
    let limit = farthest * share as f32;
    for d in s.depth.iter_mut().filter(|d| **d > limit) {
        *d = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;
    use rand::SeedableRng;

    #[test]
    fn returns_beyond_the_drawn_share_of_the_farthest_are_removed_and_nothing_else_changes() {
        // Depth 1.0 + 0.1 per row over 10 rows: farthest 1.9; keeping 0.6 of it leaves
        // depth <= 1.14, i.e. rows 0 and 1.
        let original = gradient(5, 10);
        let mut s = original.clone();
        let params = DepthRangeParams {
            p: 1.0,
            keep: [0.6, 0.6],
        };
        cut_depth_range(
            &mut s,
            &params,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        );
        for (i, (&d, &o)) in s.depth.iter().zip(&original.depth).enumerate() {
            let expected = if i / 5 <= 1 { o } else { 0.0 };
            assert_eq!(d, expected, "depth at pixel {i}");
        }
        assert_eq!(s.rgb, original.rgb);
        assert_eq!(s.label, original.label);
    }

    #[test]
    fn probability_zero_changes_nothing_and_draws_nothing() {
        let mut s = gradient(5, 10);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        cut_depth_range(&mut s, &DepthRangeParams::default(), &mut rng);
        assert_eq!(s, gradient(5, 10));
        let mut fresh = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        assert_eq!(rng.random::<u64>(), fresh.random::<u64>());
    }
}
