//! The route the robot drives: waypoints that seek a different terrain class at each leg, joined
//! by a Catmull-Rom spline and resampled by arc length.

use super::terrain::Layout;
use cotnav_data::gt::Surface;
use rand::Rng;
use std::f64::consts::PI;

/// A route as a dense polyline with cumulative arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    points: Vec<[f64; 2]>,
    arc_m: Vec<f64>,
}

/// Spacing of the dense polyline.
const STEP_M: f64 = 0.02;

impl Route {
    /// A route through `waypoints` (at least two), smoothed by a centripetal Catmull-Rom spline.
    pub fn through(waypoints: &[[f64; 2]]) -> Self {
        let n = waypoints.len();
        let at = |i: isize| -> [f64; 2] {
            if i < 0 {
                let (a, b) = (waypoints[0], waypoints[1]);
                [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]]
            } else if i as usize >= n {
                let (a, b) = (waypoints[n - 1], waypoints[n - 2]);
                [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]]
            } else {
                waypoints[i as usize]
            }
        };
        let mut dense = vec![waypoints[0]];
        for i in 0..n - 1 {
            let p = [
                at(i as isize - 1),
                at(i as isize),
                at(i as isize + 1),
                at(i as isize + 2),
            ];
            let length = (p[2][0] - p[1][0]).hypot(p[2][1] - p[1][1]);
            let samples = ((length / STEP_M) as usize).max(2);
            for j in 1..=samples {
                dense.push(catmull_rom(&p, j as f64 / samples as f64));
            }
        }
        Self::from_polyline(dense)
    }

    /// A route along a polyline as given.
    pub fn from_polyline(points: Vec<[f64; 2]>) -> Self {
        let mut arc_m = Vec::with_capacity(points.len());
        let mut s = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                let q = points[i - 1];
                s += (p[0] - q[0]).hypot(p[1] - q[1]);
            }
            arc_m.push(s);
        }
        Route { points, arc_m }
    }

    /// Total length.
    pub fn length_m(&self) -> f64 {
        *self.arc_m.last().unwrap_or(&0.0)
    }

    /// Position at arc length `s` (clamped to the route).
    pub fn position(&self, s: f64) -> [f64; 2] {
        let s = s.clamp(0.0, self.length_m());
        let i = self
            .arc_m
            .partition_point(|&a| a <= s)
            .clamp(1, self.points.len() - 1);
        let (s0, s1) = (self.arc_m[i - 1], self.arc_m[i]);
        let f = if s1 > s0 { (s - s0) / (s1 - s0) } else { 0.0 };
        let (a, b) = (self.points[i - 1], self.points[i]);
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }

    /// Heading (yaw, rad) of the route at arc length `s`.
    pub fn heading(&self, s: f64) -> f64 {
        let a = self.position(s - 0.1);
        let b = self.position(s + 0.1);
        (b[1] - a[1]).atan2(b[0] - a[0])
    }

    /// The route cut at arc length `s`.
    pub fn truncated(&self, s: f64) -> Route {
        let end = self.arc_m.partition_point(|&a| a < s);
        let mut points = self.points[..end.max(1)].to_vec();
        points.push(self.position(s));
        Route::from_polyline(points)
    }

    /// Points every `spacing_m` along the route.
    pub fn samples(&self, spacing_m: f64) -> Vec<[f64; 2]> {
        let n = (self.length_m() / spacing_m).ceil() as usize;
        (0..=n)
            .map(|i| self.position(i as f64 * spacing_m))
            .collect()
    }

    /// Bounding box (min, max) of the route.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        self.points.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        )
    }
}

fn catmull_rom(p: &[[f64; 2]; 4], t: f64) -> [f64; 2] {
    let knot = |a: [f64; 2], b: [f64; 2]| ((b[0] - a[0]).hypot(b[1] - a[1])).sqrt().max(1e-6);
    let t0 = 0.0;
    let t1 = t0 + knot(p[0], p[1]);
    let t2 = t1 + knot(p[1], p[2]);
    let t3 = t2 + knot(p[2], p[3]);
    let u = t1 + (t2 - t1) * t;
    let lerp = |a: [f64; 2], b: [f64; 2], ta: f64, tb: f64| {
        let w = (u - ta) / (tb - ta);
        [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
    };
    let a1 = lerp(p[0], p[1], t0, t1);
    let a2 = lerp(p[1], p[2], t1, t2);
    let a3 = lerp(p[2], p[3], t2, t3);
    let b1 = lerp(a1, a2, t0, t2);
    let b2 = lerp(a2, a3, t1, t3);
    lerp(b1, b2, t1, t2)
}

/// Waypoints of a drive of at least `length_m` that, leg by leg, heads for terrain of a class
/// other than the one it is on, as a person driving the robot across a campus would.
pub fn terrain_seeking_waypoints(
    rng: &mut impl Rng,
    layout: &Layout,
    length_m: f64,
) -> Vec<[f64; 2]> {
    let mut points = vec![[0.0, 0.0]];
    let mut heading = rng.random_range(-PI..PI);
    let mut travelled = 0.0;
    let mut recent: Vec<Surface> = vec![layout.patch_surface_at(0.0, 0.0)];
    while travelled < length_m {
        let here = *points.last().unwrap_or(&[0.0, 0.0]);
        let mut best: Option<(f64, [f64; 2], f64, Surface)> = None;
        for _ in 0..12 {
            let turn = rng.random_range(-1.2..1.2);
            let leg = rng.random_range(10.0..24.0);
            let h = heading + turn;
            let p = [here[0] + leg * h.cos(), here[1] + leg * h.sin()];
            let surface = layout.patch_surface_at(p[0], p[1]);
            let novelty = if recent.contains(&surface) { 0.0 } else { 2.0 };
            let drift_home = (p[0].hypot(p[1]) / (length_m / 4.0 + 10.0)).powi(2);
            let score = novelty - 0.3 * turn.abs() - drift_home + rng.random_range(0.0..0.5);
            if best.is_none_or(|b| score > b.0) {
                best = Some((score, p, h, surface));
            }
        }
        let Some((_, p, h, surface)) = best else {
            break;
        };
        travelled += (p[0] - here[0]).hypot(p[1] - here[1]);
        points.push(p);
        heading = h;
        recent.push(surface);
        if recent.len() > 2 {
            recent.remove(0);
        }
    }
    points
}
