//! Surface appearance: a seamless texture tile per surface, procedural (noise at several scales
//! with class-specific structure) or from a user's photo (`--textures DIR/<surface>.png`); and
//! variant texture sets of other colours and patterns ([`write_variant_set`]), written as PNGs
//! for `--textures`, so that a suite of worlds differs in look and not only in layout.

use super::noise::{fbm, lattice, value_noise};
use cotnav_data::error::{DataError, Result};
use cotnav_data::gt::Surface;
use cotnav_data::seed::hash;
use std::collections::BTreeMap;
use std::path::Path;

/// A tiling texture: linear RGB in [0, 1], repeating every `tile_m` metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
    tile_m: f64,
}

/// Pixels along a side of a procedural tile.
const TILE_PX: usize = 256;

impl Texture {
    /// A texture from an image, repeating every `tile_m` metres along its width.
    pub fn from_image(image: &image::RgbImage, tile_m: f64) -> Self {
        let texels = image
            .pixels()
            .map(|p| {
                [
                    p[0] as f32 / 255.0,
                    p[1] as f32 / 255.0,
                    p[2] as f32 / 255.0,
                ]
            })
            .collect();
        Texture {
            width: image.width() as usize,
            height: image.height() as usize,
            texels,
            tile_m,
        }
    }

    /// Reads a PNG (or any format the `image` crate decodes) as a texture.
    pub fn read(path: &Path, tile_m: f64) -> Result<Self> {
        let image = image::ImageReader::open(path)
            .map_err(|e| DataError::io(path, e))?
            .with_guessed_format()
            .map_err(|e| DataError::io(path, e))?
            .decode()
            .map_err(|e| {
                DataError::format(
                    path,
                    "image data",
                    format!("expected a decodable PNG texture: {e}"),
                )
            })?;
        if image.width() < 2 || image.height() < 2 {
            return Err(DataError::format(
                path,
                "image size",
                "expected a texture of at least 2x2 pixels",
            ));
        }
        Ok(Self::from_image(&image.to_rgb8(), tile_m))
    }

    /// The procedural texture of `surface` for world seed `seed`.
    pub fn procedural(surface: Surface, seed: u64) -> Self {
        let seed = hash(seed, surface.index() as i64, 77);
        let n = TILE_PX;
        let texels = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f64 / n as f64, (i / n) as f64 / n as f64);
                procedural_texel(surface, seed, x, y)
            })
            .collect();
        Texture {
            width: n,
            height: n,
            texels,
            tile_m: tile_size_m(surface),
        }
    }

    /// Bilinearly filtered colour at surface coordinates (u, v) in metres.
    pub fn sample(&self, u: f64, v: f64) -> [f32; 3] {
        let px_per_m = self.width as f64 / self.tile_m;
        let x = (u * px_per_m).rem_euclid(self.width as f64) - 0.5;
        let y = (v * px_per_m).rem_euclid(self.height as f64) - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let xi = |d: i64| (x0 as i64 + d).rem_euclid(self.width as i64) as usize;
        let yi = |d: i64| (y0 as i64 + d).rem_euclid(self.height as i64) as usize;
        let t = |xx: usize, yy: usize| self.texels[yy * self.width + xx];
        let (a, b, c, d) = (
            t(xi(0), yi(0)),
            t(xi(1), yi(0)),
            t(xi(0), yi(1)),
            t(xi(1), yi(1)),
        );
        let mut out = [0.0; 3];
        for k in 0..3 {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            out[k] = top + (bottom - top) * fy;
        }
        out
    }
}

/// World size of one procedural tile of `surface`.
pub fn tile_size_m(surface: Surface) -> f64 {
    match surface {
        Surface::Bark => 1.0,
        Surface::Foliage | Surface::Rock => 1.5,
        _ => 2.0,
    }
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    let t = t.clamp(0.0, 1.0);
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn scale(c: [f64; 3], k: f64) -> [f32; 3] {
    [
        (c[0] * k).clamp(0.0, 1.0) as f32,
        (c[1] * k).clamp(0.0, 1.0) as f32,
        (c[2] * k).clamp(0.0, 1.0) as f32,
    ]
}

/// Periodic fractal noise over the unit tile with base period `cells`.
fn tile_fbm(seed: u64, x: f64, y: f64, cells: i64, octaves: u32) -> f64 {
    fbm(
        seed,
        x * cells as f64,
        y * cells as f64,
        octaves,
        Some(cells),
    )
}

/// A periodic cellular pattern: (per-cell random value, distance to the cell's edge in cell units).
fn cells(seed: u64, x: f64, y: f64, count: i64) -> (f64, f64) {
    let (gx, gy) = (x * count as f64, y * count as f64);
    let (cx, cy) = (gx.floor() as i64, gy.floor() as i64);
    let mut best = (f64::INFINITY, f64::INFINITY, 0.0);
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (ix, iy) = ((cx + dx).rem_euclid(count), (cy + dy).rem_euclid(count));
            let jx = (cx + dx) as f64 + 0.5 + 0.4 * lattice(seed, ix, iy);
            let jy = (cy + dy) as f64 + 0.5 + 0.4 * lattice(seed ^ 1, ix, iy);
            let d = (gx - jx).hypot(gy - jy);
            if d < best.0 {
                best = (d, best.0, lattice(seed ^ 2, ix, iy));
            } else if d < best.1 {
                best.1 = d;
            }
        }
    }
    (best.2, best.1 - best.0)
}

fn procedural_texel(surface: Surface, seed: u64, x: f64, y: f64) -> [f32; 3] {
    let fine = tile_fbm(seed, x, y, 64, 3);
    let mid = tile_fbm(seed ^ 0xA, x, y, 8, 4);
    match surface {
        Surface::Asphalt => {
            let speck = value_noise(seed ^ 0xB, x * 256.0, y * 256.0, Some(256));
            let base = [0.24, 0.24, 0.25];
            let k = 1.0 + 0.10 * mid + 0.08 * fine + if speck > 0.75 { 0.35 } else { 0.0 };
            scale(base, k)
        }
        Surface::Concrete => {
            let joint = (x * 2.0)
                .fract()
                .min(1.0 - (x * 2.0).fract())
                .min((y * 2.0).fract().min(1.0 - (y * 2.0).fract()));
            let base = [0.66, 0.64, 0.6];
            let k = 1.0 + 0.06 * mid + 0.05 * fine - if joint < 0.006 { 0.35 } else { 0.0 };
            scale(base, k)
        }
        Surface::Gravel => {
            let (value, edge) = cells(seed, x, y, 48);
            let stone = mix([0.45, 0.42, 0.38], [0.7, 0.67, 0.62], 0.5 + 0.5 * value);
            let k = if edge < 0.12 { 0.55 } else { 1.0 + 0.1 * fine };
            scale(stone, k)
        }
        Surface::Dirt => {
            let blotch = tile_fbm(seed ^ 0xC, x, y, 4, 3);
            let base = mix([0.36, 0.26, 0.17], [0.5, 0.38, 0.25], 0.5 + 0.6 * blotch);
            scale(base, 1.0 + 0.08 * mid + 0.1 * fine)
        }
        Surface::ShortGrass => {
            let tint = tile_fbm(seed ^ 0xD, x, y, 4, 2);
            let base = mix([0.2, 0.42, 0.12], [0.32, 0.48, 0.16], 0.5 + 0.5 * tint);
            scale(base, 1.0 + 0.06 * mid + 0.14 * fine)
        }
        Surface::TallGrass => {
            let streak = fbm(seed ^ 0xE, x * 160.0, y * 10.0, 3, Some(160));
            let tint = tile_fbm(seed ^ 0xF, x, y, 4, 2);
            let base = mix([0.36, 0.42, 0.16], [0.55, 0.52, 0.24], 0.5 + 0.6 * tint);
            scale(base, 1.0 + 0.25 * streak + 0.1 * mid)
        }
        Surface::Bark => {
            let ridge = fbm(seed ^ 0x10, x * 48.0, y * 4.0, 3, Some(48));
            scale([0.3, 0.22, 0.15], 1.0 + 0.3 * ridge)
        }
        Surface::Foliage => {
            let leaves = tile_fbm(seed ^ 0x11, x, y, 32, 3);
            let base = mix([0.08, 0.22, 0.07], [0.2, 0.4, 0.12], 0.5 + 0.8 * leaves);
            scale(base, 1.0 + 0.1 * mid)
        }
        Surface::Rock => {
            let spots = tile_fbm(seed ^ 0x12, x, y, 16, 4);
            let base = mix([0.42, 0.41, 0.4], [0.62, 0.6, 0.57], 0.5 + 0.7 * spots);
            scale(base, 1.0 + 0.08 * fine)
        }
        Surface::Wall => {
            let row = (y * 16.0).floor();
            let bx = x * 8.0 + if row as i64 % 2 == 0 { 0.0 } else { 0.5 };
            let mortar = (y * 16.0).fract() < 0.12 || bx.fract() < 0.06;
            let brick = lattice(seed ^ 0x13, bx.floor() as i64 % 8, row as i64);
            if mortar {
                scale([0.7, 0.68, 0.64], 1.0 + 0.05 * fine)
            } else {
                scale(
                    mix([0.5, 0.24, 0.17], [0.62, 0.32, 0.22], 0.5 + 0.5 * brick),
                    1.0 + 0.07 * fine,
                )
            }
        }
        Surface::Curb => {
            let block_joint = (x * 4.0).fract() < 0.02;
            let base = [0.8, 0.79, 0.76];
            let k = 1.0 + 0.05 * mid + 0.06 * fine - if block_joint { 0.3 } else { 0.0 };
            scale(base, k)
        }
    }
}

/// The texture of every surface: procedural, except those replaced by a PNG of `dir` named after
/// the surface (`gravel.png`). A PNG whose name is no surface is an error listing the valid names.
pub fn texture_set(seed: u64, dir: Option<&Path>) -> Result<BTreeMap<Surface, Texture>> {
    let mut set: BTreeMap<Surface, Texture> = Surface::ALL
        .iter()
        .map(|&s| (s, Texture::procedural(s, seed)))
        .collect();
    let Some(dir) = dir else { return Ok(set) };
    let entries = std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))?;
    let mut paths: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")))
        .collect();
    paths.sort();
    for path in paths {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some(surface) = Surface::from_name(&stem) else {
            let names: Vec<_> = Surface::ALL.iter().map(|s| s.name()).collect();
            return Err(DataError::format(
                &path,
                "file name",
                format!(
                    "`{stem}` is no surface; expected one of {}",
                    names.join(", ")
                ),
            ));
        };
        set.insert(surface, Texture::read(&path, tile_size_m(surface))?);
    }
    Ok(set)
}

/// The typical colour of a surface, which the variant sets vary around.
fn typical_colour(surface: Surface) -> [f64; 3] {
    match surface {
        Surface::Asphalt => [0.24, 0.24, 0.25],
        Surface::Concrete => [0.66, 0.64, 0.6],
        Surface::Gravel => [0.57, 0.54, 0.5],
        Surface::Dirt => [0.43, 0.32, 0.21],
        Surface::ShortGrass => [0.26, 0.45, 0.14],
        Surface::TallGrass => [0.45, 0.47, 0.2],
        Surface::Bark => [0.3, 0.22, 0.15],
        Surface::Foliage => [0.14, 0.31, 0.1],
        Surface::Rock => [0.52, 0.5, 0.48],
        Surface::Wall => [0.56, 0.28, 0.2],
        Surface::Curb => [0.8, 0.79, 0.76],
    }
}

/// The look of one surface in a variant set: two colours, a pattern and its scale.
struct VariantLook {
    colours: [[f64; 3]; 2],
    pattern: u64,
    cells: i64,
    contrast: f64,
    grain: f64,
    seed: u64,
}

impl VariantLook {
    fn new(variant: u64, surface: Surface) -> Self {
        let seed = hash(variant, surface.index() as i64, 0x7E57);
        let u = |k: i64| 0.5 + 0.5 * lattice(seed, k, 1);
        let typical = typical_colour(surface);
        // Brightness 0.6-1.45x and a tint of up to ±15 % per channel: another paint, stone or
        // season of grass, still recognisably the same kind of surface.
        let brightness = 0.6 + 0.85 * u(0);
        let tint = |k: i64, c: f64| c * brightness * (0.85 + 0.3 * u(k));
        let first = [
            tint(1, typical[0]),
            tint(2, typical[1]),
            tint(3, typical[2]),
        ];
        let shade = 0.6 + 0.8 * u(4);
        let second = [
            first[0] * shade * (0.9 + 0.2 * u(5)),
            first[1] * shade * (0.9 + 0.2 * u(6)),
            first[2] * shade * (0.9 + 0.2 * u(7)),
        ];
        VariantLook {
            colours: [first, second],
            pattern: hash(seed, 7, 7) % 4,
            cells: [2, 4, 8, 16, 32, 48][(hash(seed, 8, 8) % 6) as usize],
            contrast: 0.1 + 0.35 * u(9),
            grain: 0.03 + 0.15 * u(10),
            seed,
        }
    }

    fn texel(&self, x: f64, y: f64) -> [f32; 3] {
        let seed = self.seed;
        let fine = tile_fbm(seed ^ 0x21, x, y, 64, 2);
        let t = match self.pattern {
            // Blotches.
            0 => 0.5 + 0.7 * tile_fbm(seed ^ 0x22, x, y, self.cells.min(8), 4),
            // Stones with dark joints.
            1 => {
                let (value, edge) = cells(seed ^ 0x23, x, y, self.cells.max(12));
                if edge < 0.1 {
                    -0.3
                } else {
                    0.5 + 0.5 * value
                }
            }
            // Streaks along one axis.
            2 => {
                let n = self.cells.max(16) * 4;
                0.5 + 0.8 * fbm(seed ^ 0x24, x * n as f64, y * 6.0, 3, Some(n))
            }
            // Speckles on a smooth ground.
            _ => {
                let speck = value_noise(seed ^ 0x25, x * 128.0, y * 128.0, Some(128));
                0.4 * tile_fbm(seed ^ 0x26, x, y, 4, 2) + if speck > 0.6 { 0.9 } else { 0.2 }
            }
        };
        let colour = mix(self.colours[0], self.colours[1], t);
        scale(colour, 1.0 + self.contrast * (t - 0.5) + self.grain * fine)
    }
}

/// Writes variant texture set `variant` into `dir` (created if needed): one
/// `<surface>.png` tile for every surface, whose colours, pattern and contrast are drawn from
/// `variant` around each surface's typical colour, so `cotnav synth --textures dir` gives a
/// world of another look. The same variant gives the same bytes.
pub fn write_variant_set(variant: u64, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| DataError::io(dir, e))?;
    for surface in Surface::ALL {
        let look = VariantLook::new(variant, surface);
        let n = TILE_PX as u32;
        let image = image::RgbImage::from_fn(n, n, |px, py| {
            let c = look.texel(px as f64 / n as f64, py as f64 / n as f64);
            image::Rgb(c.map(|v| (v * 255.0).round() as u8))
        });
        cotnav_data::images::write_rgb(&dir.join(format!("{}.png", surface.name())), &image)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variant_sets_are_reproducible_complete_and_differ_in_look() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b, again) = (
            dir.path().join("a"),
            dir.path().join("b"),
            dir.path().join("again"),
        );
        write_variant_set(1, &a).unwrap();
        write_variant_set(2, &b).unwrap();
        write_variant_set(1, &again).unwrap();
        let set = texture_set(9, Some(&a)).unwrap();
        assert_eq!(set.len(), Surface::ALL.len());
        let mean = |dir: &Path, s: Surface| {
            let image = image::open(dir.join(format!("{}.png", s.name())))
                .unwrap()
                .to_rgb8();
            let n = image.pixels().len() as f64;
            let mut m = [0.0; 3];
            for p in image.pixels() {
                for k in 0..3 {
                    m[k] += p[k] as f64 / n;
                }
            }
            m
        };
        let mut moved = 0;
        for s in Surface::ALL {
            let name = format!("{}.png", s.name());
            assert_eq!(
                std::fs::read(a.join(&name)).unwrap(),
                std::fs::read(again.join(&name)).unwrap(),
                "{name} differs between two writes of one variant"
            );
            let (ma, mb) = (mean(&a, s), mean(&b, s));
            let distance: f64 = (0..3).map(|k| (ma[k] - mb[k]).abs()).sum();
            moved += usize::from(distance > 12.0);
        }
        assert!(
            moved >= Surface::ALL.len() / 2,
            "only {moved} surfaces look different between variants 1 and 2"
        );
    }
}
