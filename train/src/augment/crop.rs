//! Random resized crop (torchvision's `RandomResizedCrop`): a window of random area share and
//! aspect ratio, resampled back to the sample's size, bilinear for RGB and nearest for depth and
//! labels.

use super::Sample;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Crop ranges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CropParams {
    /// Range of the crop's share of the image area.
    pub scale: [f64; 2],
    /// Range of the crop's aspect ratio (width / height).
    pub ratio: [f64; 2],
}

impl Default for CropParams {
    fn default() -> Self {
        CropParams {
            scale: [0.5, 1.0],
            ratio: [0.8, 1.2],
        }
    }
}

/// A crop window: left, top, width, height in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
}

/// torchvision's window choice: up to 10 draws of area share and log-uniform ratio, else the
/// centre crop with the ratio clamped.
pub fn crop_window(width: usize, height: usize, params: &CropParams, rng: &mut impl Rng) -> Window {
    let area = (width * height) as f64;
    let (lr0, lr1) = (params.ratio[0].ln(), params.ratio[1].ln());
    for _ in 0..10 {
        let target = area * rng.random_range(params.scale[0]..=params.scale[1]);
        let aspect = rng.random_range(lr0..=lr1).exp();
        let w = (target * aspect).sqrt().round() as usize;
        let h = (target / aspect).sqrt().round() as usize;
        if w > 0 && h > 0 && w <= width && h <= height {
            return Window {
                x: rng.random_range(0..=width - w),
                y: rng.random_range(0..=height - h),
                w,
                h,
            };
        }
    }
    let in_ratio = width as f64 / height as f64;
    let (w, h) = if in_ratio < params.ratio[0] {
        (width, (width as f64 / params.ratio[0]).round() as usize)
    } else if in_ratio > params.ratio[1] {
        ((height as f64 * params.ratio[1]).round() as usize, height)
    } else {
        (width, height)
    };
    Window {
        x: (width - w) / 2,
        y: (height - h) / 2,
        w,
        h,
    }
}

/// The window resampled to the sample's size.
pub fn resized_crop(s: &Sample, win: Window) -> Sample {
    let (w, h) = (s.width, s.height);
    let mut out = Sample {
        width: w,
        height: h,
        rgb: vec![0.0; w * h * 3],
        depth: vec![0.0; w * h],
        label: vec![0.0; s.label.len()],
    };
    let n = w * h;
    let (sx, sy) = (win.w as f64 / w as f64, win.h as f64 / h as f64);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let fx = win.x as f64 + (x as f64 + 0.5) * sx - 0.5;
            let fy = win.y as f64 + (y as f64 + 0.5) * sy - 0.5;
            let nx = (fx.round().max(win.x as f64) as usize).min(win.x + win.w - 1);
            let ny = (fy.round().max(win.y as f64) as usize).min(win.y + win.h - 1);
            out.depth[i] = s.depth[ny * w + nx];
            for plane in 0..s.modes() {
                out.label[plane * n + i] = s.label[plane * n + ny * w + nx];
            }
            let cx = fx.clamp(0.0, (w - 1) as f64);
            let cy = fy.clamp(0.0, (h - 1) as f64);
            let (x0, y0) = (cx.floor() as usize, cy.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (ax, ay) = ((cx - x0 as f64) as f32, (cy - y0 as f64) as f32);
            for c in 0..3 {
                let v = |xx: usize, yy: usize| s.rgb[(yy * w + xx) * 3 + c];
                let top = v(x0, y0) + (v(x1, y0) - v(x0, y0)) * ax;
                let bottom = v(x0, y1) + (v(x1, y1) - v(x0, y1)) * ax;
                out.rgb[i * 3 + c] = top + (bottom - top) * ay;
            }
        }
    }
    out
}

/// A random resized crop of `s`.
pub fn random_resized_crop(s: &Sample, params: &CropParams, rng: &mut impl Rng) -> Sample {
    resized_crop(s, crop_window(s.width, s.height, params, rng))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;
    use rand::SeedableRng;

    #[test]
    fn the_full_window_is_the_identity() {
        let s = gradient(12, 8);
        assert_eq!(
            resized_crop(
                &s,
                Window {
                    x: 0,
                    y: 0,
                    w: 12,
                    h: 8
                }
            ),
            s
        );
    }

    #[test]
    fn a_half_window_doubles_and_labels_stay_nearest() {
        let s = gradient(12, 8);
        let out = resized_crop(
            &s,
            Window {
                x: 6,
                y: 4,
                w: 6,
                h: 4,
            },
        );
        // Output pixel (3, 3) maps to source column 6 + 3.5 * 0.5 - 0.5 = 7.25 and row
        // 4 + 3.5 * 0.5 - 0.5 = 5.25: nearest (7, 5).
        assert_eq!(out.label[3 * 12 + 3], s.label[5 * 12 + 7]);
        assert_eq!(out.depth[3 * 12 + 3], s.depth[5 * 12 + 7]);
        let values: std::collections::BTreeSet<u32> = s.label.iter().map(|v| v.to_bits()).collect();
        assert!(out.label.iter().all(|v| values.contains(&v.to_bits())));
    }

    #[test]
    fn windows_respect_the_ranges() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..200 {
            let w = crop_window(160, 120, &CropParams::default(), &mut rng);
            let share = (w.w * w.h) as f64 / (160.0 * 120.0);
            let ratio = w.w as f64 / w.h as f64;
            assert!(w.x + w.w <= 160 && w.y + w.h <= 120);
            assert!((0.48..=1.0).contains(&share), "{share}");
            assert!((0.78..=1.22).contains(&ratio) || share > 0.99, "{ratio}");
        }
    }
}
