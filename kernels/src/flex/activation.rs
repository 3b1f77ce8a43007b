//! GELU and the softmax of the last axis on flex's f32 buffers, eight lanes at a time with
//! `wide`'s vectorised exp; flex's own call libm's scalar erf and exp once per element. Chunks
//! and rows run in parallel, each computed in one fixed order, so the result does not depend on
//! the thread count.

use rayon::prelude::*;
use wide::f32x8;

/// Elements per parallel task of the elementwise GELU.
const CHUNK: usize = 1 << 14;

/// erf of each lane: Abramowitz and Stegun 7.1.26, |error| ≤ 1.5e-7 (f32 has 1.2e-7 of
/// relative precision at 1).
fn erf(x: f32x8) -> f32x8 {
    let a = x.abs();
    // A division: `recip` is the approximate reciprocal (12 bits) of the SSE/AVX instruction.
    let t = f32x8::ONE / (f32x8::ONE + f32x8::splat(0.327_591_1) * a);
    let poly = t
        * (f32x8::splat(0.254_829_6)
            + t * (f32x8::splat(-0.284_496_74)
                + t * (f32x8::splat(1.421_413_7)
                    + t * (f32x8::splat(-1.453_152) + t * f32x8::splat(1.061_405_4)))));
    (f32x8::ONE - poly * (-(a * a)).exp()).copysign(x)
}

/// GELU of each lane, `x / 2 · (1 + erf(x / √2))`.
fn gelu8(x: f32x8) -> f32x8 {
    f32x8::splat(0.5) * x * (f32x8::ONE + erf(x * f32x8::splat(std::f32::consts::FRAC_1_SQRT_2)))
}

/// Applies `f` to `values` eight at a time, the last partial group padded with zeros.
fn lanes(values: &[f32], out: &mut [f32], f: impl Fn(f32x8) -> f32x8) {
    let mut input = values.chunks_exact(8);
    let mut output = out.chunks_exact_mut(8);
    for (x, y) in (&mut input).zip(&mut output) {
        y.copy_from_slice(&f(f32x8::new(x.try_into().expect("8 lanes"))).to_array());
    }
    let (x, y) = (input.remainder(), output.into_remainder());
    if !x.is_empty() {
        let mut padded = [0.0f32; 8];
        padded[..x.len()].copy_from_slice(x);
        y.copy_from_slice(&f(f32x8::new(padded)).to_array()[..x.len()]);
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
