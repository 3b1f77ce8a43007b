//! The AdamW update as one pass over f32 buffers, eight parameters at a time with `wide`, in
//! burn's order of operations: each lane rounds every operation to f32 as burn's AdamW on
//! flex does, so the result is bitwise burn's. The divisions and square root, not the memory
//! traffic, bound a scalar pass (four of these at a time take a quarter of the instructions).

use crate::adamw::AdamWStep;
use rayon::prelude::*;
use std::ops::{Add, Div, Mul, Sub};
use wide::f32x8;

/// Elements per parallel chunk (a multiple of eight).
const CHUNK: usize = 1 << 14;

/// What the update computes on: one parameter (`f32`) or eight (`f32x8`).
trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    fn splat(value: f32) -> Self;
    fn sqrt(self) -> Self;
}

impl Lanes for f32 {
    fn splat(value: f32) -> Self {
        value
    }
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
}

impl Lanes for f32x8 {
    fn splat(value: f32) -> Self {
        f32x8::splat(value)
    }
    fn sqrt(self) -> Self {
        f32x8::sqrt(self)
    }
}

/// The step's constants, from [`AdamWStep`].
struct Factors {
    beta_1: f32,
    beta_2: f32,
    /// `1 - β₁`, `1 - β₂`.
    rest_1: f32,
    rest_2: f32,
    /// The bias corrections `1 - βᵗ`.
    correction_1: f32,
    correction_2: f32,
    epsilon: f32,
    /// `1 - lr · weight_decay`, or `None` without weight decay (the parameter is not scaled).
    keep: Option<f32>,
    lr: f32,
}

impl Factors {
    fn new(s: &AdamWStep) -> Self {
        let decay = s.lr * s.weight_decay as f64;
        Self {
            beta_1: s.beta_1,
            beta_2: s.beta_2,
            rest_1: 1.0 - s.beta_1,
            rest_2: 1.0 - s.beta_2,
            correction_1: 1f32 - s.beta_1.powi(s.time),
            correction_2: 1f32 - s.beta_2.powi(s.time),
            epsilon: s.epsilon,
            keep: (decay != 0.0).then_some((1.0 - decay) as f32),
            lr: s.lr as f32,
        }
    }

    /// The new parameter and moments from the old ones and the gradient `g`.
    fn step<L: Lanes>(&self, p: L, g: L, m: L, v: L) -> (L, L, L) {
        let m = m * L::splat(self.beta_1) + g * L::splat(self.rest_1);
        let v = v * L::splat(self.beta_2) + (g * g) * L::splat(self.rest_2);
        let delta = (m / L::splat(self.correction_1))
            / ((v / L::splat(self.correction_2)).sqrt() + L::splat(self.epsilon));
        let decayed = match self.keep {
            Some(keep) => p * L::splat(keep),
            None => p,
        };
        (decayed - delta * L::splat(self.lr), m, v)
    }
}

/// Eight values from a slice of eight.
fn load(values: &[f32]) -> f32x8 {
    f32x8::new(values.try_into().expect("8 lanes"))
}

/// Updates one chunk in place, eight parameters at a time and the rest one at a time.
fn update_chunk(k: &Factors, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
    let (mut p8, mut g8) = (p.chunks_exact_mut(8), g.chunks_exact(8));
    let (mut m8, mut v8) = (m.chunks_exact_mut(8), v.chunks_exact_mut(8));
    for (((p, g), m), v) in (&mut p8).zip(&mut g8).zip(&mut m8).zip(&mut v8) {
        let (new_p, new_m, new_v) = k.step(load(p), load(g), load(m), load(v));
        p.copy_from_slice(new_p.as_array());
        m.copy_from_slice(new_m.as_array());
        v.copy_from_slice(new_v.as_array());
    }
    let rest = p8
        .into_remainder()
        .iter_mut()
        .zip(g8.remainder())
        .zip(m8.into_remainder().iter_mut().zip(v8.into_remainder()));
    for ((p, g), (m, v)) in rest {
        (*p, *m, *v) = k.step(*p, *g, *m, *v);
    }
}

/// Updates `param`, `moment_1` and `moment_2` in place from `grad`.
pub fn update(
    param: &mut [f32],
    grad: &[f32],
    moment_1: &mut [f32],
    moment_2: &mut [f32],
    s: &AdamWStep,
) {
    let k = Factors::new(s);
    param
        .par_chunks_mut(CHUNK)
        .zip(grad.par_chunks(CHUNK))
        .zip(
            moment_1
                .par_chunks_mut(CHUNK)
                .zip(moment_2.par_chunks_mut(CHUNK)),
        )
        .for_each(|((p, g), (m, v))| update_chunk(&k, p, g, m, v));
}
