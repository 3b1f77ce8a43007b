//! The AdamW update as one pass over f32 buffers, in burn's order of operations (so the result
//! is bitwise that of burn's AdamW on flex, which rounds every operation to f32 the same way).

use crate::adamw::AdamWStep;
use rayon::prelude::*;

/// Elements per parallel chunk.
const CHUNK: usize = 1 << 14;

/// Updates `param`, `moment_1` and `moment_2` in place from `grad`.
pub fn update(
    param: &mut [f32],
    grad: &[f32],
    moment_1: &mut [f32],
    moment_2: &mut [f32],
    s: &AdamWStep,
) {
    let (b1, b2) = (s.beta_1, s.beta_2);
    let (f1, f2) = (1.0 - b1, 1.0 - b2);
    let (c1, c2) = (1f32 - b1.powi(s.time), 1f32 - b2.powi(s.time));
    let decay = s.lr * s.weight_decay as f64;
    let keep = (1.0 - decay) as f32;
    let lr = s.lr as f32;
    param
        .par_chunks_mut(CHUNK)
        .zip(grad.par_chunks(CHUNK))
        .zip(
            moment_1
                .par_chunks_mut(CHUNK)
                .zip(moment_2.par_chunks_mut(CHUNK)),
        )
        .for_each(|((p, g), (m, v))| {
            for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = *m * b1 + *g * f1;
                *v = *v * b2 + (*g * *g) * f2;
                let delta = (*m / c1) / ((*v / c2).sqrt() + s.epsilon);
                let decayed = if decay == 0.0 { *p } else { *p * keep };
                *p = decayed - delta * lr;
            }
        });
}
