//! Gaussian blur of the RGB image (torchvision's `GaussianBlur`: kernel sampled at integer
//! offsets, normalised, reflected borders).

use super::Sample;

/// The normalised 1-D Gaussian of odd size `kernel` and standard deviation `sigma`.
pub fn gaussian_kernel(kernel: usize, sigma: f64) -> Vec<f32> {
    let half = (kernel as f64 - 1.0) / 2.0;
    let raw: Vec<f64> = (0..kernel)
        .map(|i| (-0.5 * ((i as f64 - half) / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.iter().map(|v| (v / sum) as f32).collect()
}

fn reflect(i: i64, n: i64) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let m = i.rem_euclid(period);
    (if m < n { m } else { period - m }) as usize
}

/// Blurs the sample's RGB with a separable Gaussian.
pub fn gaussian_blur_rgb(sample: &mut Sample, kernel: usize, sigma: f64) {
    let weights = gaussian_kernel(kernel, sigma);
    let r = (kernel / 2) as i64;
    let (w, h) = (sample.width, sample.height);
    let mut rows = vec![0.0f32; sample.rgb.len()];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut s = 0.0;
                for (k, wt) in weights.iter().enumerate() {
                    let xx = reflect(x as i64 + k as i64 - r, w as i64);
                    s += wt * sample.rgb[(y * w + xx) * 3 + c];
                }
                rows[(y * w + x) * 3 + c] = s;
            }
        }
    }
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut s = 0.0;
                for (k, wt) in weights.iter().enumerate() {
                    let yy = reflect(y as i64 + k as i64 - r, h as i64);
                    s += wt * rows[(yy * w + x) * 3 + c];
                }
                sample.rgb[(y * w + x) * 3 + c] = s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::gradient;

    #[test]
    fn the_kernel_is_normalised_symmetric_and_hand_checked() {
        let k = gaussian_kernel(5, 1.0);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(k[0], k[4]);
        let raw = [(-2.0f64).exp(), (-0.5f64).exp(), 1.0];
        let sum = 2.0 * raw[0] + 2.0 * raw[1] + raw[2];
        assert!((k[2] as f64 - 1.0 / sum).abs() < 1e-6);
    }

    #[test]
    fn blur_keeps_constants_smooths_edges_and_leaves_depth_and_labels() {
        let mut flat = gradient(9, 6);
        flat.rgb.iter_mut().for_each(|v| *v = 0.4);
        let before = flat.clone();
        gaussian_blur_rgb(&mut flat, 5, 1.2);
        assert!(flat.rgb.iter().all(|v| (v - 0.4).abs() < 1e-6));
        assert_eq!((flat.depth, flat.label), (before.depth, before.label));
        let mut step = gradient(10, 3);
        for (i, v) in step.rgb.iter_mut().enumerate() {
            *v = if (i / 3) % 10 < 5 { 0.0 } else { 1.0 };
        }
        gaussian_blur_rgb(&mut step, 5, 1.0);
        let px = |x: usize| step.rgb[(10 + x) * 3];
        assert!(
            px(4) > 0.0 && px(4) < 0.5 && px(5) > 0.5 && px(5) < 1.0,
            "{} {}",
            px(4),
            px(5)
        );
        assert!(
            (px(4) + px(5) - 1.0).abs() < 1e-5,
            "symmetric about the edge"
        );
    }
}
