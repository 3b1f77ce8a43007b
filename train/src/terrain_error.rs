//! Error per terrain: the mean absolute error of the predicted COT against `gt/` for each
//! surface class of the synthetic world's `gt/class/` images, so a run says which terrains it
//! gets wrong (paper §IV-C compares predictions with the terrain's measured COT).

use cotnav_data::synth::surface::{Surface, NO_SURFACE};
use serde::Serialize;

/// Mean absolute error of one surface class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TerrainRow {
    /// The surface's name (`asphalt`, ..., `wall`).
    pub surface: String,
    /// Its true COT in the synthetic world (obstacles carry the non-traversable value in gt).
    pub true_cot: Option<f64>,
    /// Mean |prediction - gt| over its pixels.
    pub mae: f64,
    /// Pixels counted.
    pub pixels: u64,
}

/// A running per-class sum of absolute errors over pixels with gt != 0.
#[derive(Debug, Clone)]
pub struct TerrainMae {
    sums: Vec<f64>,
    counts: Vec<u64>,
}

impl Default for TerrainMae {
    fn default() -> Self {
        TerrainMae {
            sums: vec![0.0; 256],
            counts: vec![0; 256],
        }
    }
}

impl TerrainMae {
    /// Adds one image: prediction, gt COT and class index per pixel, all the same length.
    pub fn add(&mut self, prediction: &[f32], gt: &[f32], class: &[u8]) {
        for ((&p, &g), &c) in prediction.iter().zip(gt).zip(class) {
            if g != 0.0 && c != NO_SURFACE {
                self.sums[c as usize] += (p - g).abs() as f64;
                self.counts[c as usize] += 1;
            }
        }
    }

    /// One row per class seen, in class order.
    pub fn rows(&self) -> Vec<TerrainRow> {
        (0..=255u8)
            .filter(|&c| self.counts[c as usize] > 0)
            .map(|c| {
                let surface = Surface::from_index(c);
                TerrainRow {
                    surface: surface.map_or_else(|| format!("class {c}"), |s| s.name().into()),
                    true_cot: surface.and_then(Surface::terrain_cot),
                    mae: self.sums[c as usize] / self.counts[c as usize] as f64,
                    pixels: self.counts[c as usize],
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
        );
        mae.add(&[1.1], &[1.0], &[gravel]);
        let rows = mae.rows();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].surface, "asphalt");
        assert_eq!(rows[0].true_cot, Some(0.55));
        assert_eq!(rows[0].pixels, 2);
        assert!((rows[0].mae - 0.1).abs() < 1e-6, "{}", rows[0].mae);
        assert_eq!((rows[1].surface.as_str(), rows[1].pixels), ("gravel", 2));
        assert!((rows[1].mae - 0.2).abs() < 1e-6, "{}", rows[1].mae);
    }
}
