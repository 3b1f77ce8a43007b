//! The ground of the synthetic world: gentle relief, and a layout of terrain classes as roads,
//! paths and organically bounded patches, cached in a raster for rendering.

use super::noise::{fbm, value_noise};
use cotnav_data::gt::Surface;
use rand::Rng;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// One plane wave of the relief.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Wave {
    kx: f64,
    ky: f64,
    amplitude_m: f64,
    phase: f64,
}

/// Gentle relief: height above the world's z = 0 as a sum of plane waves, with a known bound on
/// its slope (the ray caster's step bound).
#[derive(Debug, Clone, PartialEq)]
pub struct Relief {
    waves: Vec<Wave>,
    max_slope: f64,
}

impl Relief {
    /// Random relief of about `amplitude_m` with slope at most `max_slope`, wavelengths 15-60 m.
    pub fn random(rng: &mut impl Rng, amplitude_m: f64, max_slope: f64) -> Self {
        let mut waves: Vec<Wave> = (0..4)
            .map(|_| {
                let wavelength = rng.random_range(15.0..60.0);
                let angle = rng.random_range(0.0..TAU);
                let k = TAU / wavelength;
                Wave {
                    kx: k * angle.cos(),
                    ky: k * angle.sin(),
                    amplitude_m: amplitude_m * rng.random_range(0.3..1.0) / 2.0,
                    phase: rng.random_range(0.0..TAU),
                }
            })
            .collect();
        let slope: f64 = waves.iter().map(|w| w.amplitude_m * w.kx.hypot(w.ky)).sum();
        if slope > max_slope {
            for w in &mut waves {
                w.amplitude_m *= max_slope / slope;
            }
        }
        let max_slope = waves.iter().map(|w| w.amplitude_m * w.kx.hypot(w.ky)).sum();
        Relief { waves, max_slope }
    }

    /// Flat ground at z = 0.
    pub fn flat() -> Self {
        Relief {
            waves: Vec::new(),
            max_slope: 0.0,
        }
    }

    /// Ground height at (x, y).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.waves
            .iter()
            .map(|w| w.amplitude_m * (w.kx * x + w.ky * y + w.phase).sin())
            .sum()
    }

    /// Gradient (dh/dx, dh/dy) at (x, y).
    pub fn gradient(&self, x: f64, y: f64) -> (f64, f64) {
        self.waves.iter().fold((0.0, 0.0), |(gx, gy), w| {
            let c = w.amplitude_m * (w.kx * x + w.ky * y + w.phase).cos();
            (gx + c * w.kx, gy + c * w.ky)
        })
    }

    /// An upper bound on |gradient| anywhere.
    pub fn max_slope(&self) -> f64 {
        self.max_slope
    }
}

/// A road or path: a strip of one surface along a gently curving centre line.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// A point of the centre line.
    pub origin: [f64; 2],
    /// Unit direction of the centre line at `origin`.
    pub direction: [f64; 2],
    /// Width of the strip.
    pub width_m: f64,
    /// Its surface.
    pub surface: Surface,
    /// Lateral wiggles of the centre line, zero at `origin`: (amplitude m, wavenumber rad/m, phase).
    pub wiggles: Vec<(f64, f64, f64)>,
    /// Amplitude of the edge's roughness.
    pub edge_noise_m: f64,
    /// Seed of the edge's roughness.
    pub seed: u64,
}

impl Band {
    /// Whether (x, y) lies on the strip.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        let s = dx * self.direction[0] + dy * self.direction[1];
        let d = -dx * self.direction[1] + dy * self.direction[0];
        let centre: f64 = self
            .wiggles
            .iter()
            .map(|(a, k, p)| a * ((k * s + p).sin() - p.sin()))
            .sum();
        let edge = self.edge_noise_m * value_noise(self.seed, s / 0.7, d.signum(), None);
        (d - centre).abs() < self.width_m / 2.0 + edge
    }
}

/// A family of patches of one surface: where a noise field exceeds a threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct Patches {
    /// The patches' surface.
    pub surface: Surface,
    /// Typical patch size.
    pub scale_m: f64,
    /// Field threshold in [-1, 1]; higher means fewer patches.
    pub threshold: f64,
    /// Seed of the field.
    pub seed: u64,
}

/// The terrain class of every ground point: bands over patches over a base surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Surface where nothing else is.
    pub base: Surface,
    /// Patch families; where several exceed their threshold, the largest excess wins.
    pub patches: Vec<Patches>,
    /// Roads and paths; later bands lie on top of earlier ones.
    pub bands: Vec<Band>,
    /// Domain warp amplitude that makes patch boundaries organic.
    pub warp_m: f64,
    /// Seed of the warp.
    pub seed: u64,
}

impl Layout {
    /// A layout of one surface everywhere.
    pub fn uniform(surface: Surface) -> Self {
        Layout {
            base: surface,
            patches: Vec::new(),
            bands: Vec::new(),
            warp_m: 0.0,
            seed: 0,
        }
    }

    /// The surface of the patches and base alone at (x, y).
    pub fn patch_surface_at(&self, x: f64, y: f64) -> Surface {
        let wx = x + self.warp_m * fbm(self.seed, x / 5.0, y / 5.0, 3, None);
        let wy = y + self.warp_m * fbm(self.seed ^ 0x5555, x / 5.0, y / 5.0, 3, None);
        let mut best = (self.base, 0.0);
        for p in &self.patches {
            let excess = fbm(p.seed, wx / p.scale_m, wy / p.scale_m, 4, None) - p.threshold;
            if excess > best.1 {
                best = (p.surface, excess);
            }
        }
        best.0
    }

    /// The terrain class at (x, y).
    pub fn surface_at(&self, x: f64, y: f64) -> Surface {
        self.bands
            .iter()
            .rev()
            .find(|b| b.contains(x, y))
            .map(|b| b.surface)
            .unwrap_or_else(|| self.patch_surface_at(x, y))
    }
}

/// A regular grid over the world's ground, row-major with rows along +y.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// World (x, y) of the corner of cell (0, 0).
    pub origin: [f64; 2],
    /// Cell side.
    pub resolution_m: f64,
    /// Cells along x.
    pub cols: usize,
    /// Cells along y.
    pub rows: usize,
}

impl Grid {
    /// The grid covering [min, max] at `resolution_m`.
    pub fn covering(min: [f64; 2], max: [f64; 2], resolution_m: f64) -> Self {
        Grid {
            origin: min,
            resolution_m,
            cols: ((max[0] - min[0]) / resolution_m).ceil().max(1.0) as usize,
            rows: ((max[1] - min[1]) / resolution_m).ceil().max(1.0) as usize,
        }
    }

    /// World (x, y) of the centre of cell (row, col).
    pub fn cell_centre(&self, row: usize, col: usize) -> (f64, f64) {
        (
            self.origin[0] + (col as f64 + 0.5) * self.resolution_m,
            self.origin[1] + (row as f64 + 0.5) * self.resolution_m,
        )
    }

    /// The cell containing (x, y), clamped to the grid.
    pub fn clamped_cell(&self, x: f64, y: f64) -> (usize, usize) {
        let col = ((x - self.origin[0]) / self.resolution_m).floor();
        let row = ((y - self.origin[1]) / self.resolution_m).floor();
        (
            row.clamp(0.0, (self.rows - 1) as f64) as usize,
            col.clamp(0.0, (self.cols - 1) as f64) as usize,
        )
    }

    /// The far corner (max x, max y).
    pub fn max(&self) -> [f64; 2] {
        [
            self.origin[0] + self.cols as f64 * self.resolution_m,
            self.origin[1] + self.rows as f64 * self.resolution_m,
        ]
    }
}

/// The ground: relief plus layout, with the layout cached on a fine grid.
#[derive(Debug, Clone)]
pub struct Terrain {
    /// The relief.
    pub relief: Relief,
    /// The analytic layout.
    pub layout: Layout,
    grid: Grid,
    classes: Vec<Surface>,
}

impl Terrain {
    /// Caches `layout` over `grid` (in parallel over rows).
    pub fn new(relief: Relief, layout: Layout, grid: Grid) -> Self {
        let classes = (0..grid.rows)
            .into_par_iter()
            .flat_map_iter(|row| {
                let layout = &layout;
                (0..grid.cols).map(move |col| {
                    let (x, y) = grid.cell_centre(row, col);
                    layout.surface_at(x, y)
                })
            })
            .collect();
        Terrain {
            relief,
            layout,
            grid,
            classes,
        }
    }

    /// The grid of the class cache.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The terrain class at (x, y) from the cache (the edge cell outside it).
    pub fn surface_at(&self, x: f64, y: f64) -> Surface {
        let (row, col) = self.grid.clamped_cell(x, y);
        self.classes[row * self.grid.cols + col]
    }

    /// Ground height at (x, y).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.relief.height(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_relief_slope_stays_under_its_bound() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let relief = Relief::random(&mut rng, 0.8, 0.08);
        assert!(relief.max_slope() <= 0.08 + 1e-12);
        for i in 0..2000 {
            let (x, y) = ((i % 50) as f64 * 1.7 - 40.0, (i / 50) as f64 * 2.3 - 40.0);
            let (gx, gy) = relief.gradient(x, y);
            assert!(gx.hypot(gy) <= relief.max_slope() + 1e-12);
            let numeric = (relief.height(x + 1e-5, y) - relief.height(x - 1e-5, y)) / 2e-5;
            assert!((numeric - gx).abs() < 1e-6);
        }
    }

    #[test]
    fn a_band_covers_its_width() {
        let band = Band {
            origin: [0.0, 0.0],
            direction: [1.0, 0.0],
            width_m: 4.0,
            surface: Surface::Asphalt,
            wiggles: Vec::new(),
            edge_noise_m: 0.0,
            seed: 0,
        };
        assert!(band.contains(10.0, 1.9) && band.contains(-3.0, -1.9));
        assert!(!band.contains(10.0, 2.1) && !band.contains(0.0, -2.1));
    }
}
