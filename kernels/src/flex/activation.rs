//! GELU and the softmax of the last axis on flex's f32 buffers, eight lanes at a time with
//! `wide`'s vectorised exp; flex's own call libm's scalar erf and exp once per element. Chunks
//! and rows run in parallel, each computed in one fixed order, so the result does not depend on
//! the thread count.

use rayon::prelude::*;
use wide::f32x8;

/// Elements per parallel task of the elementwise GELU.
const CHUNK: usize = 1 << 14;

/// erf of each lane and the Gaussian `exp(-z²)` it was computed from: Abramowitz and Stegun
/// 7.1.26, |error| ≤ 1.5e-7 (f32 has 1.2e-7 of relative precision at 1).
fn erf_and_gaussian(z: f32x8) -> (f32x8, f32x8) {
    let a = z.abs();
    // A division: `recip` is the approximate reciprocal (12 bits) of the SSE/AVX instruction.
    let t = f32x8::ONE / (f32x8::ONE + f32x8::splat(0.327_591_1) * a);
    let poly = t
        * (f32x8::splat(0.254_829_6)
            + t * (f32x8::splat(-0.284_496_74)
                + t * (f32x8::splat(1.421_413_7)
                    + t * (f32x8::splat(-1.453_152) + t * f32x8::splat(1.061_405_4)))));
    let gaussian = (-(a * a)).exp();
    ((f32x8::ONE - poly * gaussian).copysign(z), gaussian)
}

/// GELU of each lane, `x / 2 · (1 + erf(x / √2))`.
fn gelu8(x: f32x8) -> f32x8 {
    let (erf, _) = erf_and_gaussian(x * f32x8::splat(std::f32::consts::FRAC_1_SQRT_2));
    f32x8::splat(0.5) * x * (f32x8::ONE + erf)
}

/// The gradient through GELU of each lane given the output's, `g · (Φ(x) + x φ(x))`: the
/// normal distribution's CDF `Φ(x) = (1 + erf(x / √2)) / 2` and its density `φ(x) = exp(-x² /
/// 2) / √(2π)`, whose exponential is the one erf was computed from.
fn gelu_grad8(x: f32x8, g: f32x8) -> f32x8 {
    let (erf, gaussian) = erf_and_gaussian(x * f32x8::splat(std::f32::consts::FRAC_1_SQRT_2));
    let inverse_sqrt_2pi = f32x8::splat(0.398_942_3);
    g * (f32x8::splat(0.5) * (f32x8::ONE + erf) + x * gaussian * inverse_sqrt_2pi)
}

/// Applies `f` to `values` eight at a time, the last partial group padded with zeros.
fn lanes(values: &[f32], out: &mut [f32], f: impl Fn(f32x8) -> f32x8) {
    pairs(values, values, out, |x, _| f(x));
}

/// Applies `f` to `a` and `b` (of one length) eight pairs at a time, the last partial group
/// padded with zeros.
fn pairs(a: &[f32], b: &[f32], out: &mut [f32], f: impl Fn(f32x8, f32x8) -> f32x8) {
    let group = |v: &[f32]| f32x8::new(v.try_into().expect("8 lanes"));
    let (mut a8, mut b8) = (a.chunks_exact(8), b.chunks_exact(8));
    let mut out8 = out.chunks_exact_mut(8);
    for ((a, b), y) in (&mut a8).zip(&mut b8).zip(&mut out8) {
        y.copy_from_slice(&f(group(a), group(b)).to_array());
    }
    let (a, b, y) = (a8.remainder(), b8.remainder(), out8.into_remainder());
    if !a.is_empty() {
        let (mut pa, mut pb) = ([0.0f32; 8], [0.0f32; 8]);
        pa[..a.len()].copy_from_slice(a);
        pb[..b.len()].copy_from_slice(b);
        y.copy_from_slice(&f(f32x8::new(pa), f32x8::new(pb)).to_array()[..a.len()]);
    }
}

/// The exact GELU, `x Φ(x)`, of every value.
pub fn gelu(x: &[f32]) -> Vec<f32> {
    let mut y = vec![0.0f32; x.len()];
    y.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .for_each(|(y, x)| lanes(x, y, gelu8));
    y
}

/// The gradient through the exact GELU of every value of `x`, given the output's (`grad`, of
/// the same length).
pub fn gelu_grad(x: &[f32], grad: &[f32]) -> Vec<f32> {
    assert_eq!(x.len(), grad.len(), "gelu_grad: one gradient per value");
    let mut y = vec![0.0f32; x.len()];
    y.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK).zip(grad.par_chunks(CHUNK)))
        .for_each(|(y, (x, g))| pairs(x, g, y, gelu_grad8));
    y
}

/// `softmax(scale · row)` of every row of `row` values (the last axis of a contiguous tensor):
/// the row's maximum subtracted before the exponential, as burn's softmax does.
pub fn softmax_rows(x: &[f32], row: usize, scale: f32) -> Vec<f32> {
    let mut y = vec![0.0f32; x.len()];
    if row == 0 {
        return y;
    }
    // Enough rows per task that a short row does not cost a task of its own.
    let rows_per_task = (CHUNK / row).max(1);
    y.par_chunks_mut(row * rows_per_task)
        .zip(x.par_chunks(row * rows_per_task))
        .for_each(|(y, x)| {
            for (y, x) in y.chunks_exact_mut(row).zip(x.chunks_exact(row)) {
                softmax_row(x, y, scale);
            }
        });
    y
}

/// `softmax(scale · x)` into `y`.
fn softmax_row(x: &[f32], y: &mut [f32], scale: f32) {
    let top = x
        .iter()
        .map(|v| v * scale)
        .fold(f32::NEG_INFINITY, f32::max);
    let (top, scale8) = (f32x8::splat(top), f32x8::splat(scale));
    lanes(x, y, |v| (v * scale8 - top).exp());
    let mut sums = f32x8::ZERO;
    let mut groups = y.chunks_exact(8);
    for g in &mut groups {
        sums += f32x8::new(g.try_into().expect("8 lanes"));
    }
    let total = sums.reduce_add() + groups.remainder().iter().sum::<f32>();
    let inverse = 1.0 / total;
    y.iter_mut().for_each(|v| *v *= inverse);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf in f64 by its Taylor series (|x| ≤ 4.3, 120 terms: the cancellation of its largest
    /// terms, about 1e7, leaves errors near 1e-9).
    fn erf_f64(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..120 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn gelu_is_x_phi_x_within_f32_precision() {
        // -6..6 in steps of 0.01 (1201 values: the last group of eight is partial).
        let x: Vec<f32> = (0..=1200).map(|i| -6.0 + i as f32 * 0.01).collect();
        let y = gelu(&x);
        for (x, y) in x.iter().zip(&y) {
            let x = *x as f64;
            let exact = 0.5 * x * (1.0 + erf_f64(x / std::f64::consts::SQRT_2));
            assert!(
                (*y as f64 - exact).abs() <= 2e-7 * x.abs().max(1.0),
                "gelu({x}) = {y}, expected {exact}"
            );
        }
    }

    #[test]
    fn gelu_grad_is_the_cdf_plus_x_times_the_density_within_f32_precision() {
        // -6..6 in steps of 0.01 against output gradients of either sign, some zero.
        let x: Vec<f32> = (0..=1200).map(|i| -6.0 + i as f32 * 0.01).collect();
        let g: Vec<f32> = (0..=1200)
            .map(|i| ((i * 37 % 11) as f32 - 5.0) * 0.3)
            .collect();
        let dx = gelu_grad(&x, &g);
        for ((x, g), dx) in x.iter().zip(&g).zip(&dx) {
            let (x, g) = (*x as f64, *g as f64);
            let cdf = 0.5 * (1.0 + erf_f64(x / std::f64::consts::SQRT_2));
            let density = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let exact = g * (cdf + x * density);
            assert!(
                (*dx as f64 - exact).abs() <= 3e-7 * g.abs(),
                "gelu'({x}) · {g} = {dx}, expected {exact}"
            );
        }
    }

    #[test]
    fn softmax_rows_match_the_formula_and_sum_to_one() {
        // Rows of 13 (one full group of eight and a partial one), values up to ±40 so the
        // maximum must be subtracted for exp not to overflow.
        let row = 13;
        let x: Vec<f32> = (0..row * 7)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.8)
            .collect();
        let scale = 0.7;
        let y = softmax_rows(&x, row, scale);
        for (x, y) in x.chunks(row).zip(y.chunks(row)) {
            let top = x
                .iter()
                .fold(f64::NEG_INFINITY, |m, v| m.max(*v as f64 * scale as f64));
            let e: Vec<f64> = x
                .iter()
                .map(|v| (*v as f64 * scale as f64 - top).exp())
                .collect();
            let total: f64 = e.iter().sum();
            for (y, e) in y.iter().zip(&e) {
                assert!(
                    (*y as f64 - e / total).abs() <= 1e-6,
                    "{y} vs {}",
                    e / total
                );
            }
            assert!((y.iter().map(|v| *v as f64).sum::<f64>() - 1.0).abs() <= 1e-6);
        }
    }
}
