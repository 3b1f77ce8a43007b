//! Sensor models turning a rendered [`Frame`] into what a D455-like camera records: RGB with
//! noise, depth with range-dependent noise, edge and grazing dropouts and no return beyond range;
//! and the ground truth `gt/` images (true COT, surface class; [`cotnav_data::gt::NO_SURFACE`] for sky).

use super::locomotion::Locomotion;
use super::render::Frame;
use cotnav_data::camera::Camera;
use cotnav_data::gt::Surface;
use cotnav_data::images::{encode_cot, Gray16Image, Gray8Image, RgbImage};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Parameters of the depth sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthNoise {
    /// Standard deviation of the depth error at 1 m; it grows with the square of the depth,
    /// as for a stereo camera.
    pub sigma_at_1m: f64,
    /// Probability that a pixel has no return at random.
    pub random_dropout: f64,
    /// Probability of no return next to a depth discontinuity.
    pub edge_dropout: f64,
    /// Probability of no return at grazing incidence (|cos| < 0.12).
    pub grazing_dropout: f64,
}

impl Default for DepthNoise {
    fn default() -> Self {
        DepthNoise {
            sigma_at_1m: 0.0015,
            random_dropout: 0.005,
            edge_dropout: 0.5,
            grazing_dropout: 0.5,
        }
    }
}

/// The RGB image of `radiance` (a frame's [`Frame::color`], or its
/// [`Frame::color_unshadowed`]) with Gaussian sensor noise of `sigma` (in 8-bit levels).
pub fn sense_rgb(frame: &Frame, radiance: &[[f32; 3]], rng: &mut impl Rng, sigma: f64) -> RgbImage {
    let noise = Normal::new(0.0, sigma).expect("finite sigma");
    let mut bytes = Vec::with_capacity(radiance.len() * 3);
    for c in radiance {
        for &k in c {
            let value = k as f64 * 255.0 + noise.sample(rng);
            bytes.push(value.round().clamp(0.0, 255.0) as u8);
        }
    }
    RgbImage::from_raw(frame.width as u32, frame.height as u32, bytes)
        .expect("buffer of frame size")
}

/// The 16-bit depth image the sensor records.
pub fn sense_depth(
    frame: &Frame,
    camera: &Camera,
    rng: &mut impl Rng,
    params: &DepthNoise,
) -> Gray16Image {
    let (w, h) = (frame.width, frame.height);
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let mut raw = vec![0u16; w * h];
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let z = frame.depth_m[i] as f64;
            if z <= 0.0 {
                continue;
            }
            let left = if u > 0 {
                frame.depth_m[i - 1] as f64
            } else {
                z
            };
            let up = if v > 0 {
                frame.depth_m[i - w] as f64
            } else {
                z
            };
            let edge = (left - z).abs() > 0.04 * z || (up - z).abs() > 0.04 * z;
            let drop_p = params.random_dropout
                + if edge { params.edge_dropout } else { 0.0 }
                + if frame.incidence[i] < 0.12 {
                    params.grazing_dropout
                } else {
                    0.0
                };
            let noisy = z + params.sigma_at_1m * z * z * unit.sample(rng);
            if rng.random_bool(drop_p.min(1.0)) {
                continue;
            }
            raw[i] = camera.depth_raw(noisy);
        }
    }
    Gray16Image::from_raw(w as u32, h as u32, raw).expect("buffer of frame size")
}

/// The `gt/shadow/` image of a frame: [`cotnav_data::gt::Sunlight`] per pixel.
pub fn sunlight(frame: &Frame) -> Gray8Image {
    let values = frame.sunlight.iter().map(|&s| s as u8).collect();
    Gray8Image::from_raw(frame.width as u32, frame.height as u32, values)
        .expect("buffer of frame size")
}

/// The `gt/class/` image of a frame: the surface index per pixel wherever a surface is seen, at
/// any range ([`cotnav_data::gt::NO_SURFACE`] for sky).
pub fn class_image(frame: &Frame) -> Gray8Image {
    Gray8Image::from_raw(
        frame.width as u32,
        frame.height as u32,
        frame.surface.clone(),
    )
    .expect("buffer of frame size")
}

/// The true COT image of `frame` for `mode` (`gt/<id>.png` for the first mode,
/// `gt/modes/<mode>/<id>.png` for the others): the mode's COT of the surface each pixel sees
/// (terrain COT on the ground, `non_traversable_cot` on obstacles the mode cannot cross), 0
/// where it sees none within the depth range.
pub fn ground_truth(
    frame: &Frame,
    camera: &Camera,
    non_traversable_cot: f64,
    mode: Locomotion,
) -> Gray16Image {
    let cot = frame
        .surface
        .iter()
        .zip(&frame.depth_m)
        .map(|(&s, &z)| match Surface::from_index(s) {
            Some(surface) if camera.depth_in_range(z as f64) => {
                encode_cot(mode.cot(surface, non_traversable_cot))
            }
            _ => 0,
        })
        .collect();
    Gray16Image::from_raw(frame.width as u32, frame.height as u32, cot)
        .expect("buffer of frame size")
}
