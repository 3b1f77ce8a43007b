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
}

/// Running sums of absolute errors over pixels with gt != 0, per surface class and per
/// sunlight ([`Sunlight::Sky`] collects pixels whose sunlight is not known).
#[derive(Debug, Clone)]
pub struct TerrainMae {
    sums: Vec<[f64; 3]>,
    predicted: Vec<[f64; 3]>,
    counts: Vec<[u64; 3]>,
}

impl Default for TerrainMae {
    fn default() -> Self {
        TerrainMae {
            sums: vec![[0.0; 3]; 256],
            predicted: vec![[0.0; 3]; 256],
            counts: vec![[0; 3]; 256],
        }
    }
}

impl TerrainMae {
    /// Adds one image: prediction, gt COT and class index per pixel, and the `gt/shadow/` values
    /// where known, all the same length.
    pub fn add(&mut self, prediction: &[f32], gt: &[f32], class: &[u8], sunlight: Option<&[u8]>) {
        for (i, ((&p, &g), &c)) in prediction.iter().zip(gt).zip(class).enumerate() {
            if g != 0.0 && c != NO_SURFACE {
                let light = sunlight
                    .and_then(|s| Sunlight::from_index(s[i]))
                    .unwrap_or(Sunlight::Sky) as usize;
                self.sums[c as usize][light] += (p - g).abs() as f64;
                self.predicted[c as usize][light] += p as f64;
                self.counts[c as usize][light] += 1;
            }
        }
    }

    /// Adds the sums of another running MAE.
    pub fn merge(&mut self, other: &TerrainMae) {
        for (a, b) in self
            .sums
            .iter_mut()
            .zip(&other.sums)
            .chain(self.predicted.iter_mut().zip(&other.predicted))
        {
            for k in 0..3 {
                a[k] += b[k];
            }
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            for k in 0..3 {
                a[k] += b[k];
            }
        }
    }

    /// One row per class seen, in class order.
    pub fn rows(&self) -> Vec<TerrainRow> {
        let mean = |sum: f64, count: u64| (count > 0).then(|| sum / count as f64);
        (0..=255u8)
            .filter(|&c| self.counts[c as usize].iter().sum::<u64>() > 0)
            .map(|c| {
                let (sums, counts) = (self.sums[c as usize], self.counts[c as usize]);
                let predicted = self.predicted[c as usize];
                let surface = Surface::from_index(c);
                let pixels = counts.iter().sum();
                let (sun, shadow) = (Sunlight::Sun as usize, Sunlight::Shadow as usize);
                TerrainRow {
                    surface: surface.map_or_else(|| format!("class {c}"), |s| s.name().into()),
                    true_cot: surface.and_then(Surface::terrain_cot),
                    mae: sums.iter().sum::<f64>() / pixels as f64,
                    pixels,
                    mae_sun: mean(sums[sun], counts[sun]),
                    mae_shadow: mean(sums[shadow], counts[shadow]),
                    shadow_pixels: counts[shadow],
                    predicted_sun: mean(predicted[sun], counts[sun]),
                    predicted_shadow: mean(predicted[shadow], counts[shadow]),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_averaged_per_class_over_pixels_with_gt() {
        let asphalt = Surface::Asphalt.index();
        let gravel = Surface::Gravel.index();
        let mut mae = TerrainMae::default();
        mae.add(
            &[0.5, 0.7, 1.3, 9.0, 9.0],
            &[0.55, 0.55, 1.0, 0.0, 1.0],
            &[asphalt, asphalt, gravel, gravel, NO_SURFACE],
            None,
        );
        mae.add(&[1.1], &[1.0], &[gravel], None);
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
        mae.add(
            &[0.85, 0.95, 0.45, 0.65],
            &[0.85; 4],
            &[dirt; 4],
            Some(&[sun, sun, shadow, shadow]),
        );
        let row = &mae.rows()[0];
        assert_eq!((row.pixels, row.shadow_pixels), (4, 2));
        assert!((row.mae_sun.unwrap() - 0.05).abs() < 1e-6);
        assert!((row.mae_shadow.unwrap() - 0.3).abs() < 1e-6);
        assert!((row.mae - 0.175).abs() < 1e-6);
        assert!((row.predicted_sun.unwrap() - 0.9).abs() < 1e-6);
        assert!((row.predicted_shadow.unwrap() - 0.55).abs() < 1e-6);
    }
}
