//! A z-buffered triangle rasteriser for label rendering (the authors use Open3D's renderer):
//! pixel centres at integer coordinates, depth interpolated perspective-correctly.

use cotnav_data::camera::Camera;
use nalgebra::Point3;

/// Nearest depth at which a triangle is drawn; triangles reaching closer are skipped.
pub const NEAR_M: f64 = 0.05;

/// A depth buffer with a value per pixel, reused across keyframes to avoid allocation.
#[derive(Debug, Clone)]
pub struct ZBuffer {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Depth (optical z) per pixel, infinity where nothing was drawn.
    pub depth: Vec<f32>,
    /// Value drawn per pixel.
    pub value: Vec<f32>,
}

impl ZBuffer {
    /// An empty buffer.
    pub fn new(width: usize, height: usize) -> Self {
        ZBuffer {
            width,
            height,
            depth: vec![f32::INFINITY; width * height],
            value: vec![0.0; width * height],
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.depth.fill(f32::INFINITY);
        self.value.fill(0.0);
    }

    /// Draws the triangle with optical-frame vertices `p` and constant `value`, where it is
    /// nearer than what is already drawn.
    pub fn draw_triangle(&mut self, camera: &Camera, p: [Point3<f64>; 3], value: f32) {
        if p.iter().any(|q| q.z < NEAR_M) {
            return;
        }
        let s: Vec<(f64, f64, f64)> = p
            .iter()
            .map(|q| {
                (
                    camera.fx * q.x / q.z + camera.cx,
                    camera.fy * q.y / q.z + camera.cy,
                    1.0 / q.z,
                )
            })
            .collect();
        let area = edge(s[0], s[1], s[2].0, s[2].1);
        if area.abs() < 1e-12 {
            return;
        }
        let (w, h) = (self.width as f64, self.height as f64);
        let u0 = s
            .iter()
            .map(|q| q.0)
            .fold(f64::INFINITY, f64::min)
            .ceil()
            .max(0.0);
        let u1 = s
            .iter()
            .map(|q| q.0)
            .fold(f64::NEG_INFINITY, f64::max)
            .floor()
            .min(w - 1.0);
        let v0 = s
            .iter()
            .map(|q| q.1)
            .fold(f64::INFINITY, f64::min)
            .ceil()
            .max(0.0);
        let v1 = s
            .iter()
            .map(|q| q.1)
            .fold(f64::NEG_INFINITY, f64::max)
            .floor()
            .min(h - 1.0);
        if u0 > u1 || v0 > v1 {
            return;
        }
        for v in v0 as usize..=v1 as usize {
            for u in u0 as usize..=u1 as usize {
                let (x, y) = (u as f64, v as f64);
                let b0 = edge(s[1], s[2], x, y) / area;
                let b1 = edge(s[2], s[0], x, y) / area;
                let b2 = 1.0 - b0 - b1;
                if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                    continue;
                }
                let z = (1.0 / (b0 * s[0].2 + b1 * s[1].2 + b2 * s[2].2)) as f32;
                let i = v * self.width + u;
                if z < self.depth[i] {
                    self.depth[i] = z;
                    self.value[i] = value;
                }
            }
        }
    }
}

fn edge(a: (f64, f64, f64), b: (f64, f64, f64), x: f64, y: f64) -> f64 {
    (b.0 - a.0) * (y - a.1) - (b.1 - a.1) * (x - a.0)
}
