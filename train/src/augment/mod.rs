//! Training augmentations on CPU buffers (paper §IV-B): horizontal flip, colour jitter, Gaussian
//! blur, random resized crop and copy-paste of COT regions between samples; and cotnav's
//! synthetic cast shadows and shortened depth ranges. Geometric operations
//! move RGB, depth and label together; photometric ones touch RGB only, the depth range depth
//! only; labels are always
//! resampled with nearest neighbours, so no COT value is invented. Every random choice comes
//! from the caller's RNG, so a seeded RNG reproduces a batch exactly.

pub mod blur;
pub mod copy_paste;
pub mod crop;
pub mod depth_range;
pub mod jitter;
pub mod shadow;

use crate::samples::Sample;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Augmentation settings with the paper's values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentParams {
    /// Probability of a horizontal flip.
    pub flip_p: f64,
    /// Colour jitter.
    pub jitter: jitter::JitterParams,
    /// Probability of a Gaussian blur.
    pub blur_p: f64,
    /// Blur kernel size (odd).
    pub blur_kernel: usize,
    /// Range of the blur's sigma.
    pub blur_sigma: [f64; 2],
    /// Random resized crop.
    pub crop: crop::CropParams,
    /// Copy-paste of COT regions.
    pub copy_paste: copy_paste::CopyPasteParams,
    /// Synthetic cast shadows on RGB.
    pub shadow: shadow::ShadowParams,
    /// Depth returns removed beyond a random distance.
    pub depth_range: depth_range::DepthRangeParams,
}

impl Default for AugmentParams {
    fn default() -> Self {
        AugmentParams {
            flip_p: 0.5,
            jitter: jitter::JitterParams::default(),
            blur_p: 0.5,
            blur_kernel: 5,
            blur_sigma: [0.1, 1.5],
            crop: crop::CropParams::default(),
            copy_paste: copy_paste::CopyPasteParams::default(),
            shadow: shadow::ShadowParams::default(),
            depth_range: depth_range::DepthRangeParams::default(),
        }
    }
}

/// A value drawn uniformly from `[lo, hi]`, or `lo` when the range is empty (nothing drawn).
fn draw(rng: &mut impl Rng, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// Augments a batch in place: per sample crop, flip, jitter, shadows, blur and the depth range,
/// then copy-paste from other samples of the batch (as they were before pasting). Labels of
/// `non_traversable_cot` are obstacles (for shadows cast on the path).
pub fn augment_batch(
    batch: &mut [Sample],
    params: &AugmentParams,
    non_traversable_cot: f32,
    rng: &mut impl Rng,
) {
    for sample in batch.iter_mut() {
        *sample = crop::random_resized_crop(sample, &params.crop, rng);
        if rng.random_bool(params.flip_p) {
            sample.flip_horizontally();
        }
        jitter::color_jitter(sample, &params.jitter, rng);
        shadow::cast_shadows(sample, &params.shadow, non_traversable_cot, rng);
        if rng.random_bool(params.blur_p) {
            let sigma = rng.random_range(params.blur_sigma[0]..=params.blur_sigma[1]);
            blur::gaussian_blur_rgb(sample, params.blur_kernel, sigma);
        }
        depth_range::cut_depth_range(sample, &params.depth_range, rng);
    }
    if batch.len() < 2 {
        return;
    }
    let sources: Vec<Sample> = batch.to_vec();
    for (i, sample) in batch.iter_mut().enumerate() {
        if !rng.random_bool(params.copy_paste.p) {
            continue;
        }
        for _ in 0..params.copy_paste.times {
            let j = (i + rng.random_range(1..sources.len())) % sources.len();
            copy_paste::paste_random_region(sample, &sources[j], &params.copy_paste, rng);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A sample whose values encode their position, with labels in two regions.
    pub fn gradient(width: usize, height: usize) -> Sample {
        let n = width * height;
        Sample {
            width,
            height,
            rgb: (0..n * 3)
                .map(|i| {
                    ((i / 3) % width) as f32 / width as f32 * if i % 3 == 1 { 0.5 } else { 1.0 }
                })
                .collect(),
            depth: (0..n).map(|i| 1.0 + (i / width) as f32 * 0.1).collect(),
            label: (0..n)
                .map(|i| {
                    let (x, y) = (i % width, i / width);
                    if x < width / 3 && y > height / 2 {
                        0.6
                    } else if x > width / 2 && y > height / 3 {
                        1.2
                    } else {
                        0.0
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn flipping_mirrors_every_buffer_and_twice_is_identity() {
        let original = gradient(7, 4);
        let mut s = original.clone();
        s.flip_horizontally();
        assert_eq!(s.depth[0], original.depth[6]);
        assert_eq!(s.label[3 * 7], original.label[3 * 7 + 6]);
        assert_eq!(&s.rgb[0..3], &original.rgb[18..21]);
        s.flip_horizontally();
        assert_eq!(s, original);
    }

    #[test]
    fn a_batch_is_reproduced_by_the_same_seed_and_labels_keep_their_values() {
        let batch: Vec<Sample> = (0..4).map(|_| gradient(40, 32)).collect();
        let run = |seed| {
            let mut b = batch.clone();
            augment_batch(
                &mut b,
                &AugmentParams::default(),
                2.0,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
            );
            b
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
        for s in run(5) {
            assert!(
                s.label.iter().all(|&l| l == 0.0 || l == 0.6 || l == 1.2),
                "a COT value was invented"
            );
            assert_eq!((s.width, s.height, s.rgb.len()), (40, 32, 40 * 32 * 3));
        }
    }
}
