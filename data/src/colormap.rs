//! The COT colour scale of the paper's figures (0.5 to 2.0, Fig. 2 and Fig. 4), a viridis-like
//! ramp, for previews, reports and maps.

/// Colour stops from low to high COT.
const STOPS: [[f64; 3]; 6] = [
    [68.0, 1.0, 84.0],
    [59.0, 82.0, 139.0],
    [33.0, 145.0, 140.0],
    [94.0, 201.0, 98.0],
    [253.0, 231.0, 37.0],
    [200.0, 200.0, 200.0],
];

/// The colour of `cot` on the scale [`low`, `high`], clamped at both ends.
pub fn cot_color(cot: f64, low: f64, high: f64) -> [u8; 3] {
    let t = ((cot - low) / (high - low)).clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let f = t - i as f64;
    let mut c = [0u8; 3];
    for k in 0..3 {
        c[k] = (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_runs_from_purple_to_grey_and_clamps() {
        assert_eq!(cot_color(0.5, 0.5, 2.0), [68, 1, 84]);
        assert_eq!(cot_color(0.1, 0.5, 2.0), [68, 1, 84]);
        assert_eq!(cot_color(2.0, 0.5, 2.0), [200, 200, 200]);
        assert_eq!(cot_color(0.65, 0.5, 2.0), [64, 42, 112]);
    }
}
