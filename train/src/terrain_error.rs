//! Error per terrain: the mean absolute error of the predicted COT against `gt/` for each
//! surface class of the synthetic world's `gt/class/` images, so a run says which terrains it
//! gets wrong (paper §IV-C compares predictions with the terrain's measured COT); where
//! `gt/shadow/` exists, also in sun and in cast shadow apart, so a model that reads shadows as
//! terrain shows it.

use cotnav_data::gt::Sunlight;
use cotnav_data::gt::{Surface, NO_SURFACE};
use serde::{Deserialize, Serialize};

/// Mean absolute error of one surface class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TerrainRow {
    /// The surface's name (`asphalt`, ..., `wall`).
    pub surface: String,
    /// Its true COT in the synthetic world (obstacles carry the non-traversable value in gt).
    pub true_cot: Option<f64>,
    /// Mean |prediction - gt| over its pixels.
    pub mae: f64,
    /// Pixels counted.
    pub pixels: u64,
    /// Mean |prediction - gt| over its sunlit pixels, where `gt/shadow/` says which.
    pub mae_sun: Option<f64>,
    /// Mean |prediction - gt| over its pixels in shadow.
    pub mae_shadow: Option<f64>,
    /// Pixels in shadow.
    pub shadow_pixels: u64,
    /// Mean predicted COT over its sunlit pixels: what the network takes the lit terrain for.
    #[serde(default)]
    pub predicted_sun: Option<f64>,
    /// Mean predicted COT over its pixels in shadow.
    #[serde(default)]
    pub predicted_shadow: Option<f64>,
    /// The sunlit MAE at the shadows' places: per stratum of image distance to the nearest
    /// obstacle ([`OBSTACLE_DISTANCE_BINS_PX`]) and depth return, the sunlit MAE weighted by the
    /// stratum's shadowed pixels. A cast shadow lies beside what casts it, so `mae_shadow /
    /// mae_sun` also counts the error every pixel beside an obstacle has; this compares like
    /// with like.
    #[serde(default)]
    pub mae_sun_matched: Option<f64>,
    /// The shadowed MAE over the same strata (equal to `mae_shadow` when every shadowed
    /// pixel's stratum has sunlit pixels too).
    #[serde(default)]
    pub mae_shadow_matched: Option<f64>,
    /// Shadowed pixels in those strata.
    #[serde(default)]
    pub shadow_pixels_matched: u64,
    /// Mean |prediction - gt| over the same shadowed pixels as `mae_shadow`, predicted on the
    /// keyframe's twin rendered without cast shadows (`gt/unshadowed/`, synthetic worlds): the
    /// error of the shadows' places with nothing changed but the shadow, so `mae_shadow` over
    /// it is what the cast shadow itself does to the prediction.
    #[serde(default)]
    pub mae_shadow_unshadowed: Option<f64>,
    /// Mean predicted COT over those pixels on the twin without cast shadows.
    #[serde(default)]
    pub predicted_shadow_unshadowed: Option<f64>,
}

/// Upper edges (pixels) of the bins of a pixel's image distance to the nearest obstacle pixel,
/// the last bin open: with the depth return, the strata inside which sun and shadow are compared
/// like with like (a cast shadow lies beside what casts it, where every pixel's error is larger).
pub const OBSTACLE_DISTANCE_BINS_PX: [f32; 5] = [2.0, 4.0, 8.0, 16.0, 32.0];

/// Strata: the distance bins, each with and without a depth return.
const STRATA: usize = 2 * (OBSTACLE_DISTANCE_BINS_PX.len() + 1);

/// Per sunlight ([`Sunlight::ALL`] order) and stratum.
type PerStratum<T> = [[T; STRATA]; 3];

/// Running sums of absolute errors over pixels with gt != 0, per surface class, per sunlight
/// ([`Sunlight::Sky`] collects pixels whose sunlight is not known) and per stratum (distance to
/// the nearest obstacle, depth return), from which the sunlit error at the shadows' places is
/// reweighted.
#[derive(Debug, Clone)]
pub struct TerrainMae {
    sums: Vec<PerStratum<f64>>,
    counts: Vec<PerStratum<u64>>,
    predicted: Vec<[f64; 3]>,
    /// Per class, over shadowed pixels predicted on the unshadowed twin: the absolute error,
    /// the prediction and the pixels.
    unshadowed: Vec<(f64, f64, u64)>,
}

impl Default for TerrainMae {
    fn default() -> Self {
        TerrainMae {
            sums: vec![[[0.0; STRATA]; 3]; 256],
            counts: vec![[[0; STRATA]; 3]; 256],
            predicted: vec![[0.0; 3]; 256],
            unshadowed: vec![(0.0, 0.0, 0); 256],
        }
    }
}

/// One image's ground truth beside a prediction, all planes of `width` columns and the same length.
#[derive(Debug, Clone, Copy)]
pub struct TerrainImage<'a> {
    /// Predicted COT per pixel.
    pub prediction: &'a [f32],
    /// The gt COT per pixel (0: none).
    pub gt: &'a [f32],
    /// Surface class index per pixel (`gt/class/`).
    pub class: &'a [u8],
    /// `gt/shadow/` values, where known.
    pub sunlight: Option<&'a [u8]>,
    /// Depth per pixel (0: no return), where known; without it every pixel counts as a return.
    pub depth: Option<&'a [f32]>,
    /// Predicted COT per pixel on the keyframe's twin without cast shadows
    /// (`gt/unshadowed/`), where it exists.
    pub prediction_unshadowed: Option<&'a [f32]>,
    /// Columns of the planes.
    pub width: usize,
}

impl TerrainMae {
    /// Adds one image.
    pub fn add(&mut self, image: TerrainImage<'_>) {
        let obstacle_px = obstacle_distance_px(image.class, image.width);
        for (i, ((&p, &g), &c)) in image
            .prediction
            .iter()
            .zip(image.gt)
            .zip(image.class)
            .enumerate()
        {
            if g != 0.0 && c != NO_SURFACE {
                let light = image
                    .sunlight
                    .and_then(|s| Sunlight::from_index(s[i]))
                    .unwrap_or(Sunlight::Sky) as usize;
                let bin = OBSTACLE_DISTANCE_BINS_PX
                    .iter()
                    .take_while(|&&edge| obstacle_px[i] >= edge)
                    .count();
                let returns = image.depth.is_none_or(|d| d[i] > 0.0);
                let stratum = 2 * bin + returns as usize;
                self.sums[c as usize][light][stratum] += (p - g).abs() as f64;
                self.counts[c as usize][light][stratum] += 1;
                self.predicted[c as usize][light] += p as f64;
                let in_shadow = light == Sunlight::Shadow as usize;
                if let Some(twin) = image.prediction_unshadowed.filter(|_| in_shadow) {
                    let slot = &mut self.unshadowed[c as usize];
                    slot.0 += (twin[i] - g).abs() as f64;
                    slot.1 += twin[i] as f64;
                    slot.2 += 1;
                }
            }
        }
    }

    /// Adds the sums of another running MAE.
    pub fn merge(&mut self, other: &TerrainMae) {
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            for (a, b) in a.iter_mut().flatten().zip(b.iter().flatten()) {
                *a += b;
            }
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            for (a, b) in a.iter_mut().flatten().zip(b.iter().flatten()) {
                *a += b;
            }
        }
        for (a, b) in self.predicted.iter_mut().zip(&other.predicted) {
            for k in 0..3 {
                a[k] += b[k];
            }
        }
        for (a, b) in self.unshadowed.iter_mut().zip(&other.unshadowed) {
            a.0 += b.0;
            a.1 += b.1;
            a.2 += b.2;
        }
    }

    /// One row per class seen, in class order.
    pub fn rows(&self) -> Vec<TerrainRow> {
        let mean = |sum: f64, count: u64| (count > 0).then(|| sum / count as f64);
        (0..=255u8)
            .filter(|&c| self.counts[c as usize].iter().flatten().sum::<u64>() > 0)
            .map(|c| {
                let (sums, counts) = (&self.sums[c as usize], &self.counts[c as usize]);
                let total = |light: usize| -> (f64, u64) {
                    (sums[light].iter().sum(), counts[light].iter().sum())
                };
                let predicted = self.predicted[c as usize];
                let (twin_sum, twin_predicted, twin_n) = self.unshadowed[c as usize];
                let surface = Surface::from_index(c);
                let pixels = counts.iter().flatten().sum();
                let (sun, shadow) = (Sunlight::Sun as usize, Sunlight::Shadow as usize);
                let ((sun_sum, sun_n), (shadow_sum, shadow_n)) = (total(sun), total(shadow));
                let matched =
                    matched_errors(&sums[sun], &counts[sun], &sums[shadow], &counts[shadow]);
                TerrainRow {
                    surface: surface.map_or_else(|| format!("class {c}"), |s| s.name().into()),
                    true_cot: surface.and_then(Surface::terrain_cot),
                    mae: sums.iter().flatten().sum::<f64>() / pixels as f64,
                    pixels,
                    mae_sun: mean(sun_sum, sun_n),
                    mae_shadow: mean(shadow_sum, shadow_n),
                    shadow_pixels: shadow_n,
                    predicted_sun: mean(predicted[sun], sun_n),
                    predicted_shadow: mean(predicted[shadow], shadow_n),
                    mae_sun_matched: matched.map(|m| m.sun),
                    mae_shadow_matched: matched.map(|m| m.shadow),
                    shadow_pixels_matched: matched.map_or(0, |m| m.shadow_pixels),
                    mae_shadow_unshadowed: mean(twin_sum, twin_n),
                    predicted_shadow_unshadowed: mean(twin_predicted, twin_n),
                }
            })
            .collect()
    }
}

/// The sun / shadow comparison within strata.
#[derive(Debug, Clone, Copy)]
struct Matched {
    sun: f64,
    shadow: f64,
    shadow_pixels: u64,
}

/// Over the strata holding both sunlit and shadowed pixels: the sunlit MAE of each stratum
/// weighted by its shadowed pixels (what the sunlit error would be where the shadows lie) and the
/// shadowed MAE of the same strata; `None` when no stratum holds both.
fn matched_errors(
    sun_sums: &[f64; STRATA],
    sun_counts: &[u64; STRATA],
    shadow_sums: &[f64; STRATA],
    shadow_counts: &[u64; STRATA],
) -> Option<Matched> {
    let (mut sun, mut shadow, mut n) = (0.0, 0.0, 0u64);
    for s in 0..STRATA {
        if sun_counts[s] > 0 && shadow_counts[s] > 0 {
            sun += shadow_counts[s] as f64 * sun_sums[s] / sun_counts[s] as f64;
            shadow += shadow_sums[s];
            n += shadow_counts[s];
        }
    }
    (n > 0).then(|| Matched {
        sun: sun / n as f64,
        shadow: shadow / n as f64,
        shadow_pixels: n,
    })
}

/// Per pixel, the image distance (pixels) to the nearest obstacle pixel of `class` (a surface
/// with no terrain COT): the two-pass chamfer transform with steps 1 and sqrt 2, which is the
/// Euclidean distance to within +8.3 %; `f32::INFINITY` where the image has no obstacle.
pub fn obstacle_distance_px(class: &[u8], width: usize) -> Vec<f32> {
    let obstacle = |c: u8| Surface::from_index(c).is_some_and(|s| s.terrain_cot().is_none());
    let mut d: Vec<f32> = class
        .iter()
        .map(|&c| if obstacle(c) { 0.0 } else { f32::INFINITY })
        .collect();
    if width == 0 {
        return d;
    }
    let height = d.len() / width;
    let diagonal = std::f32::consts::SQRT_2;
    let forward = [
        (-1i64, 0i64, 1.0),
        (0, -1, 1.0),
        (-1, -1, diagonal),
        (1, -1, diagonal),
    ];
    let pass = |d: &mut Vec<f32>, order: &mut dyn Iterator<Item = (usize, usize)>, sign: i64| {
        for (x, y) in order {
            let mut best = d[y * width + x];
            for &(dx, dy, step) in &forward {
                let (nx, ny) = (x as i64 + sign * dx, y as i64 + sign * dy);
                if nx >= 0 && ny >= 0 && (nx as usize) < width && (ny as usize) < height {
                    best = best.min(d[ny as usize * width + nx as usize] + step);
                }
            }
            d[y * width + x] = best;
        }
    };
    pass(
        &mut d,
        &mut (0..height).flat_map(|y| (0..width).map(move |x| (x, y))),
        1,
    );
    pass(
        &mut d,
        &mut (0..height)
            .rev()
            .flat_map(|y| (0..width).rev().map(move |x| (x, y))),
        -1,
    );
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_averaged_per_class_over_pixels_with_gt() {
        let asphalt = Surface::Asphalt.index();
        let gravel = Surface::Gravel.index();
        let mut mae = TerrainMae::default();
        mae.add(TerrainImage {
            prediction: &[0.5, 0.7, 1.3, 9.0, 9.0],
            gt: &[0.55, 0.55, 1.0, 0.0, 1.0],
            class: &[asphalt, asphalt, gravel, gravel, NO_SURFACE],
            sunlight: None,
            depth: None,
            prediction_unshadowed: None,
            width: 5,
        });
        mae.add(TerrainImage {
            prediction: &[1.1],
            gt: &[1.0],
            class: &[gravel],
            sunlight: None,
            depth: None,
            prediction_unshadowed: None,
            width: 1,
        });
        let rows = mae.rows();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].surface, "asphalt");
        assert_eq!(rows[0].true_cot, Some(0.55));
        assert_eq!(rows[0].pixels, 2);
        assert!((rows[0].mae - 0.1).abs() < 1e-6, "{}", rows[0].mae);
        assert_eq!((rows[1].surface.as_str(), rows[1].pixels), ("gravel", 2));
        assert!((rows[1].mae - 0.2).abs() < 1e-6, "{}", rows[1].mae);
        assert_eq!((rows[0].mae_sun, rows[0].mae_shadow), (None, None));
    }

    #[test]
    fn sun_and_shadow_are_averaged_apart() {
        let dirt = Surface::Dirt.index();
        let (sun, shadow) = (Sunlight::Sun as u8, Sunlight::Shadow as u8);
        let mut mae = TerrainMae::default();
        mae.add(TerrainImage {
            prediction: &[0.85, 0.95, 0.45, 0.65],
            gt: &[0.85; 4],
            class: &[dirt; 4],
            sunlight: Some(&[sun, sun, shadow, shadow]),
            depth: None,
            prediction_unshadowed: None,
            width: 2,
        });
        let row = &mae.rows()[0];
        assert_eq!((row.pixels, row.shadow_pixels), (4, 2));
        assert!((row.mae_sun.unwrap() - 0.05).abs() < 1e-6);
        assert!((row.mae_shadow.unwrap() - 0.3).abs() < 1e-6);
        assert!((row.mae - 0.175).abs() < 1e-6);
        assert!((row.predicted_sun.unwrap() - 0.9).abs() < 1e-6);
        assert!((row.predicted_shadow.unwrap() - 0.55).abs() < 1e-6);
        assert_eq!(row.mae_shadow_unshadowed, None, "no twin, no twin figure");
    }

    #[test]
    fn the_unshadowed_twin_is_counted_on_the_shadowed_pixels_only() {
        let dirt = Surface::Dirt.index();
        let (sun, shadow) = (Sunlight::Sun as u8, Sunlight::Shadow as u8);
        let mut mae = TerrainMae::default();
        // The twin's sunlit predictions (9.0) would change every figure if they were counted.
        mae.add(TerrainImage {
            prediction: &[0.85, 0.95, 0.45, 0.65],
            gt: &[0.85; 4],
            class: &[dirt; 4],
            sunlight: Some(&[sun, sun, shadow, shadow]),
            depth: None,
            prediction_unshadowed: Some(&[9.0, 9.0, 0.80, 0.95]),
            width: 2,
        });
        let row = &mae.rows()[0];
        assert!((row.mae_shadow.unwrap() - 0.3).abs() < 1e-6);
        // |0.80 - 0.85| and |0.95 - 0.85|: 0.075; the shadow triples the error of its place.
        assert!((row.mae_shadow_unshadowed.unwrap() - 0.075).abs() < 1e-6);
        assert!((row.predicted_shadow_unshadowed.unwrap() - 0.875).abs() < 1e-6);
        assert!((row.mae_sun.unwrap() - 0.05).abs() < 1e-6);
        let mut merged = mae.clone();
        merged.merge(&mae);
        assert_eq!(
            merged.rows()[0].mae_shadow_unshadowed,
            row.mae_shadow_unshadowed
        );
        assert_eq!(merged.rows()[0].shadow_pixels, 4);
    }

    #[test]
    fn the_chamfer_distance_to_obstacles_is_within_8_percent_over_the_euclidean() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (w, h) = (23, 17);
        let (bark, grass) = (Surface::Bark.index(), Surface::ShortGrass.index());
        let class: Vec<u8> = (0..w * h)
            .map(|_| {
                if rng.random::<f32>() < 0.03 {
                    bark
                } else {
                    grass
                }
            })
            .collect();
        let d = obstacle_distance_px(&class, w);
        let obstacles: Vec<(f32, f32)> = (0..w * h)
            .filter(|&i| class[i] == bark)
            .map(|i| ((i % w) as f32, (i / w) as f32))
            .collect();
        assert!(obstacles.len() >= 5, "{} obstacle pixels", obstacles.len());
        for (i, &di) in d.iter().enumerate() {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let euclid = obstacles
                .iter()
                .map(|&(ox, oy)| (ox - x).hypot(oy - y))
                .fold(f32::INFINITY, f32::min);
            assert!(
                di >= euclid - 1e-4 && di <= 1.0824 * euclid + 1e-4,
                "pixel {i}: chamfer {di} against {euclid}"
            );
        }
        assert!(obstacle_distance_px(&[grass; 6], 3)
            .iter()
            .all(|d| d.is_infinite()));
    }

    #[test]
    fn the_matched_sun_error_is_weighted_by_where_the_shadows_lie() {
        // One row: a trunk, then asphalt at distances 1..=10 from it.
        let (bark, asphalt) = (Surface::Bark.index(), Surface::Asphalt.index());
        let (sun, shadow) = (Sunlight::Sun as u8, Sunlight::Shadow as u8);
        let mut class = vec![asphalt; 11];
        class[0] = bark;
        let gt = [
            2.0, 0.55, 0.55, 0.55, 0.55, 0.55, 0.55, 0.55, 0.55, 0.55, 0.55,
        ];
        // Errors: shadowed at distance 1 and 2 (0.3 each) and at 10 without depth (0.9); sunlit
        // pixels at 1 (0.2), at 3 (0.1), and 0 from 4 to 9.
        let error = [0.0, 0.3, 0.3, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.9];
        let light = [
            sun, shadow, shadow, sun, sun, sun, sun, sun, sun, sun, shadow,
        ];
        let mut depth = [5.0f32; 11];
        depth[10] = 0.0;
        let prediction: Vec<f32> = gt.iter().zip(&error).map(|(g, e)| g + e).collect();
        // The sunlit pixel at distance 1 sits in a second image (same strata).
        let mut mae = TerrainMae::default();
        mae.add(TerrainImage {
            prediction: &prediction,
            gt: &gt,
            class: &class,
            sunlight: Some(&light),
            depth: Some(&depth),
            prediction_unshadowed: None,
            width: 11,
        });
        mae.add(TerrainImage {
            prediction: &[2.0, 0.75],
            gt: &[2.0, 0.55],
            class: &[bark, asphalt],
            sunlight: Some(&[sun, sun]),
            depth: Some(&[5.0, 5.0]),
            prediction_unshadowed: None,
            width: 2,
        });
        let row = mae
            .rows()
            .into_iter()
            .find(|r| r.surface == "asphalt")
            .unwrap();
        let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-6;
        // Sunlit: 0.2 and 0.1 beside six zeros.
        assert!(close(row.mae_sun, 0.3 / 8.0), "{:?}", row.mae_sun);
        assert!(close(row.mae_shadow, 0.5), "{:?}", row.mae_shadow);
        // Distance 1 is bin [0, 2): sun 0.2; distance 2 is bin [2, 4) with the sunlit 0.1 at 3;
        // the depth-less shadow at 10 has no sunlit pixel in its stratum and is left out.
        assert!(
            close(row.mae_sun_matched, 0.15),
            "{:?}",
            row.mae_sun_matched
        );
        assert!(
            close(row.mae_shadow_matched, 0.3),
            "{:?}",
            row.mae_shadow_matched
        );
        assert_eq!((row.shadow_pixels, row.shadow_pixels_matched), (3, 2));
        let mut merged = TerrainMae::default();
        merged.merge(&mae);
        assert_eq!(merged.rows(), mae.rows());
    }
}
