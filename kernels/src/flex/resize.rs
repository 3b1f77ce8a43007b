//! Bilinear resampling of NCHW f32 planes with PyTorch's `align_corners = false` (half-pixel
//! centres, source coordinates below 0 clamped to 0) and its gradient. The two source taps and
//! the weight of each output row and column are computed once per call (flex's own maps every
//! output pixel's coordinates in f64 and indexes with bounds checks), and rows run in parallel.
//! Each output value, and each gradient plane, is computed in one fixed order, so the result
//! does not depend on the thread count.

use rayon::prelude::*;

/// Output values per parallel task (whole rows of at least this many).
const CHUNK: usize = 1 << 14;

/// The source taps of one axis: for output index `o`, the values at `low[o]` and `high[o]`
/// weighted `1 - frac[o]` and `frac[o]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Taps {
    /// The lower source index of each output index.
    pub low: Vec<usize>,
    /// The upper source index (`low + 1`, or `low` at the last source index).
    pub high: Vec<usize>,
    /// The weight of the upper tap.
    pub frac: Vec<f32>,
}

impl Taps {
    /// The taps of `output` indices sampling `input` (> 0) indices: source coordinate `(o + 0.5)
    /// · input / output - 0.5`, clamped to 0, computed in f64 as flex's own resampling does.
    pub fn new(input: usize, output: usize) -> Self {
        assert!(input > 0, "bilinear resize: an empty input axis");
        let ratio = input as f64 / output as f64;
        let mut taps = Taps {
            low: Vec::with_capacity(output),
            high: Vec::with_capacity(output),
            frac: Vec::with_capacity(output),
        };
        for o in 0..output {
            let source = ((o as f64 + 0.5) * ratio - 0.5).max(0.0);
            let low = (source.floor() as usize).min(input - 1);
            taps.low.push(low);
            taps.high.push((low + 1).min(input - 1));
            taps.frac.push((source - low as f64) as f32);
        }
        taps
    }
}

/// `planes` planes of `h_in x w_in` values resampled to `size` (`[h_out, w_out]`).
pub fn forward(x: &[f32], planes: usize, h_in: usize, w_in: usize, size: [usize; 2]) -> Vec<f32> {
    let [h_out, w_out] = size;
    assert_eq!(x.len(), planes * h_in * w_in, "bilinear resize: input size");
    let mut y = vec![0.0f32; planes * h_out * w_out];
    if y.is_empty() {
        return y;
    }
    let (rows, columns) = (Taps::new(h_in, h_out), Taps::new(w_in, w_out));
    let rows_per_task = (CHUNK / w_out).max(1);
    y.par_chunks_mut(rows_per_task * w_out)
        .enumerate()
        .for_each(|(task, out)| {
            for (i, line) in out.chunks_exact_mut(w_out).enumerate() {
                let row = task * rows_per_task + i;
                let (plane, oy) = (row / h_out, row % h_out);
                let plane = &x[plane * h_in * w_in..][..h_in * w_in];
                let top = &plane[rows.low[oy] * w_in..][..w_in];
                let bottom = &plane[rows.high[oy] * w_in..][..w_in];
                let wy = rows.frac[oy];
                for (((v, &l), &h), &wx) in line
                    .iter_mut()
                    .zip(&columns.low)
                    .zip(&columns.high)
                    .zip(&columns.frac)
                {
                    let upper = top[l] + wx * (top[h] - top[l]);
                    let lower = bottom[l] + wx * (bottom[h] - bottom[l]);
                    *v = upper + wy * (lower - upper);
                }
            }
        });
    y
}

/// The gradient of [`forward`] with respect to its input, `[planes, h_in, w_in]`, from the
/// output gradient `dy [planes, h_out, w_out]`: each output gradient shared among its four taps
/// by their weights, plane by plane.
pub fn backward(dy: &[f32], planes: usize, h_in: usize, w_in: usize, size: [usize; 2]) -> Vec<f32> {
    let [h_out, w_out] = size;
    assert_eq!(
        dy.len(),
        planes * h_out * w_out,
        "bilinear resize: gradient size"
    );
    let mut dx = vec![0.0f32; planes * h_in * w_in];
    if dx.is_empty() || dy.is_empty() {
        return dx;
    }
    let (rows, columns) = (Taps::new(h_in, h_out), Taps::new(w_in, w_out));
    dx.par_chunks_mut(h_in * w_in)
        .zip(dy.par_chunks(h_out * w_out))
        .for_each(|(dx, dy)| {
            // One output row's gradient spread over the input columns, then over two rows.
            let mut spread = vec![0.0f32; w_in];
            for (oy, line) in dy.chunks_exact(w_out).enumerate() {
                spread.fill(0.0);
                for (((g, &l), &h), &wx) in line
                    .iter()
                    .zip(&columns.low)
                    .zip(&columns.high)
                    .zip(&columns.frac)
                {
                    spread[l] += g - g * wx;
                    spread[h] += g * wx;
                }
                let wy = rows.frac[oy];
                let top = &mut dx[rows.low[oy] * w_in..][..w_in];
                for (d, s) in top.iter_mut().zip(&spread) {
                    *d += s - s * wy;
                }
                let bottom = &mut dx[rows.high[oy] * w_in..][..w_in];
                for (d, s) in bottom.iter_mut().zip(&spread) {
                    *d += s * wy;
                }
            }
        });
    dx
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bilinear resampling by its definition, one output value at a time in f64.
    fn reference(x: &[f32], planes: usize, h_in: usize, w_in: usize, size: [usize; 2]) -> Vec<f64> {
        let [h_out, w_out] = size;
        let source = |o: usize, input: usize, output: usize| {
            let s = ((o as f64 + 0.5) * input as f64 / output as f64 - 0.5).max(0.0);
            let low = (s.floor() as usize).min(input - 1);
            (low, (low + 1).min(input - 1), s - low as f64)
        };
        let mut y = Vec::new();
        for p in 0..planes {
            for oy in 0..h_out {
                let (y0, y1, wy) = source(oy, h_in, h_out);
                for ox in 0..w_out {
                    let (x0, x1, wx) = source(ox, w_in, w_out);
                    let at = |r: usize, c: usize| x[(p * h_in + r) * w_in + c] as f64;
                    y.push(
                        (1.0 - wy) * ((1.0 - wx) * at(y0, x0) + wx * at(y0, x1))
                            + wy * ((1.0 - wx) * at(y1, x0) + wx * at(y1, x1)),
                    );
                }
            }
        }
        y
    }

    fn values(n: usize, seed: u32) -> Vec<f32> {
        (0..n)
            .map(|i| ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 8) as f32)
            .map(|v| v / (1u32 << 24) as f32 - 0.5)
            .collect()
    }

    #[test]
    fn taps_of_a_doubling_are_pytorch_half_pixel_taps() {
        // 3 -> 6: sources -0.25 (clamped to 0), 0.25, 0.75, 1.25, 1.75, 2.25.
        let taps = Taps::new(3, 6);
        assert_eq!(taps.low, [0, 0, 0, 1, 1, 2]);
        assert_eq!(taps.high, [1, 1, 1, 2, 2, 2]);
        assert_eq!(taps.frac, [0.0, 0.25, 0.75, 0.25, 0.75, 0.25]);
    }

    #[test]
    fn forward_matches_the_definition_up_down_and_across() {
        for (planes, h_in, w_in, size) in [
            (3, 5, 7, [12, 17]),
            (2, 30, 40, [7, 9]),
            (1, 1, 1, [4, 3]),
            (4, 8, 6, [8, 6]),
        ] {
            let x = values(planes * h_in * w_in, 7);
            let ours = forward(&x, planes, h_in, w_in, size);
            let want = reference(&x, planes, h_in, w_in, size);
            assert_eq!(ours.len(), want.len());
            for (a, b) in ours.iter().zip(&want) {
                assert!(
                    (*a as f64 - b).abs() < 1e-6,
                    "{a} vs {b} at {h_in}x{w_in} -> {size:?}"
                );
            }
        }
        // The same size is the identity.
        let x = values(4 * 8 * 6, 3);
        assert_eq!(forward(&x, 4, 8, 6, [8, 6]), x);
    }

    #[test]
    fn backward_is_the_transpose_of_forward() {
        // <forward(x), g> = <x, backward(g)> for every x and g: the adjoint, checked on the
        // unit vectors of a small input.
        let (planes, h_in, w_in, size) = (2, 4, 5, [7, 3]);
        let g = values(planes * size[0] * size[1], 11);
        let dx = backward(&g, planes, h_in, w_in, size);
        for i in 0..planes * h_in * w_in {
            let mut e = vec![0.0f32; planes * h_in * w_in];
            e[i] = 1.0;
            let y = forward(&e, planes, h_in, w_in, size);
            let dot: f64 = y.iter().zip(&g).map(|(a, b)| *a as f64 * *b as f64).sum();
            assert!(
                (dx[i] as f64 - dot).abs() < 1e-6,
                "{} vs {dot} at {i}",
                dx[i]
            );
        }
    }
}
