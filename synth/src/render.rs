//! The RGB-D renderer of the synthetic world: one ray per pixel against the relief (sphere
//! tracing with the relief's slope bound) and the obstacles (binned per image tile), textured,
//! lit by a moving sun with cast shadows, sky light and haze.

use super::noise::signal;
use super::obstacle::Primitive;
use super::texture::Texture;
use super::world::World;
use cotnav_data::camera::Camera;
use cotnav_data::gt::{Sunlight, Surface, NO_SURFACE};
use cotnav_data::pose::Pose;
use nalgebra::{Point3, Vector3};
use std::collections::BTreeMap;

/// Farthest distance a camera ray is traced (the RGB image sees beyond the depth range).
const FAR_M: f64 = 150.0;
/// Side of the square image tiles obstacles are binned into.
const TILE_PX: usize = 16;
/// Length of shadow rays towards the sun.
const SHADOW_M: f64 = 12.0;

/// Illumination of one frame: sun direction and strength, sky light, camera exposure and white
/// balance, varying smoothly over the drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Unit vector towards the sun.
    pub sun: Vector3<f64>,
    /// Direct sunlight strength.
    pub direct: f64,
    /// Sky light strength.
    pub ambient: f64,
    /// Exposure gain.
    pub exposure: f64,
    /// Per-channel white-balance gains.
    pub white_balance: [f64; 3],
}

impl Lighting {
    /// The lighting at time `t` for world seed `seed`: the sun drifts, clouds come and go, the
    /// camera's auto-exposure follows with a lag and some jitter.
    pub fn at(seed: u64, t: f64) -> Self {
        let elevation = 0.7 + 0.25 * signal(seed ^ 0x51, t / 300.0);
        let azimuth = (seed % 628) as f64 / 100.0 + t.rem_euclid(7200.0) / 7200.0 * 0.8;
        let cloud = (0.5 + 0.6 * signal(seed ^ 0x52, t / 20.0)).clamp(0.0, 1.0);
        let direct = 1.0 - 0.65 * cloud;
        let ambient = 0.3 + 0.25 * cloud;
        let scene = direct * elevation.sin() + ambient;
        let exposure = 0.95 / scene.powf(0.6) * (1.0 + 0.06 * signal(seed ^ 0x53, t / 1.5));
        let white_balance = [
            1.0 + 0.04 * signal(seed ^ 0x54, t / 8.0),
            1.0,
            1.0 + 0.04 * signal(seed ^ 0x55, t / 8.0),
        ];
        Lighting {
            sun: Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            ),
            direct,
            ambient,
            exposure,
            white_balance,
        }
    }

    fn sky(&self, dir: &Vector3<f64>) -> [f64; 3] {
        let h = dir.z.max(0.0).sqrt();
        let horizon = [0.78, 0.82, 0.86];
        let zenith = [0.42, 0.58, 0.85];
        let mut c = [0.0; 3];
        for k in 0..3 {
            c[k] = (horizon[k] + (zenith[k] - horizon[k]) * h) * (0.7 + 0.3 * self.direct);
        }
        c
    }
}

/// What the renderer computes for every pixel, before the sensor models.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Radiance reaching the pixel, linear, about [0, 1].
    pub color: Vec<[f32; 3]>,
    /// The radiance had no cast shadow fallen on the surface seen (every surface facing the
    /// sun lit by it; sky and surfaces facing away as in `color`): the frame's twin in which a
    /// shadow's place is seen lit, for measuring what the shadow alone does to a prediction.
    pub color_unshadowed: Vec<[f32; 3]>,
    /// True depth (optical z, m) of the surface seen, 0 for sky.
    pub depth_m: Vec<f32>,
    /// |cos| of the angle between the ray and the surface normal (for grazing dropouts).
    pub incidence: Vec<f32>,
    /// Surface index seen ([`NO_SURFACE`] for sky).
    pub surface: Vec<u8>,
    /// Whether the sun lights the surface seen ([`Sunlight::Sky`] for sky).
    pub sunlight: Vec<Sunlight>,
}

/// Renders keyframes of one world.
#[derive(Debug)]
pub struct Renderer<'a> {
    /// The world.
    pub world: &'a World,
    /// A texture for every surface.
    pub textures: &'a BTreeMap<Surface, Texture>,
    /// The camera.
    pub camera: &'a Camera,
    /// World seed (macro colour variation).
    pub seed: u64,
}

/// The radiance of a surface point, with its cast shadow and without, and its sunlight.
struct Shaded {
    color: [f32; 3],
    color_unshadowed: [f32; 3],
    sunlight: Sunlight,
}

/// The first surface a ray meets.
pub(crate) struct SurfaceHit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// Unit surface normal.
    pub normal: Vector3<f64>,
    /// Texture coordinates.
    pub uv: [f64; 2],
    /// The surface's material.
    pub surface: Surface,
}

impl Renderer<'_> {
    /// Renders the view from `world_t_camera` under `lighting`.
    pub fn render(&self, world_t_camera: &Pose, lighting: &Lighting) -> Frame {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let bins = self.bin_obstacles(world_t_camera, w, h);
        let tiles_x = w.div_ceil(TILE_PX);
        let origin = Point3::from(world_t_camera.translation());
        let rotation = world_t_camera.0.rotation;
        let mut frame = Frame {
            width: w,
            height: h,
            color: vec![[0.0; 3]; w * h],
            color_unshadowed: vec![[0.0; 3]; w * h],
            depth_m: vec![0.0; w * h],
            incidence: vec![0.0; w * h],
            surface: vec![NO_SURFACE; w * h],
            sunlight: vec![Sunlight::Sky; w * h],
        };
        for v in 0..h {
            for u in 0..w {
                let ray_cam = self.camera.ray(u as f64, v as f64).normalize();
                let dir = rotation * ray_cam;
                let candidates = &bins[(v / TILE_PX) * tiles_x + u / TILE_PX];
                let i = v * w + u;
                match cast(self.world, &origin, &dir, candidates, FAR_M) {
                    Some(hit) => {
                        let shaded = self.shade(&origin, &dir, &hit, lighting);
                        frame.color[i] = shaded.color;
                        frame.color_unshadowed[i] = shaded.color_unshadowed;
                        frame.sunlight[i] = shaded.sunlight;
                        frame.depth_m[i] = (hit.t * ray_cam.z) as f32;
                        frame.incidence[i] = hit.normal.dot(&dir).abs() as f32;
                        frame.surface[i] = hit.surface.index();
                    }
                    None => {
                        let sky = expose(lighting.sky(&dir), lighting);
                        frame.color[i] = sky;
                        frame.color_unshadowed[i] = sky;
                    }
                }
            }
        }
        frame
    }

    /// For each image tile, the primitives whose bounding sphere may cover it.
    fn bin_obstacles(&self, world_t_camera: &Pose, w: usize, h: usize) -> Vec<Vec<&Primitive>> {
        let (tiles_x, tiles_y) = (w.div_ceil(TILE_PX), h.div_ceil(TILE_PX));
        let mut bins: Vec<Vec<&Primitive>> = vec![Vec::new(); tiles_x * tiles_y];
        let camera_t_world = world_t_camera.inverse();
        let cam = self.camera;
        for p in self.world.primitives() {
            let (centre, r) = p.shape.bounding_sphere();
            let c = camera_t_world.transform_point(&centre);
            if c.z + r <= 0.01 || c.coords.norm() - r > FAR_M {
                continue;
            }
            let (u0, u1, v0, v1) = if c.z - r <= 0.05 {
                (0.0, w as f64, 0.0, h as f64)
            } else {
                let ratio = |a: f64| {
                    let values = [
                        (a - r) / (c.z - r),
                        (a - r) / (c.z + r),
                        (a + r) / (c.z - r),
                        (a + r) / (c.z + r),
                    ];
                    values
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                            (lo.min(x), hi.max(x))
                        })
                };
                let (xl, xh) = ratio(c.x);
                let (yl, yh) = ratio(c.y);
                (
                    cam.fx * xl + cam.cx,
                    cam.fx * xh + cam.cx + 1.0,
                    cam.fy * yl + cam.cy,
                    cam.fy * yh + cam.cy + 1.0,
                )
            };
            if u1 < 0.0 || v1 < 0.0 || u0 > w as f64 || v0 > h as f64 {
                continue;
            }
            let tx0 = (u0.max(0.0) as usize / TILE_PX).min(tiles_x - 1);
            let tx1 = (u1.min(w as f64 - 1.0).max(0.0) as usize / TILE_PX).min(tiles_x - 1);
            let ty0 = (v0.max(0.0) as usize / TILE_PX).min(tiles_y - 1);
            let ty1 = (v1.min(h as f64 - 1.0).max(0.0) as usize / TILE_PX).min(tiles_y - 1);
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    bins[ty * tiles_x + tx].push(p);
                }
            }
        }
        bins
    }

    fn shade(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        hit: &SurfaceHit,
        lighting: &Lighting,
    ) -> Shaded {
        let p = origin + dir * hit.t;
        let albedo = self.textures[&hit.surface].sample(hit.uv[0], hit.uv[1]);
        let variation = if hit.surface.terrain_cot().is_some() {
            1.0 + 0.18
                * super::noise::fbm(
                    self.seed ^ hit.surface.index() as u64,
                    p.x / 6.0,
                    p.y / 6.0,
                    2,
                    None,
                )
        } else {
            1.0
        };
        let cos_sun = hit.normal.dot(&lighting.sun);
        let facing = cos_sun > 0.0;
        let lit = facing
            && !self
                .world
                .occluded(&(p + hit.normal * 0.01), &lighting.sun, SHADOW_M);
        let sky_light = lighting.ambient * (0.6 + 0.4 * hit.normal.z);
        let haze = (-hit.t / 90.0).exp();
        let sky = lighting.sky(&Vector3::new(dir.x, dir.y, 0.0));
        let radiance = |direct: f64| {
            let light = (direct + sky_light) * variation;
            let mut c = [0.0; 3];
            for k in 0..3 {
                c[k] = albedo[k] as f64 * light * haze + sky[k] * (1.0 - haze);
            }
            expose(c, lighting)
        };
        let direct = lighting.direct * cos_sun;
        Shaded {
            color: radiance(if lit { direct } else { 0.0 }),
            color_unshadowed: radiance(if facing { direct } else { 0.0 }),
            sunlight: if lit { Sunlight::Sun } else { Sunlight::Shadow },
        }
    }
}

/// The first surface along the unit ray from `origin` within `far_m`: the `candidates`
/// among the obstacles, then the ground.
pub(crate) fn cast(
    world: &World,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    candidates: &[&Primitive],
    far_m: f64,
) -> Option<SurfaceHit> {
    let mut best: Option<SurfaceHit> = None;
    let mut limit = far_m;
    for p in candidates {
        if let Some(hit) = p.shape.intersect(origin, dir, 1e-3, limit) {
            limit = hit.t;
            best = Some(SurfaceHit {
                t: hit.t,
                normal: hit.normal,
                uv: hit.uv,
                surface: p.surface,
            });
        }
    }
    if let Some(t) = trace_ground(world, origin, dir, limit) {
        let q = origin + dir * t;
        let (gx, gy) = world.terrain.relief.gradient(q.x, q.y);
        best = Some(SurfaceHit {
            t,
            normal: Vector3::new(-gx, -gy, 1.0).normalize(),
            uv: [q.x, q.y],
            surface: world.terrain.surface_at(q.x, q.y),
        });
    }
    best
}

/// Distance to the ground along the ray, if below `limit`: sphere tracing with the relief's
/// slope bound, finished by bisection.
fn trace_ground(
    world: &World,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    limit: f64,
) -> Option<f64> {
    let relief = &world.terrain.relief;
    let horizontal = dir.x.hypot(dir.y);
    let closing = relief.max_slope() * horizontal - dir.z;
    let above = |t: f64| {
        let q = origin + dir * t;
        q.z - relief.height(q.x, q.y)
    };
    if closing <= 1e-9 {
        return None;
    }
    let mut t = 0.0;
    let mut f = above(t);
    if f <= 0.0 {
        return Some(0.0);
    }
    for _ in 0..200 {
        if f < 1e-4 * (1.0 + t) {
            return (t < limit).then_some(t);
        }
        let step = (f / closing).max(1e-4);
        let next = t + step;
        if next >= limit {
            let fl = above(limit);
            if fl > 0.0 {
                return None;
            }
            return Some(bisect(&above, t, limit));
        }
        let fn_ = above(next);
        if fn_ <= 0.0 {
            return Some(bisect(&above, t, next));
        }
        t = next;
        f = fn_;
    }
    (t < limit).then_some(t)
}

fn expose(c: [f64; 3], lighting: &Lighting) -> [f32; 3] {
    [
        (c[0] * lighting.exposure * lighting.white_balance[0]) as f32,
        (c[1] * lighting.exposure * lighting.white_balance[1]) as f32,
        (c[2] * lighting.exposure * lighting.white_balance[2]) as f32,
    ]
}

fn bisect(above: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if above(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-5 {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{Grid, Layout, Relief, Terrain};
    use crate::texture::texture_set;
    use cotnav_data::camera::Mounting;
    use nalgebra::UnitQuaternion;

    #[test]
    fn a_flat_world_is_seen_at_the_hand_computed_depth() {
        let terrain = Terrain::new(
            Relief::flat(),
            Layout::uniform(Surface::Gravel),
            Grid::covering([-20.0, -20.0], [20.0, 20.0], 0.1),
        );
        let world = World::new(terrain, Vec::new());
        let textures = texture_set(1, None).unwrap();
        let pitch = 25f64.to_radians();
        let camera = Camera {
            width: 41,
            height: 31,
            fx: 30.0,
            fy: 30.0,
            cx: 20.0,
            cy: 15.0,
            depth_scale: 0.001,
            min_depth_m: 0.1,
            max_depth_m: 10.0,
            base_t_camera: Mounting::looking_forward([0.0, 0.0, 0.7], pitch),
        };
        let renderer = Renderer {
            world: &world,
            textures: &textures,
            camera: &camera,
            seed: 1,
        };
        let pose = Pose::new(nalgebra::Vector3::zeros(), UnitQuaternion::identity())
            .compose(&camera.base_t_camera.pose());
        let frame = renderer.render(&pose, &Lighting::at(1, 0.0));
        // The optical axis meets flat ground 0.7 / sin(25 deg) along the axis.
        let centre = frame.depth_m[15 * 41 + 20] as f64;
        assert!(
            (centre - 0.7 / pitch.sin()).abs() < 1e-3,
            "centre depth {centre}"
        );
        // Row v looks down by pitch + atan((v - cy) / fy); its depth is 0.7 cos(a) / sin(pitch + a) ... along z.
        for v in [20usize, 25, 30] {
            let a = ((v as f64 - 15.0) / 30.0).atan();
            let range = 0.7 / (pitch + a).sin();
            let expected = range * a.cos();
            let got = frame.depth_m[v * 41 + 20] as f64;
            assert!(
                (got - expected).abs() < 1e-3,
                "row {v}: {got} vs {expected}"
            );
        }
        assert!(frame.surface[15 * 41 + 20] == Surface::Gravel.index());
        assert_eq!(frame.surface[0], NO_SURFACE, "the top row looks at the sky");
    }
}
