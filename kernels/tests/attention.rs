//! The attention kernel against a direct per-element evaluation of softmax(q kᵀ · scale) v, on
//! each backend at inference and, through autodiff, with burn's gradients of the same formula.

use burn::tensor::activation::softmax;
use burn::tensor::{Distribution, Tensor, TensorData};
use cotnav_kernels::attention;

use crate::common::devices;

/// softmax(q kᵀ · scale) v of row-major `[b, h, n, d]`, `[b, h, m, d]`, `[b, h, m, e]`, summed
/// in f64, one output element at a time.
fn direct(q: &[f32], k: &[f32], v: &[f32], [b, h, n, m, d, e]: [usize; 6], scale: f64) -> Vec<f32> {
    let mut out = Vec::with_capacity(b * h * n * e);
    for bh in 0..b * h {
        for i in 0..n {
            let scores: Vec<f64> = (0..m)
                .map(|j| {
                    (0..d)
                        .map(|c| q[(bh * n + i) * d + c] as f64 * k[(bh * m + j) * d + c] as f64)
                        .sum::<f64>()
                        * scale
                })
                .collect();
            let top = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let weights: Vec<f64> = scores.iter().map(|s| (s - top).exp()).collect();
            let total: f64 = weights.iter().sum();
            for c in 0..e {
                let value: f64 = (0..m)
                    .map(|j| weights[j] * v[(bh * m + j) * e + c] as f64)
                    .sum();
                out.push((value / total) as f32);
            }
        }
    }
    out
}

fn values(t: &Tensor<4>) -> Vec<f32> {
    t.to_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn attention_matches_the_direct_formula_on_every_backend() {
    // Odd sizes, keys fewer than queries (MiT's spatially reduced keys), one and several heads,
    // values wider and narrower than the keys (AsymFormer's cross-modal attention; LibTorch
    // pads the narrower ones).
    for (backend, device) in devices() {
        for dims @ [b, h, n, m, d, e] in [
            [2, 1, 37, 37, 8, 8],
            [1, 5, 61, 15, 32, 32],
            [3, 2, 9, 4, 5, 7],
            [1, 1, 23, 23, 12, 6],
        ] {
            let scale = (d as f64).powf(-0.5);
            let draw = |shape: [usize; 4]| {
                Tensor::<4>::random(shape, Distribution::Normal(0.0, 2.0), &device)
            };
            let (q, k, v) = (draw([b, h, n, d]), draw([b, h, m, d]), draw([b, h, m, e]));
            let expected = direct(&values(&q), &values(&k), &values(&v), dims, scale);
            let ours = values(&attention(q, k, v, scale));
            assert_eq!(ours.len(), expected.len());
            let worst = ours
                .iter()
                .zip(&expected)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            let range = expected.iter().map(|x| x.abs()).fold(0.0, f32::max);
            assert!(
                worst <= 1e-5 * range.max(1.0),
                "{backend} {dims:?}: off by {worst}"
            );
        }
    }
}

#[test]
fn attention_trains_through_autodiff_with_the_formulas_gradients() {
    for (backend, device) in devices() {
        let device = device.autodiff();
        let shape = |rows: usize, width: usize| [2, 3, rows, width];
        let draw = |s: [usize; 4]| {
            Tensor::<4>::random(s, Distribution::Normal(0.0, 1.0), &device).require_grad()
        };
        let (q, k, v) = (draw(shape(11, 6)), draw(shape(5, 6)), draw(shape(5, 4)));
        let r = Tensor::<4>::from_data(
            TensorData::new(
                (0..2 * 3 * 11 * 4).map(|i| (i % 7) as f32 - 3.0).collect(),
                shape(11, 4),
            ),
            &device,
        );
        let ours = (attention(q.clone(), k.clone(), v.clone(), 0.4) * r.clone())
            .sum()
            .backward();
        let formula =
            softmax(q.clone().matmul(k.clone().swap_dims(2, 3)) * 0.4, 3).matmul(v.clone());
        let reference = (formula * r).sum().backward();
        for (name, t) in [("query", &q), ("key", &k), ("value", &v)] {
            let (a, b) = (t.grad(&ours).unwrap(), t.grad(&reference).unwrap());
            let scale = b.clone().abs().max().into_scalar::<f32>();
            let e = (a - b).abs().max().into_scalar::<f32>() / scale;
            assert!(
                scale > 0.0 && e < 1e-5,
                "{backend}: {name} gradient off by {e}"
            );
        }
    }
}
