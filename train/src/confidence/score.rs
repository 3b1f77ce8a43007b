//! The confidence of a mask (paper §III-D, after Frey et al.): with μ and σ the mean and standard
//! deviation of SE over the traversable-labelled masks, c(e) = exp(-(e - μ)² / (2σ²)) for e > μ and
//! 1 otherwise; an unlabelled mask with c ≤ the threshold is taken as non-traversable.

use crate::error::{Result, TrainError};
use serde::Serialize;

/// What SL-SAM says of a mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaskKind {
    /// At least `min_traversable_share` of its pixels carry a traversable COT.
    Traversable,
    /// Mostly unknown: the candidates of the extension.
    Unlabelled,
    /// Neither (mostly non-traversable already).
    Other,
}

/// Classifies a mask from the SL-SAM COT of its pixels: traversable when at least
/// `min_traversable_share` of them have 0 < COT < `non_traversable_cot`, unlabelled when more
/// than half are unknown.
pub fn mask_kind(cots: &[f32], non_traversable_cot: f32, min_traversable_share: f64) -> MaskKind {
    let n = cots.len().max(1) as f64;
    let traversable = cots
        .iter()
        .filter(|&&c| c > 0.0 && c < non_traversable_cot)
        .count() as f64;
    let unknown = cots.iter().filter(|&&c| c == 0.0).count() as f64;
    if traversable / n >= min_traversable_share {
        MaskKind::Traversable
    } else if unknown / n > 0.5 {
        MaskKind::Unlabelled
    } else {
        MaskKind::Other
    }
}

/// μ and σ of SE (or of ln SE) over the traversable masks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ErrorModel {
    /// Mean SE (of ln SE when `log`).
    pub mean: f64,
    /// Standard deviation of SE (of ln SE when `log`).
    pub std: f64,
    /// Whether the Gaussian is on ln SE (`error_model = "lognormal"`).
    pub log: bool,
}

impl ErrorModel {
    /// Fits μ and σ (population) to the traversable masks' errors (to their logarithms when
    /// `log`; errors of 0 are left out there); fails without two distinct values, where σ is
    /// undefined.
    pub fn fit(errors: &[f64], log: bool) -> Result<Self> {
        let logs: Vec<f64>;
        let traversable_errors = if log {
            logs = errors
                .iter()
                .filter(|&&e| e > 0.0)
                .map(|e| e.ln())
                .collect();
            &logs[..]
        } else {
            errors
        };
        let n = traversable_errors.len();
        if n == 0 {
            return Err(TrainError::Undefined("no traversable mask: σ of the traversable masks' errors is undefined (are there SL-SAM path labels and masks covering them?)".to_string()));
        }
        let mean = traversable_errors.iter().sum::<f64>() / n as f64;
        let var = traversable_errors
            .iter()
            .map(|e| (e - mean).powi(2))
            .sum::<f64>()
            / n as f64;
        if var.sqrt() <= 0.0 || !var.is_finite() {
            return Err(TrainError::Undefined(format!(
                "the {n} traversable masks' errors have no spread: σ is undefined"
            )));
        }
        Ok(ErrorModel {
            mean,
            std: var.sqrt(),
            log,
        })
    }

    /// c(e): 1 up to μ, then a Gaussian falling with σ (in ln e when `log`).
    pub fn confidence(&self, error: f64) -> f64 {
        let error = if self.log { error.ln() } else { error };
        if error.is_nan() || error <= self.mean {
            1.0
        } else {
            (-(error - self.mean).powi(2) / (2.0 * self.std * self.std)).exp()
        }
    }

    /// The error at which c falls to `threshold` (the decision boundary), in SE.
    pub fn boundary(&self, threshold: f64) -> f64 {
        let at = self.mean + self.std * (-2.0 * threshold.ln()).sqrt();
        if self.log {
            at.exp()
        } else {
            at
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_and_boundary_match_hand_computed_values() {
        // Errors 1, 3: μ = 2, σ = 1.
        let model = ErrorModel::fit(&[1.0, 3.0], false).unwrap();
        assert_eq!((model.mean, model.std), (2.0, 1.0));
        assert_eq!(model.confidence(0.5), 1.0);
        assert_eq!(model.confidence(2.0), 1.0);
        assert!((model.confidence(3.0) - (-0.5f64).exp()).abs() < 1e-12);
        assert!((model.confidence(4.0) - (-2.0f64).exp()).abs() < 1e-12);
        // c = 0.1 at e = μ + σ sqrt(2 ln 10) = 2 + 2.1460 = 4.1460.
        let b = model.boundary(0.1);
        assert!((b - 4.145966).abs() < 1e-5, "{b}");
        assert!((model.confidence(b) - 0.1).abs() < 1e-12);
        assert!(model.confidence(b + 0.01) < 0.1 && model.confidence(b - 0.01) > 0.1);
    }

    #[test]
    fn the_lognormal_model_is_the_same_gaussian_on_ln_se() {
        // ln e = 0, 2 (e = 1, e²): μ = 1, σ = 1 in log space.
        let e2 = 2f64.exp();
        let model = ErrorModel::fit(&[1.0, e2, 0.0], true).unwrap();
        assert!((model.mean - 1.0).abs() < 1e-12 && (model.std - 1.0).abs() < 1e-12);
        assert_eq!(model.confidence(1.0), 1.0);
        assert_eq!(model.confidence(0.0), 1.0);
        assert!((model.confidence(e2) - (-0.5f64).exp()).abs() < 1e-12);
        // c = 0.1 at ln e = 1 + sqrt(2 ln 10).
        let b = model.boundary(0.1);
        assert!(
            (b.ln() - (1.0 + (2.0 * 10f64.ln()).sqrt())).abs() < 1e-12,
            "{b}"
        );
        assert!((model.confidence(b) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn no_or_constant_traversable_errors_are_refused() {
        let none = ErrorModel::fit(&[], false).unwrap_err().to_string();
        assert!(none.contains("no traversable mask"), "{none}");
        let flat = ErrorModel::fit(&[2.0, 2.0], false).unwrap_err().to_string();
        assert!(flat.contains("no spread"), "{flat}");
    }

    #[test]
    fn masks_are_classified_by_their_label_shares() {
        let nt = 2.0;
        // 1 of 100 pixels traversable: exactly the 1 % share.
        let mut cots = vec![0.0; 100];
        cots[0] = 0.8;
        assert_eq!(mask_kind(&cots, nt, 0.01), MaskKind::Traversable);
        assert_eq!(mask_kind(&vec![0.0; 100], nt, 0.01), MaskKind::Unlabelled);
        let mut walls = vec![2.0; 100];
        walls[..40].fill(0.0);
        assert_eq!(mask_kind(&walls, nt, 0.01), MaskKind::Other);
    }
}
