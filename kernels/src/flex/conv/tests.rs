//! Unit tests of the flex convolution kernels against a direct loop and burn.

use super::*;

/// A direct 7-loop convolution, the reference for the GEMM paths.
fn direct(g: &Geometry, x: &[f32], w: &[f32]) -> Vec<f32> {
    let (ci, co) = (g.group_in(), g.group_out());
    let mut y = vec![0.0; g.batch * g.c_out * g.pixels_out()];
    for n in 0..g.batch {
        for o in 0..g.c_out {
            let group = o / co;
            for oy in 0..g.h_out {
                for ox in 0..g.w_out {
                    let mut sum = 0.0;
                    for c in 0..ci {
                        for ky in 0..g.k_h {
                            for kx in 0..g.k_w {
                                let iy = (oy * g.stride[0] + ky * g.dilation[0]) as isize
                                    - g.pad[0] as isize;
                                let ix = (ox * g.stride[1] + kx * g.dilation[1]) as isize
                                    - g.pad[1] as isize;
                                if iy < 0
                                    || ix < 0
                                    || iy >= g.h_in as isize
                                    || ix >= g.w_in as isize
                                {
                                    continue;
                                }
                                let xi = ((n * g.c_in + group * ci + c) * g.h_in + iy as usize)
                                    * g.w_in
                                    + ix as usize;
                                let wi = ((o * ci + c) * g.k_h + ky) * g.k_w + kx;
                                sum += x[xi] * w[wi];
                            }
                        }
                    }
                    y[((n * g.c_out + o) * g.h_out + oy) * g.w_out + ox] = sum;
                }
            }
        }
    }
    y
}

fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            (((i as u32).wrapping_mul(2654435761).wrapping_add(seed) >> 16) % 997) as f32 / 498.5
                - 1.0
        })
        .collect()
}

/// Forward against the direct loop; input and weight gradients against the adjoint identity
/// <conv(x, w), dy> = <x, dx(dy)> = <w, dw(x, dy)>, which holds only if both are exact.
#[test]
fn gemm_paths_match_the_direct_convolution_and_its_adjoints() {
    let cases = [
        // (x shape, weight shape, stride, padding (begin, end), dilation, groups)
        (
            [3, 4, 9, 11],
            [5, 4, 3, 3],
            [1, 1],
            [(1, 1), (1, 1)],
            [1, 1],
            1,
        ),
        (
            [1, 3, 13, 10],
            [4, 3, 7, 7],
            [2, 2],
            [(3, 3), (3, 3)],
            [1, 1],
            1,
        ),
        (
            [2, 6, 8, 7],
            [6, 1, 3, 3],
            [1, 1],
            [(1, 1), (1, 1)],
            [1, 1],
            6,
        ),
        (
            [2, 4, 10, 9],
            [6, 2, 3, 2],
            [2, 1],
            [(0, 2), (1, 0)],
            [2, 1],
            2,
        ),
        (
            [3, 5, 6, 7],
            [3, 5, 1, 1],
            [1, 1],
            [(0, 0), (0, 0)],
            [1, 1],
            1,
        ),
        (
            [1, 2, 9, 9],
            [3, 2, 1, 1],
            [2, 2],
            [(0, 0), (0, 0)],
            [1, 1],
            1,
        ),
    ];
    for (xs, ws, stride, padding, dilation, groups) in cases {
        let options = ConvOptions::new_with_padding(stride, padding, dilation, groups);
        let g = Geometry::new(xs, ws, &options);
        let x = values(xs.iter().product(), 1);
        let w = values(ws.iter().product(), 2);
        let reference = direct(&g, &x, &w);
        let y = forward(&g, &x, &w, None);
        assert_eq!(y.len(), reference.len());
        for (a, b) in y.iter().zip(&reference) {
            assert!((a - b).abs() < 1e-4, "{xs:?} {ws:?}: {a} vs {b}");
        }
        let dy = values(y.len(), 3);
        let dot =
            |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(a, b)| (*a * *b) as f64).sum::<f64>();
        let lhs = dot(&reference, &dy);
        let dx = input_grad(&g, &w, &dy);
        let dw = weight_grad(&g, &x, &dy);
        assert!(
            (dot(&x, &dx) - lhs).abs() < 1e-3 * lhs.abs().max(1.0),
            "{xs:?} dx"
        );
        assert!(
            (dot(&w, &dw) - lhs).abs() < 1e-3 * lhs.abs().max(1.0),
            "{xs:?} dw"
        );
        let bias = values(g.c_out, 4);
        let with_bias = forward(&g, &x, &w, Some(&bias));
        let plane = g.pixels_out();
        for (i, (a, b)) in with_bias.iter().zip(&y).enumerate() {
            assert!((a - b - bias[(i / plane) % g.c_out]).abs() < 1e-5);
        }
    }
}

/// `f` run on a pool of its own of `threads` threads.
fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(f)
}

/// The weight gradient (a sum over batch items) has the same bits on 1, 2 or 3 threads.
#[test]
fn weight_gradient_bits_do_not_depend_on_the_thread_count() {
    let options = ConvOptions::new_with_padding([1, 1], [(1, 1), (1, 1)], [1, 1], 1);
    let g = Geometry::new([5, 6, 12, 10], [4, 6, 3, 3], &options);
    let x = values(5 * 6 * 12 * 10, 5);
    let dy = values(5 * 4 * 12 * 10, 6);
    let on = |threads: usize| on_threads(threads, || weight_grad(&g, &x, &dy));
    let one = on(1);
    assert_eq!(one, on(2));
    assert_eq!(one, on(3));
}

/// The im2col buffer a thread keeps between convolutions holds the last one's values; no
/// result may read them: with the buffer full of NaN beforehand, every output has the bits of
/// a thread that starts with none.
#[test]
fn what_a_kept_im2col_buffer_held_before_changes_no_result() {
    let options = ConvOptions::new_with_padding([2, 1], [(1, 1), (2, 0)], [1, 2], 2);
    let g = Geometry::new([3, 4, 9, 8], [6, 2, 3, 3], &options);
    let x = values(3 * 4 * 9 * 8, 7);
    let w = values(6 * 2 * 3 * 3, 8);
    let dy = values(g.output_shape().iter().product(), 9);
    let run = |columns: Vec<f32>| {
        on_threads(1, || {
            COLUMNS.set(columns);
            let y = forward(&g, &x, &w, None);
            [y, input_grad(&g, &w, &dy), weight_grad(&g, &x, &dy)]
        })
    };
    let fresh = run(Vec::new());
    assert!(fresh.iter().flatten().all(|v| v.is_finite()));
    assert_eq!(fresh, run(vec![f32::NAN; 1 << 16]));
}
