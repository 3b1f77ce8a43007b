//! Batch normalisation on flex's f32 buffers in two passes each way: per-channel statistics
//! (sums in f64, channels in parallel), then one elementwise pass over the `[n, c]` planes.

use rayon::prelude::*;

/// Sizes of a batch-norm input `[n, c, ...]`: batch, channels, and pixels of one plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Planes {
    /// Batch size.
    pub batch: usize,
    /// Channels.
    pub channels: usize,
    /// Elements of one `[n, c]` plane (the product of the spatial sizes).
    pub pixels: usize,
}

impl Planes {
    /// The planes of a tensor of `shape` (rank 2 or more, channels second).
    pub fn of(shape: &[usize]) -> Self {
        Planes {
            batch: shape[0],
            channels: shape[1],
            pixels: shape[2..].iter().product(),
        }
    }

    /// Values per channel over which the statistics are taken.
    fn count(&self) -> usize {
        self.batch * self.pixels
    }

    /// The planes of channel `c`, in batch order.
    fn channel<'a>(&self, values: &'a [f32], c: usize) -> impl Iterator<Item = &'a [f32]> + 'a {
        let (pixels, stride) = (self.pixels, self.channels * self.pixels);
        (0..self.batch).map(move |n| &values[n * stride + c * pixels..][..pixels])
    }
}

/// Mean and biased variance of each channel of `x` (two passes, f64 sums).
pub fn statistics(p: &Planes, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let count = p.count().max(1) as f64;
    (0..p.channels)
        .into_par_iter()
        .map(|c| {
            let sum: f64 = p
                .channel(x, c)
                .map(|plane| plane.iter().map(|v| *v as f64).sum::<f64>())
                .sum();
            let mean = sum / count;
            let squares: f64 = p
                .channel(x, c)
                .map(|plane| {
                    plane
                        .iter()
                        .map(|v| (*v as f64 - mean).powi(2))
                        .sum::<f64>()
                })
                .sum();
            (mean as f32, (squares / count) as f32)
        })
        .unzip()
}

/// `x * scale[c] + shift[c]` for every plane: the normalisation once the statistics are folded
/// into one scale and shift per channel.
pub fn affine(p: &Planes, x: &[f32], scale: &[f32], shift: &[f32]) -> Vec<f32> {
    let mut y = vec![0.0f32; x.len()];
    y.par_chunks_exact_mut(p.pixels.max(1))
        .zip(x.par_chunks_exact(p.pixels.max(1)))
        .enumerate()
        .for_each(|(i, (y, x))| {
            let c = i % p.channels;
            let (a, b) = (scale[c], shift[c]);
            y.iter_mut().zip(x).for_each(|(y, x)| *y = x * a + b);
        });
    y
}

/// Per-channel scale `gamma / sqrt(var + eps)` and shift `beta - mean * scale`.
pub fn fold(
    gamma: &[f32],
    beta: &[f32],
    mean: &[f32],
    var: &[f32],
    eps: f64,
) -> (Vec<f32>, Vec<f32>) {
    gamma
        .iter()
        .zip(beta)
        .zip(mean.iter().zip(var))
        .map(|((g, b), (m, v))| {
            let scale = (*g as f64 / (*v as f64 + eps).sqrt()) as f32;
            (scale, b - m * scale)
        })
        .unzip()
}

/// The gradients `(dx, dgamma, dbeta)` of batch norm in training (batch statistics `mean`,
/// `var`) given the output gradient `dy`:
/// `dx = gamma * invstd * (dy - mean(dy) - xhat * mean(dy * xhat))`.
pub fn backward(
    p: &Planes,
    x: &[f32],
    dy: &[f32],
    gamma: &[f32],
    mean: &[f32],
    var: &[f32],
    eps: f64,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let invstd: Vec<f64> = var.iter().map(|v| 1.0 / (*v as f64 + eps).sqrt()).collect();
    let (dbeta, dgamma): (Vec<f64>, Vec<f64>) = (0..p.channels)
        .into_par_iter()
        .map(|c| {
            let m = mean[c] as f64;
            p.channel(x, c)
                .zip(p.channel(dy, c))
                .fold((0.0f64, 0.0f64), |(sum, dot), (x, dy)| {
                    let (s, d) = x.iter().zip(dy).fold((0.0f64, 0.0f64), |(s, d), (x, g)| {
                        let g = *g as f64;
                        (s + g, d + g * (*x as f64 - m))
                    });
                    (sum + s, dot + d)
                })
        })
        .unzip();
    let dgamma: Vec<f64> = dgamma.iter().zip(&invstd).map(|(d, i)| d * i).collect();
    let count = p.count().max(1) as f64;
    // dx = k * (dy - a - (x - mean) * b) per channel, with k = gamma * invstd,
    // a = mean(dy), b = invstd * mean(dy * xhat).
    let coefficients: Vec<(f32, f32, f32, f32)> = (0..p.channels)
        .map(|c| {
            let k = gamma[c] as f64 * invstd[c];
            let a = dbeta[c] / count;
            let b = invstd[c] * dgamma[c] / count;
            (k as f32, a as f32, b as f32, mean[c])
        })
        .collect();
    let mut dx = vec![0.0f32; x.len()];
    dx.par_chunks_exact_mut(p.pixels.max(1))
        .zip(
            x.par_chunks_exact(p.pixels.max(1))
                .zip(dy.par_chunks_exact(p.pixels.max(1))),
        )
        .enumerate()
        .for_each(|(i, (dx, (x, dy)))| {
            let (k, a, b, m) = coefficients[i % p.channels];
            dx.iter_mut()
                .zip(x.iter().zip(dy))
                .for_each(|(dx, (x, dy))| *dx = k * (dy - a - (x - m) * b));
        });
    let to_f32 = |v: Vec<f64>| v.into_iter().map(|v| v as f32).collect();
    (dx, to_f32(dgamma), to_f32(dbeta))
}
