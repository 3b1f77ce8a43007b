//! Non-traversable obstacles of the synthetic world (paper assumption 2: what stands above the
//! robot's body): trees, rocks, bushes and walls, built from primitives a ray can hit.

use cotnav_data::gt::Surface;
use nalgebra::{Point3, Vector3};

/// A solid a ray can hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A vertical cylinder with a flat top.
    Cylinder {
        /// Axis position (x, y).
        centre: [f64; 2],
        /// Radius.
        radius: f64,
        /// Bottom height.
        z0: f64,
        /// Top height.
        z1: f64,
    },
    /// An ellipsoid rotated by `yaw` about the vertical.
    Ellipsoid {
        /// Centre.
        centre: [f64; 3],
        /// Semi-axes along its local x, y, z.
        radii: [f64; 3],
        /// Rotation about z.
        yaw: f64,
    },
    /// A box rotated by `yaw` about the vertical.
    Cuboid {
        /// Centre.
        centre: [f64; 3],
        /// Half extents along its local x, y, z.
        half: [f64; 3],
        /// Rotation about z.
        yaw: f64,
    },
}

/// Where a ray hit a primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// Outward unit normal.
    pub normal: Vector3<f64>,
    /// Texture coordinates in metres on the surface.
    pub uv: [f64; 2],
}

/// One primitive with its material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Geometry.
    pub shape: Shape,
    /// Material (and gt class).
    pub surface: Surface,
}

fn rotate_z(v: Vector3<f64>, yaw: f64) -> Vector3<f64> {
    let (s, c) = yaw.sin_cos();
    Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

impl Shape {
    /// Centre and radius of a sphere enclosing the shape.
    pub fn bounding_sphere(&self) -> (Point3<f64>, f64) {
        match *self {
            Shape::Cylinder {
                centre,
                radius,
                z0,
                z1,
            } => {
                let half = (z1 - z0) / 2.0;
                (
                    Point3::new(centre[0], centre[1], z0 + half),
                    radius.hypot(half),
                )
            }
            Shape::Ellipsoid { centre, radii, .. } => {
                (Point3::from(centre), radii[0].max(radii[1]).max(radii[2]))
            }
            Shape::Cuboid { centre, half, .. } => (
                Point3::from(centre),
                (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt(),
            ),
        }
    }

    /// The nearest hit of the ray `origin + t dir` (|dir| = 1) with t in (t_min, t_max).
    pub fn intersect(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
    ) -> Option<Hit> {
        match *self {
            Shape::Cylinder {
                centre,
                radius,
                z0,
                z1,
            } => {
                let (ox, oy) = (origin.x - centre[0], origin.y - centre[1]);
                let a = dir.x * dir.x + dir.y * dir.y;
                let mut best: Option<Hit> = None;
                if a > 1e-12 {
                    let b = ox * dir.x + oy * dir.y;
                    let c = ox * ox + oy * oy - radius * radius;
                    let disc = b * b - a * c;
                    if disc >= 0.0 {
                        let t = (-b - disc.sqrt()) / a;
                        let z = origin.z + t * dir.z;
                        if t > t_min && t < t_max && z >= z0 && z <= z1 {
                            let (px, py) = (ox + t * dir.x, oy + t * dir.y);
                            best = Some(Hit {
                                t,
                                normal: Vector3::new(px / radius, py / radius, 0.0),
                                uv: [py.atan2(px) * radius, z],
                            });
                        }
                    }
                }
                if dir.z < -1e-12 && origin.z > z1 {
                    let t = (z1 - origin.z) / dir.z;
                    let (px, py) = (ox + t * dir.x, oy + t * dir.y);
                    if t > t_min
                        && t < t_max
                        && px * px + py * py <= radius * radius
                        && best.is_none_or(|h| t < h.t)
                    {
                        best = Some(Hit {
                            t,
                            normal: Vector3::z(),
                            uv: [px, py],
                        });
                    }
                }
                best
            }
            Shape::Ellipsoid { centre, radii, yaw } => {
                let o = rotate_z(origin - Point3::from(centre), -yaw);
                let d = rotate_z(*dir, -yaw);
                let os = Vector3::new(o.x / radii[0], o.y / radii[1], o.z / radii[2]);
                let ds = Vector3::new(d.x / radii[0], d.y / radii[1], d.z / radii[2]);
                let a = ds.dot(&ds);
                let b = os.dot(&ds);
                let c = os.dot(&os) - 1.0;
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                if !(t > t_min && t < t_max) {
                    return None;
                }
                let p = o + d * t;
                let n = Vector3::new(
                    p.x / (radii[0] * radii[0]),
                    p.y / (radii[1] * radii[1]),
                    p.z / (radii[2] * radii[2]),
                );
                let mean_radius = (radii[0] + radii[1]) / 2.0;
                Some(Hit {
                    t,
                    normal: rotate_z(n, yaw).normalize(),
                    uv: [p.y.atan2(p.x) * mean_radius, p.z],
                })
            }
            Shape::Cuboid { centre, half, yaw } => {
                let o = rotate_z(origin - Point3::from(centre), -yaw);
                let d = rotate_z(*dir, -yaw);
                let mut t_near = f64::NEG_INFINITY;
                let mut t_far = f64::INFINITY;
                let mut axis = 0;
                for i in 0..3 {
                    if d[i].abs() < 1e-12 {
                        if o[i].abs() > half[i] {
                            return None;
                        }
                        continue;
                    }
                    let t1 = (-half[i] - o[i]) / d[i];
                    let t2 = (half[i] - o[i]) / d[i];
                    let (lo, hi) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                    if lo > t_near {
                        t_near = lo;
                        axis = i;
                    }
                    t_far = t_far.min(hi);
                }
                if t_near > t_far || !(t_near > t_min && t_near < t_max) {
                    return None;
                }
                let mut n = Vector3::zeros();
                n[axis] = -d[axis].signum();
                let p = o + d * t_near;
                let uv = match axis {
                    0 => [p.y, p.z],
                    1 => [p.x, p.z],
                    _ => [p.x, p.y],
                };
                Some(Hit {
                    t: t_near,
                    normal: rotate_z(n, yaw),
                    uv,
                })
            }
        }
    }

    /// Whether the ground point (x, y) lies under the shape's part below height `z_top`, i.e.
    /// whether a robot whose top is at `z_top` would collide there.
    pub fn blocks(&self, x: f64, y: f64, z_top: f64) -> bool {
        match *self {
            Shape::Cylinder {
                centre, radius, z0, ..
            } => z0 < z_top && (x - centre[0]).hypot(y - centre[1]) <= radius,
            Shape::Ellipsoid { centre, radii, yaw } => {
                let dz = (z_top.min(centre[2]) - centre[2]) / radii[2];
                if centre[2] - radii[2] >= z_top || dz.abs() >= 1.0 {
                    return false;
                }
                let scale = (1.0 - dz * dz).sqrt();
                let p = rotate_z(Vector3::new(x - centre[0], y - centre[1], 0.0), -yaw);
                (p.x / (radii[0] * scale)).powi(2) + (p.y / (radii[1] * scale)).powi(2) <= 1.0
            }
            Shape::Cuboid { centre, half, yaw } => {
                let p = rotate_z(Vector3::new(x - centre[0], y - centre[1], 0.0), -yaw);
                centre[2] - half[2] < z_top && p.x.abs() <= half[0] && p.y.abs() <= half[1]
            }
        }
    }
}
