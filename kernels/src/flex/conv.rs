//! 2-D convolution on flex's f32 buffers as im2col and GEMM (the `gemm` crate, which flex itself
//! uses for matrix products): the forward pass, the input gradient (GEMM then col2im) and the
//! weight gradient (the output gradient times the im2col of the input), batch items in parallel;
//! a batch with fewer items than threads runs its items in turn, each GEMM and im2col on every
//! thread.
//!
//! Layouts are NCHW, weights `[c_out, c_in / groups, k_h, k_w]`, all contiguous. Output pixels
//! are processed in tiles of whole output rows so the im2col buffer stays a few MiB at any size.

use super::matmul::{matmul, Matrix, MatrixMut};
use burn::tensor::ops::ConvOptions;
use rayon::prelude::*;
use std::cell::Cell;

/// Floats of im2col buffer per tile (4 MiB), the cap that picks a tile's output rows.
const TILE_FLOATS: usize = 1 << 20;

std::thread_local! {
    /// Each thread's im2col buffer, kept between convolutions: it only grows, so after the
    /// first step no call zeroes a fresh one (every tile overwrites what it uses).
    static COLUMNS: Cell<Vec<f32>> = const { Cell::new(Vec::new()) };
}

/// Runs `f` with this thread's im2col buffer. The buffer is taken out while `f` runs: a task
/// that rayon runs on this thread meanwhile (while `f` waits on a parallel loop of its own)
/// finds it empty and grows one of its own, and the larger of the two is kept.
fn with_columns<R>(f: impl FnOnce(&mut Vec<f32>) -> R) -> R {
    let mut columns = COLUMNS.take();
    let result = f(&mut columns);
    COLUMNS.with(|kept| {
        let other = kept.take();
        kept.set(if other.capacity() > columns.capacity() {
            other
        } else {
            columns
        });
    });
    result
}

/// The first `len` floats of `columns`, grown (with zeros) only where it is shorter.
fn tile_buffer(columns: &mut Vec<f32>, len: usize) -> &mut [f32] {
    if columns.len() < len {
        columns.resize(len, 0.0);
    }
    &mut columns[..len]
}

/// The sizes of one convolution: input, kernel, output, stride, padding, dilation, groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Geometry {
    /// Batch size.
    pub batch: usize,
    /// Input channels (all groups).
    pub c_in: usize,
    /// Input height.
    pub h_in: usize,
    /// Input width.
    pub w_in: usize,
    /// Output channels (all groups).
    pub c_out: usize,
    /// Kernel height.
    pub k_h: usize,
    /// Kernel width.
    pub k_w: usize,
    /// Output height.
    pub h_out: usize,
    /// Output width.
    pub w_out: usize,
    /// Stride (rows, columns).
    pub stride: [usize; 2],
    /// Padding before the first row and column (the padding after follows from the sizes).
    pub pad: [usize; 2],
    /// Dilation (rows, columns).
    pub dilation: [usize; 2],
    /// Channel groups.
    pub groups: usize,
}

impl Geometry {
    /// The geometry of `x [n, c_in, h, w]` convolved with `weight [c_out, c_in / groups, k_h,
    /// k_w]` under `options` (burn's output-size rule, asymmetric padding allowed).
    pub fn new(x: [usize; 4], weight: [usize; 4], options: &ConvOptions<2>) -> Self {
        let [batch, c_in, h_in, w_in] = x;
        let [c_out, _, k_h, k_w] = weight;
        let out = |size: usize, axis: usize, kernel: usize| {
            let (begin, end) = options.padding[axis];
            let span = options.dilation[axis] * (kernel - 1) + 1;
            (size + begin + end - span) / options.stride[axis] + 1
        };
        Geometry {
            batch,
            c_in,
            h_in,
            w_in,
            c_out,
            k_h,
            k_w,
            h_out: out(h_in, 0, k_h),
            w_out: out(w_in, 1, k_w),
            stride: options.stride,
            pad: options.padding_begin(),
            dilation: options.dilation,
            groups: options.groups,
        }
    }

    /// Input channels of one group.
    fn group_in(&self) -> usize {
        self.c_in / self.groups
    }

    /// Output channels of one group.
    fn group_out(&self) -> usize {
        self.c_out / self.groups
    }

    /// Length of one im2col column: a group's input channels times the kernel's taps.
    fn patch(&self) -> usize {
        self.group_in() * self.k_h * self.k_w
    }

    /// Output pixels of one channel.
    fn pixels_out(&self) -> usize {
        self.h_out * self.w_out
    }

    /// Input pixels of one channel.
    fn pixels_in(&self) -> usize {
        self.h_in * self.w_in
    }

    /// A 1x1 convolution with stride 1 and no padding: the input is its own im2col.
    fn is_pointwise(&self) -> bool {
        self.k_h == 1
            && self.k_w == 1
            && self.stride == [1, 1]
            && self.pad == [0, 0]
            && self.h_out == self.h_in
            && self.w_out == self.w_in
    }

    /// Output rows per tile, so that a tile's im2col holds about `TILE_FLOATS`.
    fn tile_rows(&self) -> usize {
        (TILE_FLOATS / (self.patch() * self.w_out).max(1)).clamp(1, self.h_out.max(1))
    }

    /// Output-row tiles `[start, end)`.
    fn tiles(&self) -> impl Iterator<Item = (usize, usize)> {
        let rows = self.tile_rows();
        let h_out = self.h_out;
        (0..h_out)
            .step_by(rows)
            .map(move |start| (start, (start + rows).min(h_out)))
    }

    /// Output sizes `[n, c_out, h_out, w_out]`.
    pub fn output_shape(&self) -> [usize; 4] {
        [self.batch, self.c_out, self.h_out, self.w_out]
    }
}

/// The output columns `[lo, hi)` of a kernel column at offset `tap` (kx * dilation) that read
/// inside the input row; the others read padding.
fn valid_columns(
    w_out: usize,
    stride: usize,
    tap: usize,
    pad: usize,
    w_in: usize,
) -> (usize, usize) {
    let lo = if pad > tap {
        (pad - tap).div_ceil(stride)
    } else {
        0
    };
    let hi = if w_in + pad > tap {
        ((w_in - 1 + pad - tap) / stride + 1).min(w_out)
    } else {
        0
    };
    (lo.min(hi), hi)
}

/// Fills `col [patch, (end - start) * w_out]` with the im2col of output rows `[start, end)` of
/// one group's input planes `x [group_in, h_in, w_in]`, its rows on every thread where
/// `in_parallel` (a batch smaller than the thread count, whose GEMMs alone would use them all).
fn im2col(
    g: &Geometry,
    x: &[f32],
    (start, end): (usize, usize),
    col: &mut [f32],
    in_parallel: bool,
) {
    let width = (end - start) * g.w_out;
    let [sy, sx] = g.stride;
    let [py, px] = g.pad;
    let [dy, dx] = g.dilation;
    let fill = |(row, out): (usize, &mut [f32])| {
        let kx = row % g.k_w;
        let ky = (row / g.k_w) % g.k_h;
        let c = row / (g.k_w * g.k_h);
        let plane = &x[c * g.pixels_in()..][..g.pixels_in()];
        let (lo, hi) = valid_columns(g.w_out, sx, kx * dx, px, g.w_in);
        for (oy, line) in (start..end).zip(out.chunks_exact_mut(g.w_out)) {
            let iy = (oy * sy + ky * dy).wrapping_sub(py);
            if iy >= g.h_in || lo == hi {
                line.fill(0.0);
                continue;
            }
            let src = &plane[iy * g.w_in..][..g.w_in];
            line[..lo].fill(0.0);
            line[hi..].fill(0.0);
            let first = lo * sx + kx * dx - px;
            if sx == 1 {
                line[lo..hi].copy_from_slice(&src[first..first + hi - lo]);
            } else {
                for (o, v) in line[lo..hi].iter_mut().zip(src[first..].iter().step_by(sx)) {
                    *o = *v;
                }
            }
        }
    };
    if in_parallel {
        // Tasks of at least 64 Ki floats, so rayon's overhead stays small beside the copies.
        let rows_per_task = (1 << 16) / width.max(1);
        col.par_chunks_exact_mut(width)
            .with_min_len(rows_per_task.max(1))
            .enumerate()
            .for_each(fill);
    } else {
        col.chunks_exact_mut(width).enumerate().for_each(fill);
    }
}

/// Adds `col [patch, (end - start) * w_out]` (an im2col-shaped gradient of output rows `[start,
/// end)`) back onto one group's input planes `dx [group_in, h_in, w_in]`; planes in parallel.
fn col2im(g: &Geometry, col: &[f32], (start, end): (usize, usize), dx: &mut [f32]) {
    let width = (end - start) * g.w_out;
    let taps = g.k_h * g.k_w;
    let [sy, sx] = g.stride;
    let [py, px] = g.pad;
    let [dy, ddx] = g.dilation;
    dx.par_chunks_exact_mut(g.pixels_in())
        .zip(col.par_chunks_exact(width * taps))
        .for_each(|(plane, rows)| {
            for (tap, out) in rows.chunks_exact(width).enumerate() {
                let (ky, kx) = (tap / g.k_w, tap % g.k_w);
                let (lo, hi) = valid_columns(g.w_out, sx, kx * ddx, px, g.w_in);
                if lo == hi {
                    continue;
                }
                for (oy, line) in (start..end).zip(out.chunks_exact(g.w_out)) {
                    let iy = (oy * sy + ky * dy).wrapping_sub(py);
                    if iy >= g.h_in {
                        continue;
                    }
                    let dst = &mut plane[iy * g.w_in..][..g.w_in];
                    let first = lo * sx + kx * ddx - px;
                    if sx == 1 {
                        for (d, v) in dst[first..first + hi - lo].iter_mut().zip(&line[lo..hi]) {
                            *d += *v;
                        }
                    } else {
                        for (d, v) in dst[first..].iter_mut().step_by(sx).zip(&line[lo..hi]) {
                            *d += *v;
                        }
                    }
                }
            }
        });
}

/// Whether to split batch items across threads (else each GEMM uses all threads).
fn items_in_parallel(g: &Geometry) -> bool {
    g.batch >= rayon::current_num_threads()
}

/// The forward convolution: `x [n, c_in, h, w]`, `weight`, optional `bias [c_out]`; returns the
/// output `[n, c_out, h_out, w_out]` as a flat buffer.
pub fn forward(g: &Geometry, x: &[f32], weight: &[f32], bias: Option<&[f32]>) -> Vec<f32> {
    let (p, k, co) = (g.pixels_out(), g.patch(), g.group_out());
    let mut y = vec![0.0f32; g.batch * g.c_out * p];
    let parallel = items_in_parallel(g);
    let item = |(n, y): (usize, &mut [f32])| {
        with_columns(|columns| {
            for group in 0..g.groups {
                let x = &x[(n * g.c_in + group * g.group_in()) * g.pixels_in()..];
                let w = Matrix::row_major(&weight[group * co * k..][..co * k], co, k);
                let y = &mut y[group * co * p..][..co * p];
                if let Some(bias) = bias {
                    for (plane, b) in y.chunks_exact_mut(p).zip(&bias[group * co..]) {
                        plane.fill(*b);
                    }
                }
                let accumulate = bias.is_some();
                if g.is_pointwise() {
                    let x = Matrix::row_major(&x[..k * p], k, p);
                    matmul(MatrixMut::row_major(y, co, p), accumulate, w, x, !parallel);
                    continue;
                }
                for tile in g.tiles() {
                    let width = (tile.1 - tile.0) * g.w_out;
                    let col = tile_buffer(columns, k * width);
                    im2col(g, x, tile, col, !parallel);
                    let out = MatrixMut::strided(&mut y[tile.0 * g.w_out..], co, width, p, 1);
                    matmul(
                        out,
                        accumulate,
                        w,
                        Matrix::row_major(col, k, width),
                        !parallel,
                    );
                }
            }
        })
    };
    if parallel {
        y.par_chunks_exact_mut(g.c_out * p)
            .enumerate()
            .for_each(item);
    } else {
        y.chunks_exact_mut(g.c_out * p).enumerate().for_each(item);
    }
    y
}

/// The gradient of the input, `[n, c_in, h, w]`, from the output gradient `dy [n, c_out, h_out,
/// w_out]` and the weight: per tile `Wᵀ · dy` scattered back by col2im.
pub fn input_grad(g: &Geometry, weight: &[f32], dy: &[f32]) -> Vec<f32> {
    let (p, k, co) = (g.pixels_out(), g.patch(), g.group_out());
    let mut dx = vec![0.0f32; g.batch * g.c_in * g.pixels_in()];
    let parallel = items_in_parallel(g);
    let item = |(n, dx): (usize, &mut [f32])| {
        with_columns(|columns| {
            for group in 0..g.groups {
                let dy = &dy[(n * g.c_out + group * co) * p..][..co * p];
                let wt = Matrix::strided(&weight[group * co * k..][..co * k], k, co, 1, k);
                let dx =
                    &mut dx[group * g.group_in() * g.pixels_in()..][..g.group_in() * g.pixels_in()];
                if g.is_pointwise() {
                    let out = MatrixMut::row_major(dx, k, p);
                    matmul(out, false, wt, Matrix::row_major(dy, co, p), !parallel);
                    continue;
                }
                for tile in g.tiles() {
                    let width = (tile.1 - tile.0) * g.w_out;
                    let col = tile_buffer(columns, k * width);
                    let dy = Matrix::strided(&dy[tile.0 * g.w_out..], co, width, p, 1);
                    matmul(
                        MatrixMut::row_major(col, k, width),
                        false,
                        wt,
                        dy,
                        !parallel,
                    );
                    col2im(g, col, tile, dx);
                }
            }
        })
    };
    if parallel {
        dx.par_chunks_exact_mut(g.c_in * g.pixels_in())
            .enumerate()
            .for_each(item);
    } else {
        dx.chunks_exact_mut(g.c_in * g.pixels_in())
            .enumerate()
            .for_each(item);
    }
    dx
}

/// The gradient of the weight, `[c_out, c_in / groups, k_h, k_w]`: the sum over batch items of
/// `dy · im2col(x)ᵀ`, items in parallel, summed in item order.
pub fn weight_grad(g: &Geometry, x: &[f32], dy: &[f32]) -> Vec<f32> {
    let (p, k, co) = (g.pixels_out(), g.patch(), g.group_out());
    let size = g.c_out * k;
    let parallel = items_in_parallel(g);
    let add_item = |mut dw: Vec<f32>, n: usize| {
        with_columns(|columns| {
            for group in 0..g.groups {
                let x = &x[(n * g.c_in + group * g.group_in()) * g.pixels_in()..];
                let dy = &dy[(n * g.c_out + group * co) * p..][..co * p];
                let mut out = MatrixMut::row_major(&mut dw[group * co * k..][..co * k], co, k);
                if g.is_pointwise() {
                    let xt = Matrix::strided(&x[..k * p], p, k, 1, p);
                    matmul(
                        out.reborrow(),
                        true,
                        Matrix::row_major(dy, co, p),
                        xt,
                        !parallel,
                    );
                    continue;
                }
                for tile in g.tiles() {
                    let width = (tile.1 - tile.0) * g.w_out;
                    let col = tile_buffer(columns, k * width);
                    im2col(g, x, tile, col, !parallel);
                    let dy = Matrix::strided(&dy[tile.0 * g.w_out..], co, width, p, 1);
                    let colt = Matrix::strided(col, width, k, 1, width);
                    matmul(out.reborrow(), true, dy, colt, !parallel);
                }
            }
            dw
        })
    };
    // Each item's gradient on its own, summed in item order: the same bits whatever the thread
    // count or scheduling (a training curve must not depend on them).
    let items: Vec<Vec<f32>> = if parallel {
        (0..g.batch)
            .into_par_iter()
            .map(|n| add_item(vec![0.0f32; size], n))
            .collect()
    } else {
        (0..g.batch)
            .map(|n| add_item(vec![0.0f32; size], n))
            .collect()
    };
    let mut items = items.into_iter();
    let first = items.next().unwrap_or_else(|| vec![0.0; size]);
    items.fold(first, |mut sum, item| {
        sum.iter_mut().zip(&item).for_each(|(a, b)| *a += *b);
        sum
    })
}

#[cfg(test)]
mod tests;
