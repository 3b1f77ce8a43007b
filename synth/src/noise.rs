//! Hashed value noise and fractal sums of it: the source of the world's layout, relief and
//! textures. Lattice values come from a hash of (seed, cell), so no table is stored and any
//! region can be evaluated in any order; `period` makes a texture tile seamless.

use cotnav_data::seed::hash;

/// A uniform value in [-1, 1] for a lattice point.
pub fn lattice(seed: u64, x: i64, y: i64) -> f64 {
    (hash(seed, x, y) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Value noise in [-1, 1] at (x, y) in lattice units; with `period`, it repeats every `period`
/// units along both axes.
pub fn value_noise(seed: u64, x: f64, y: f64, period: Option<i64>) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (fade(x - fx), fade(y - fy));
    let wrap = |i: i64| match period {
        Some(p) => i.rem_euclid(p),
        None => i,
    };
    let v = |dx: i64, dy: i64| lattice(seed, wrap(ix + dx), wrap(iy + dy));
    let top = v(0, 0) + (v(1, 0) - v(0, 0)) * tx;
    let bottom = v(0, 1) + (v(1, 1) - v(0, 1)) * tx;
    top + (bottom - top) * ty
}

/// Fractal sum of `octaves` value noises, each twice the frequency and half the amplitude of the
/// previous, normalised to [-1, 1].
pub fn fbm(seed: u64, x: f64, y: f64, octaves: u32, period: Option<i64>) -> f64 {
    let mut sum = 0.0;
    let mut amplitude = 1.0;
    let mut norm = 0.0;
    let mut frequency = 1.0;
    for octave in 0..octaves {
        let p = period.map(|p| p * frequency as i64);
        sum += amplitude
            * value_noise(
                seed.wrapping_add(octave as u64 * 0x1000_0001),
                x * frequency,
                y * frequency,
                p,
            );
        norm += amplitude;
        amplitude *= 0.5;
        frequency *= 2.0;
    }
    sum / norm
}

/// A smooth signal of time in [-1, 1] (one-dimensional value noise).
pub fn signal(seed: u64, t: f64) -> f64 {
    fbm(seed, t, 0.5, 2, None)
}
