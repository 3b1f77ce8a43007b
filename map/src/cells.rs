//! The map lattice: square cells of `resolution` metres anchored at the world origin, so cell
//! (ix, iy) covers x in [ix·r, (ix+1)·r) and y in [iy·r, (iy+1)·r), and maps built from any
//! keyframes line up without resampling.

/// A cell index on the world-anchored lattice.
pub type Cell = (i64, i64);

/// The cell containing world point (x, y).
pub fn cell_of(x: f64, y: f64, resolution: f64) -> Cell {
    (
        (x / resolution).floor() as i64,
        (y / resolution).floor() as i64,
    )
}

/// The world coordinates of a cell's centre.
pub fn centre_of(cell: Cell, resolution: f64) -> (f64, f64) {
    (
        (cell.0 as f64 + 0.5) * resolution,
        (cell.1 as f64 + 0.5) * resolution,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_floor_towards_negative_infinity_and_centres_invert_them() {
        assert_eq!(cell_of(0.05, 0.0, 0.1), (0, 0));
        assert_eq!(cell_of(-0.05, 0.19, 0.1), (-1, 1));
        let (x, y) = centre_of((-1, 1), 0.1);
        assert!((x + 0.05).abs() < 1e-12 && (y - 0.15).abs() < 1e-12);
        assert_eq!(cell_of(x, y, 0.1), (-1, 1));
    }
}
