//! How the RGB image is lit for a COT network (`model.light`): as recorded (the paper), or with
//! the brightness around each pixel divided out, so that what lights the terrain (a cast shadow,
//! the sun's path, the camera's exposure) changes less of what the network sees than the
//! terrain itself does. The second is cotnav's, tried on the suite of `docs/suite.md`; it is a
//! part of the network's graph (ONNX included), so every caller feeds the same ImageNet-normalised
//! RGB either way.

use crate::{IMAGENET_MEAN, IMAGENET_STD};
use burn::tensor::module::avg_pool2d;
use burn::tensor::ops::AvgPoolOptions;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// The lighting of a network's RGB input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum InputLight {
    /// The image as recorded (the paper).
    #[default]
    #[serde(rename = "recorded")]
    Recorded,
    /// Each pixel's RGB (value / 255) times [`LOCAL_MEAN_GREY`] over the mean brightness (mean of
    /// R, G and B) of the square around it, [`LOCAL_MEAN_RADIUS_SHARE`] of the image height on
    /// each side (the image's borders cut the square), capped at [`LOCAL_MEAN_CAP`].
    #[serde(rename = "local-mean")]
    LocalMean,
}

/// The grey level a pixel as bright as its surroundings is given.
pub const LOCAL_MEAN_GREY: f32 = 0.45;
/// Half the side of the averaging square, as a share of the image height (6 pixels at 96 rows).
pub const LOCAL_MEAN_RADIUS_SHARE: f64 = 1.0 / 16.0;
/// The largest value a channel is given (a highlight beside a dark surround).
pub const LOCAL_MEAN_CAP: f32 = 1.5;
/// Added to the mean brightness before dividing (black surroundings).
const DARK: f32 = 1e-3;

impl InputLight {
    /// The spelling of configs and ONNX metadata.
    pub fn name(self) -> &'static str {
        match self {
            InputLight::Recorded => "recorded",
            InputLight::LocalMean => "local-mean",
        }
    }

    /// Whether this is the paper's (configs omit it then).
    pub fn is_recorded(&self) -> bool {
        *self == InputLight::Recorded
    }

    /// The radius of the averaging square at an image `height`, pixels.
    pub fn radius_px(height: usize) -> usize {
        ((height as f64 * LOCAL_MEAN_RADIUS_SHARE).round() as usize).max(1)
    }

    /// `rgb [B, 3, H, W]` (ImageNet-normalised) lit this way, ImageNet-normalised again.
    pub fn apply(self, rgb: Tensor<4>) -> Tensor<4> {
        match self {
            InputLight::Recorded => rgb,
            InputLight::LocalMean => {
                let device = rgb.device();
                let [_, _, height, _] = rgb.dims();
                let channel =
                    |v: [f32; 3]| Tensor::<1>::from_floats(v, &device).reshape([1, 3, 1, 1]);
                let (mean, std) = (channel(IMAGENET_MEAN), channel(IMAGENET_STD));
                let raw = rgb * std.clone() + mean.clone();
                let r = Self::radius_px(height);
                // The square's mean as two passes (rows, then columns): with the borders left
                // out of the count, a product of the two counts, so exact.
                let pass = |x: Tensor<4>, kernel: [usize; 2], padding: [usize; 2]| {
                    avg_pool2d(
                        x,
                        AvgPoolOptions::new(kernel)
                            .with_stride([1, 1])
                            .with_padding(padding)
                            .with_count_include_pad(false),
                    )
                };
                let brightness = raw.clone().mean_dim(1);
                let around = pass(
                    pass(brightness, [1, 2 * r + 1], [0, r]),
                    [2 * r + 1, 1],
                    [r, 0],
                );
                let lit = (raw * (around.add_scalar(DARK).recip() * LOCAL_MEAN_GREY))
                    .clamp_max(LOCAL_MEAN_CAP);
                (lit - mean) / std
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    /// The lit image by a direct loop over each pixel's square, from value / 255 RGB (HWC).
    fn reference(rgb: &[f32], width: usize, height: usize) -> Vec<f32> {
        let r = InputLight::radius_px(height) as i64;
        let brightness =
            |x: usize, y: usize| (0..3).map(|c| rgb[3 * (y * width + x) + c]).sum::<f32>() / 3.0;
        let mut out = vec![0.0; rgb.len()];
        for y in 0..height as i64 {
            for x in 0..width as i64 {
                let (mut sum, mut n) = (0.0f64, 0);
                for v in (y - r).max(0)..=(y + r).min(height as i64 - 1) {
                    for u in (x - r).max(0)..=(x + r).min(width as i64 - 1) {
                        sum += brightness(u as usize, v as usize) as f64;
                        n += 1;
                    }
                }
                let around = (sum / n as f64) as f32;
                for c in 0..3 {
                    let i = 3 * (y as usize * width + x as usize) + c;
                    out[i] = (rgb[i] * LOCAL_MEAN_GREY / (around + DARK)).min(LOCAL_MEAN_CAP);
                }
            }
        }
        out
    }

    fn normalised(rgb: &[f32], width: usize, height: usize) -> Tensor<4> {
        let planar: Vec<f32> = (0..3)
            .flat_map(|c| {
                rgb.iter()
                    .skip(c)
                    .step_by(3)
                    .map(move |v| (v - IMAGENET_MEAN[c]) / IMAGENET_STD[c])
            })
            .collect();
        Tensor::from_data(
            TensorData::new(planar, [1, 3, height, width]),
            &Device::default(),
        )
    }

    #[test]
    fn local_mean_lighting_matches_a_direct_loop_and_ignores_a_shadow_inside_its_square() {
        let (width, height) = (37, 32);
        // A textured surface, its left half in a shadow letting 40 % of the light through.
        let rgb: Vec<f32> = (0..width * height)
            .flat_map(|i| {
                let (x, y) = (i % width, i / width);
                let texture = 0.5 + 0.3 * (((x * 7 + y * 13) % 11) as f32 / 10.0 - 0.5);
                let light = if x < width / 2 { 0.4 } else { 1.0 };
                [
                    0.6 * texture * light,
                    0.5 * texture * light,
                    0.4 * texture * light,
                ]
            })
            .collect();
        let lit = InputLight::LocalMean.apply(normalised(&rgb, width, height));
        let expected = normalised(&reference(&rgb, width, height), width, height);
        let (a, b): (Vec<f32>, Vec<f32>) = (
            lit.into_data().try_to_vec().unwrap(),
            expected.into_data().try_to_vec().unwrap(),
        );
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-4, "largest difference {worst}");
        // Two pixels of the same texture value, one in shadow and one in sun, each farther than
        // the radius (2 pixels at 32 rows) from the shadow's edge: the same input.
        let r = InputLight::radius_px(height);
        assert_eq!(r, 2);
        let pixel = |x: usize, y: usize| {
            (0..3)
                .map(|c| a[(c * height + y) * width + x])
                .collect::<Vec<_>>()
        };
        let (shadowed, sunlit) = (pixel(3, 10), pixel(3 + 22, 10));
        assert_eq!(
            (3 * 7 + 10 * 13) % 11,
            (25 * 7 + 10 * 13) % 11,
            "same texture value"
        );
        // Not exactly equal: the small constant added to a dark surround's brightness.
        for c in 0..3 {
            assert!(
                (shadowed[c] - sunlit[c]).abs() < 0.03,
                "{shadowed:?} against {sunlit:?}"
            );
        }
        let raw = normalised(&rgb, width, height)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(
            (raw[10 * width + 3] - raw[10 * width + 25]).abs() > 0.5,
            "the recorded input differs"
        );
    }

    #[test]
    fn recorded_lighting_leaves_the_input_as_it_is() {
        let x = Tensor::<4>::random(
            [2, 3, 5, 7],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &Device::default(),
        );
        let y = InputLight::Recorded.apply(x.clone());
        assert_eq!(x.into_data(), y.into_data());
    }
}
