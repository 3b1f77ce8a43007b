//! Lens distortion and rectification: a recorded camera whose images are not those of a pinhole
//! camera (sensor_msgs/CameraInfo's `distortion_model` and `D`, a TUM freiburg1 camera's d0-d4)
//! is turned into one, as ROS's image_proc rectifies `image_raw` into `image_rect`: each pixel of
//! the rectified camera (intrinsics P, rotated by R from the raw camera) takes the raw image where
//! its ray lands through K and the distortion. Colour is sampled bilinearly, depth at the nearest
//! raw pixel (never blended across an edge) and rescaled to the rectified camera's z; a pixel
//! whose ray lands outside the raw image is black, and has no depth.
//!
//! The models are OpenCV's, which ROS's camera calibration writes: `plumb_bob` (Brown-Conrady:
//! k1, k2, p1, p2, k3), `rational_polynomial` (k1 to k6 with p1, p2) and `equidistant`
//! (fisheye, Kannala-Brandt: k1 to k4).
//!
//! # Example
//!
//! A barrel-distorted camera: the ray of the rectified corner pixel lands nearer the centre of
//! the raw image.
//! ```
//! use cotnav_ingest::rectify::{CalibratedCamera, Distortion, Intrinsics};
//! let k = Intrinsics { fx: 100.0, fy: 100.0, cx: 50.0, cy: 40.0 };
//! let camera = CalibratedCamera::monocular(100, 80, k, Some(Distortion::PlumbBob([-0.2, 0.0, 0.0, 0.0, 0.0])));
//! let ((u, v), _) = camera.raw_pixel(0.0, 0.0);
//! assert!(u > 0.0 && v > 0.0);
//! assert!(camera.largest_shift_px() > 1.0);
//! ```

use cotnav_data::images::{Gray16Image, RgbImage};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

/// A lens distortion model with its coefficients, in OpenCV's order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// `plumb_bob`: radial k1, k2, tangential p1, p2, radial k3.
    PlumbBob([f64; 5]),
    /// `rational_polynomial`: k1, k2, p1, p2, k3, k4, k5, k6 (radial as a ratio of polynomials).
    RationalPolynomial([f64; 8]),
    /// `equidistant` (fisheye): k1, k2, k3, k4 of the angle's polynomial.
    Equidistant([f64; 4]),
}

/// Why a camera's distortion cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistortionError {
    /// An unknown model with coefficients that are not all zero.
    #[error(
        "distortion_model plumb_bob (5 coefficients), rational_polynomial (8) or equidistant (4), \
         found `{model}` with D = {d:?}"
    )]
    Model {
        /// The model's name.
        model: String,
        /// Its coefficients.
        d: Vec<f64>,
    },
    /// A known model with another number of coefficients, or ones that are not finite.
    #[error("{model} with {expected} finite coefficients in D, found {d:?}")]
    Coefficients {
        /// The model's name.
        model: String,
        /// How many it takes.
        expected: usize,
        /// What was found.
        d: Vec<f64>,
    },
}

impl Distortion {
    /// The distortion of a CameraInfo's `distortion_model` and `D`; `None` where D is empty or
    /// all zeros (a pinhole camera). Trailing zeros past a model's coefficients are accepted
    /// (some drivers pad plumb_bob to 8).
    pub fn from_camera_info(model: &str, d: &[f64]) -> Result<Option<Self>, DistortionError> {
        if d.iter().all(|&c| c == 0.0) {
            return Ok(None);
        }
        let expected = match model {
            "plumb_bob" => 5,
            "rational_polynomial" => 8,
            "equidistant" | "fisheye" => 4,
            _ => {
                return Err(DistortionError::Model {
                    model: model.into(),
                    d: d.to_vec(),
                })
            }
        };
        let refused = || DistortionError::Coefficients {
            model: model.into(),
            expected,
            d: d.to_vec(),
        };
        if d.iter().any(|c| !c.is_finite())
            || d.len() < expected.min(4)
            || d[expected.min(d.len())..].iter().any(|&c| c != 0.0)
        {
            return Err(refused());
        }
        let mut c = [0.0; 8];
        c[..expected.min(d.len())].copy_from_slice(&d[..expected.min(d.len())]);
        Ok(Some(match expected {
            5 => Distortion::PlumbBob([c[0], c[1], c[2], c[3], c[4]]),
            8 => Distortion::RationalPolynomial(c),
            _ => Distortion::Equidistant([c[0], c[1], c[2], c[3]]),
        }))
    }

    /// Where the lens puts the ideal normalised image point (x, y) (x = X / Z, y = Y / Z).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let (k, p1, p2) = match *self {
            Distortion::Equidistant([k1, k2, k3, k4]) => {
                let r = r2.sqrt();
                if r < 1e-12 {
                    return (x, y);
                }
                let theta = r.atan();
                let t2 = theta * theta;
                let theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
                return (x * theta_d / r, y * theta_d / r);
            }
            Distortion::PlumbBob([k1, k2, p1, p2, k3]) => ([k1, k2, k3, 0.0, 0.0, 0.0], p1, p2),
            Distortion::RationalPolynomial([k1, k2, p1, p2, k3, k4, k5, k6]) => {
                ([k1, k2, k3, k4, k5, k6], p1, p2)
            }
        };
        let radial = (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2])))
            / (1.0 + r2 * (k[3] + r2 * (k[4] + r2 * k[5])));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }
}

/// A camera as its calibration gives it: the raw images' K and distortion, and the rectified
/// camera's rotation R (raw to rectified) and intrinsics P, all at one image size.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibratedCamera {
    /// Image width in pixels (raw and rectified).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The raw camera's intrinsics (CameraInfo's K).
    pub k: Intrinsics,
    /// The raw camera's lens distortion, `None` for none.
    pub distortion: Option<Distortion>,
    /// The rotation from the raw camera's frame to the rectified one (identity for one camera).
    pub r: Matrix3<f64>,
    /// The rectified camera's intrinsics (CameraInfo's P).
    pub p: Intrinsics,
}

impl CalibratedCamera {
    /// One camera rectified in place: R the identity, P = K.
    pub fn monocular(
        width: u32,
        height: u32,
        k: Intrinsics,
        distortion: Option<Distortion>,
    ) -> Self {
        Self {
            width,
            height,
            k,
            distortion,
            r: Matrix3::identity(),
            p: k,
        }
    }

    /// The raw image point the rectified pixel (u, v) sees, and the factor that turns a raw
    /// depth (along the raw camera's z) there into the rectified camera's z.
    pub fn raw_pixel(&self, u: f64, v: f64) -> ((f64, f64), f64) {
        let ray = Vector3::new(
            (u - self.p.cx) / self.p.fx,
            (v - self.p.cy) / self.p.fy,
            1.0,
        );
        let raw = self.r.transpose() * ray;
        let (x, y) = (raw.x / raw.z, raw.y / raw.z);
        let (xd, yd) = match &self.distortion {
            Some(d) => d.distort(x, y),
            None => (x, y),
        };
        (
            (self.k.fx * xd + self.k.cx, self.k.fy * yd + self.k.cy),
            1.0 / raw.z,
        )
    }

    /// How far, at most, a rectified pixel samples the raw image from its own position (pixels),
    /// over the border and a grid inside: below half a pixel the raw images are already
    /// the rectified camera's.
    pub fn largest_shift_px(&self) -> f64 {
        let (w, h) = (self.width as f64 - 1.0, self.height as f64 - 1.0);
        let steps = 32;
        let mut worst = 0.0f64;
        for i in 0..=steps {
            for j in 0..=steps {
                let (u, v) = (w * i as f64 / steps as f64, h * j as f64 / steps as f64);
                let ((ru, rv), _) = self.raw_pixel(u, v);
                worst = worst.max((ru - u).hypot(rv - v));
            }
        }
        worst
    }
}

/// Fixed-point shift of the bilinear weights.
const WEIGHT_SHIFT: u32 = 14;

/// The rectification map of one camera: for every rectified pixel, the raw pixels it samples
/// and their weights, its nearest raw pixel, and the depth factor there; made once per
/// recording.
#[derive(Debug, Clone)]
pub struct Rectification {
    width: u32,
    height: u32,
    /// Per rectified pixel: the raw pixel indices of its bilinear neighbours (top left, top
    /// right, bottom left, bottom right) and their weights summing to 2^WEIGHT_SHIFT; all
    /// weights 0 where its ray leaves the raw image.
    bilinear: Vec<([u32; 4], [u16; 4])>,
    /// Per rectified pixel: the nearest raw pixel's index, `u32::MAX` where its ray leaves the
    /// raw image.
    nearest: Vec<u32>,
    /// The depth factor per rectified pixel, `None` where R is the identity (factor 1).
    depth_factor: Option<Vec<f32>>,
}

impl Rectification {
    /// The map of `camera`.
    pub fn new(camera: &CalibratedCamera) -> Self {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut bilinear = vec![([0u32; 4], [0u16; 4]); w * h];
        let mut nearest = vec![u32::MAX; w * h];
        let mut factor = vec![1.0f32; w * h];
        let inside =
            |x: f32, y: f32| x >= 0.0 && y >= 0.0 && x <= (w - 1) as f32 && y <= (h - 1) as f32;
        let one = 1u32 << WEIGHT_SHIFT;
        bilinear
            .par_chunks_mut(w.max(1))
            .zip(nearest.par_chunks_mut(w.max(1)))
            .zip(factor.par_chunks_mut(w.max(1)))
            .enumerate()
            .for_each(|(v, ((bilinear, nearest), factor))| {
                for u in 0..w {
                    let ((ru, rv), f) = camera.raw_pixel(u as f64, v as f64);
                    let (ru, rv) = (ru as f32, rv as f32);
                    factor[u] = f as f32;
                    // Truncation rounds the non-negative values below (f32::round is a call into
                    // libm on the baseline x86-64 target).
                    let (nx, ny) = (ru + 0.5, rv + 0.5);
                    if nx >= 0.0 && ny >= 0.0 && nx < w as f32 && ny < h as f32 {
                        nearest[u] = (ny as usize * w + nx as usize) as u32;
                    }
                    if !inside(ru, rv) {
                        continue;
                    }
                    let (x0, y0) = (ru as usize, rv as usize);
                    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                    let weight = |f: f32| (f * one as f32 + 0.5) as u32;
                    let (right, bottom) = (weight(ru - x0 as f32), weight(rv - y0 as f32));
                    let (left, top) = (one - right, one - bottom);
                    let share = |p: u32, q: u32| ((p * q + (one >> 1)) >> WEIGHT_SHIFT) as u16;
                    let (tl, tr, bl) = (share(left, top), share(right, top), share(left, bottom));
                    let br = (one as u16).saturating_sub(tl + tr + bl);
                    let at = |x: usize, y: usize| (y * w + x) as u32;
                    bilinear[u] = (
                        [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)],
                        [tl, tr, bl, br],
                    );
                }
            });
        Self {
            width: camera.width,
            height: camera.height,
            bilinear,
            nearest,
            depth_factor: (camera.r != Matrix3::identity()).then_some(factor),
        }
    }

    /// The rectified colour image of a raw one (bilinear; black where the ray leaves the image).
    pub fn rgb(&self, raw: &RgbImage) -> RgbImage {
        let w = self.width as usize;
        let data = raw.as_raw();
        let mut out = vec![0u8; w * self.height as usize * 3];
        let half = 1u32 << (WEIGHT_SHIFT - 1);
        out.par_chunks_mut(w * 3)
            .zip(self.bilinear.par_chunks(w))
            .for_each(|(row, map)| {
                for (px, (at, weight)) in row.chunks_exact_mut(3).zip(map) {
                    for (c, value) in px.iter_mut().enumerate() {
                        let sum: u32 = (0..4)
                            .map(|i| u32::from(data[at[i] as usize * 3 + c]) * u32::from(weight[i]))
                            .sum();
                        *value = ((sum + half) >> WEIGHT_SHIFT) as u8;
                    }
                }
            });
        RgbImage::from_raw(self.width, self.height, out).expect("image size")
    }

    /// The rectified depth image of a raw one: the nearest raw pixel's depth, along the
    /// rectified camera's z (0, no return, where the ray leaves the image).
    pub fn depth(&self, raw: &Gray16Image) -> Gray16Image {
        let data = raw.as_raw();
        let mut out = vec![0u16; self.nearest.len()];
        out.par_chunks_mut(self.width as usize)
            .zip(self.nearest.par_chunks(self.width as usize))
            .enumerate()
            .for_each(|(y, (row, nearest))| {
                for (x, (d, &at)) in row.iter_mut().zip(nearest).enumerate() {
                    let Some(&raw) = data.get(at as usize) else {
                        continue;
                    };
                    *d = match &self.depth_factor {
                        Some(f) if raw != 0 => {
                            let factor = f[y * self.width as usize + x];
                            (f32::from(raw) * factor + 0.5).clamp(1.0, 65535.0) as u16
                        }
                        _ => raw,
                    };
                }
            });
        Gray16Image::from_raw(self.width, self.height, out).expect("image size")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Intrinsics = Intrinsics {
        fx: 200.0,
        fy: 180.0,
        cx: 80.0,
        cy: 60.0,
    };

    /// The models' formulas worked out by hand at one point.
    #[test]
    fn each_model_distorts_a_point_as_its_formula_says() {
        let (x, y) = (0.3, -0.2);
        // r^2 = 0.13; radial 1 - 0.2 * 0.13 + 0.05 * 0.0169 = 0.974845; tangential with
        // p1 = 0.01, p2 = -0.02: x += 2 p1 x y + p2 (r^2 + 2 x^2) = -0.0012 - 0.0062,
        // y += p1 (r^2 + 2 y^2) + 2 p2 x y = 0.0021 + 0.0024.
        let bob = Distortion::PlumbBob([-0.2, 0.05, 0.01, -0.02, 0.0]);
        let (xd, yd) = bob.distort(x, y);
        assert!((xd - (0.3 * 0.974845 - 0.0074)).abs() < 1e-12, "{xd}");
        assert!((yd - (-0.2 * 0.974845 + 0.0045)).abs() < 1e-12, "{yd}");
        // rational: (1 + 0.1 r^2) / (1 + 0.5 r^2) = 1.013 / 1.065.
        let rational = Distortion::RationalPolynomial([0.1, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0]);
        let (xr, _) = rational.distort(x, y);
        assert!((xr - 0.3 * 1.013 / 1.065).abs() < 1e-12, "{xr}");
        // equidistant: theta = atan(r), theta_d = theta (1 + 0.1 theta^2), scaled by theta_d / r.
        let fisheye = Distortion::Equidistant([0.1, 0.0, 0.0, 0.0]);
        let r = 0.13f64.sqrt();
        let theta = r.atan();
        let (xf, yf) = fisheye.distort(x, y);
        let scale = theta * (1.0 + 0.1 * theta * theta) / r;
        assert!((xf - x * scale).abs() < 1e-12 && (yf - y * scale).abs() < 1e-12);
        assert_eq!(fisheye.distort(0.0, 0.0), (0.0, 0.0));
    }

    #[test]
    fn camera_info_distortions_are_read_or_refused_by_model() {
        let read = |m: &str, d: &[f64]| Distortion::from_camera_info(m, d);
        assert_eq!(read("plumb_bob", &[0.0; 5]), Ok(None));
        assert_eq!(read("", &[]), Ok(None));
        assert_eq!(read("whatever", &[0.0; 3]), Ok(None));
        assert_eq!(
            read("plumb_bob", &[0.1, 0.2, 0.3, 0.4, 0.5, 0.0, 0.0, 0.0]),
            Ok(Some(Distortion::PlumbBob([0.1, 0.2, 0.3, 0.4, 0.5])))
        );
        assert_eq!(
            read("plumb_bob", &[0.1, 0.2, 0.0, 0.0]),
            Ok(Some(Distortion::PlumbBob([0.1, 0.2, 0.0, 0.0, 0.0])))
        );
        assert_eq!(
            read("equidistant", &[0.1, 0.0, 0.0, 0.02]),
            Ok(Some(Distortion::Equidistant([0.1, 0.0, 0.0, 0.02])))
        );
        assert!(matches!(
            read("plumb_bob", &[0.1, 0.2, 0.0, 0.0, 0.0, 0.3]),
            Err(DistortionError::Coefficients { expected: 5, .. })
        ));
        assert!(matches!(
            read("plumb_bob", &[f64::NAN, 0.0, 0.0, 0.0, 0.0]),
            Err(DistortionError::Coefficients { .. })
        ));
        let err = read("kannala", &[0.1]).unwrap_err();
        assert!(
            err.to_string().starts_with("distortion_model plumb_bob"),
            "{err}"
        );
    }

    #[test]
    fn a_pinhole_camera_is_its_own_rectification_bit_for_bit() {
        let camera = CalibratedCamera::monocular(160, 120, K, None);
        assert!(camera.largest_shift_px() < 1e-9);
        let map = Rectification::new(&camera);
        let rgb = RgbImage::from_fn(160, 120, |x, y| {
            image::Rgb([x as u8, y as u8, (x * y) as u8])
        });
        let depth = Gray16Image::from_fn(160, 120, |x, y| image::Luma([(x * 300 + y) as u16]));
        assert_eq!(map.rgb(&rgb), rgb);
        assert_eq!(map.depth(&depth), depth);
    }

    /// Rectifying with P shifted by 10 pixels along x from K: the rectified image is the raw one
    /// moved 10 pixels, black (no depth) where the raw image ends; a rotation R scales depth.
    #[test]
    fn the_rectified_camera_p_and_rotation_r_move_and_rescale_the_image() {
        let mut camera = CalibratedCamera::monocular(160, 120, K, None);
        camera.p.cx += 10.0;
        assert!((camera.largest_shift_px() - 10.0).abs() < 1e-9);
        let map = Rectification::new(&camera);
        let rgb = RgbImage::from_fn(160, 120, |x, y| image::Rgb([x as u8, y as u8, 7]));
        let out = map.rgb(&rgb);
        assert_eq!(out.get_pixel(50, 30).0, [40, 30, 7]);
        assert_eq!(out.get_pixel(5, 30).0, [0, 0, 0]);
        let depth = Gray16Image::from_fn(160, 120, |x, _| image::Luma([1000 + x as u16]));
        let d = map.depth(&depth);
        assert_eq!(d.get_pixel(50, 30).0, [1040]);
        assert_eq!(d.get_pixel(9, 30).0, [0]);
        // A rotation of the rectified camera about y: the rectified centre's ray is the raw
        // ray at angle a, whose raw z is cos(a) of its length: z_rect = z_raw / cos(a).
        let a = 0.1f64;
        let mut rotated = CalibratedCamera::monocular(160, 120, K, None);
        rotated.r = *nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix();
        let ((u, _), factor) = rotated.raw_pixel(K.cx, K.cy);
        assert!((u - (K.cx - K.fx * a.tan())).abs() < 1e-9, "{u}");
        assert!((factor - 1.0 / a.cos()).abs() < 1e-12, "{factor}");
    }
}
