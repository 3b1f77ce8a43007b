//! The global BEV map of paper §III-G: a 2 x M x N grid of (COT, camera distance of the
//! observation it came from), merged keyframe by keyframe with the heuristic that a cell takes a
//! new observation only when it is closer to the camera than the one it holds. The grid grows in
//! whole blocks as the robot drives, so no extent has to be known in advance.

use crate::cells::{centre_of, Cell};
use crate::local_bev::LocalBev;

/// The "camera distance" of a cell known only because the robot drove over it: finite (the cell
/// counts as observed) and farther than any camera observation, which replaces it.
pub const DRIVEN: f32 = f32::MAX;

/// Cells added on a side when the map grows (amortises re-allocation).
const GROWTH: i64 = 128;

/// The merged map.
#[derive(Debug, Clone)]
pub struct CotMap {
    /// Cell size in metres.
    pub resolution: f64,
    /// Lattice cell of column 0, row 0.
    pub origin: Cell,
    /// Columns (x).
    pub cols: usize,
    /// Rows (y).
    pub rows: usize,
    /// COT per cell, row-major (row = y); NaN where unobserved.
    pub cot: Vec<f32>,
    /// Camera distance of each cell's observation; infinite where unobserved.
    pub distance: Vec<f32>,
}

impl CotMap {
    /// An empty map of `resolution` metres per cell.
    pub fn new(resolution: f64) -> Self {
        CotMap {
            resolution,
            origin: (0, 0),
            cols: 0,
            rows: 0,
            cot: Vec::new(),
            distance: Vec::new(),
        }
    }

    /// A map from its two layers (as read back from `cot.npy`).
    pub fn from_layers(
        resolution: f64,
        origin: Cell,
        cols: usize,
        rows: usize,
        cot: Vec<f32>,
        distance: Vec<f32>,
    ) -> Self {
        CotMap {
            resolution,
            origin,
            cols,
            rows,
            cot,
            distance,
        }
    }

    /// Index of a lattice cell, if inside the grid.
    pub fn index(&self, cell: Cell) -> Option<usize> {
        let (col, row) = (cell.0 - self.origin.0, cell.1 - self.origin.1);
        (col >= 0 && row >= 0 && (col as usize) < self.cols && (row as usize) < self.rows)
            .then(|| row as usize * self.cols + col as usize)
    }

    /// The lattice cell at grid (col, row).
    pub fn cell_at(&self, col: usize, row: usize) -> Cell {
        (self.origin.0 + col as i64, self.origin.1 + row as i64)
    }

    /// World coordinates of the grid's lower-left corner.
    pub fn origin_m(&self) -> (f64, f64) {
        let (x, y) = centre_of(self.origin, self.resolution);
        (x - self.resolution / 2.0, y - self.resolution / 2.0)
    }

    /// Grows the grid (in blocks of [`GROWTH`] cells) to contain cells `low..=high`.
    fn cover(&mut self, low: Cell, high: Cell) {
        if self.cols > 0 && self.index(low).is_some() && self.index(high).is_some() {
            return;
        }
        let (old_low, old_high) = if self.cols == 0 {
            (low, high)
        } else {
            let far = self.cell_at(self.cols - 1, self.rows - 1);
            (self.origin, far)
        };
        let new_low = (
            if low.0 < old_low.0 || self.cols == 0 {
                low.0 - GROWTH
            } else {
                old_low.0
            },
            if low.1 < old_low.1 || self.cols == 0 {
                low.1 - GROWTH
            } else {
                old_low.1
            },
        );
        let new_high = (
            if high.0 > old_high.0 || self.cols == 0 {
                high.0 + GROWTH
            } else {
                old_high.0
            },
            if high.1 > old_high.1 || self.cols == 0 {
                high.1 + GROWTH
            } else {
                old_high.1
            },
        );
        let cols = (new_high.0 - new_low.0 + 1) as usize;
        let rows = (new_high.1 - new_low.1 + 1) as usize;
        let mut cot = vec![f32::NAN; cols * rows];
        let mut distance = vec![f32::INFINITY; cols * rows];
        for row in 0..self.rows {
            let dst_row = (self.origin.1 + row as i64 - new_low.1) as usize;
            let dst_col = (self.origin.0 - new_low.0) as usize;
            let dst = dst_row * cols + dst_col;
            let src = row * self.cols;
            cot[dst..dst + self.cols].copy_from_slice(&self.cot[src..src + self.cols]);
            distance[dst..dst + self.cols].copy_from_slice(&self.distance[src..src + self.cols]);
        }
        *self = CotMap {
            resolution: self.resolution,
            origin: new_low,
            cols,
            rows,
            cot,
            distance,
        };
    }

    /// Merges one keyframe's local BEV: a cell takes the local observation only when it is
    /// closer to its camera than the one it holds. Returns the number of cells that took one.
    pub fn merge(&mut self, local: &LocalBev) -> usize {
        self.merge_listing(local, &mut Vec::new())
    }

    /// [`CotMap::merge`], also appending the lattice cells that took an observation to
    /// `changed`.
    pub fn merge_listing(&mut self, local: &LocalBev, changed_cells: &mut Vec<Cell>) -> usize {
        let mut observed = local.observations().peekable();
        if observed.peek().is_none() {
            return 0;
        }
        let high = (
            local.origin.0 + local.cols as i64 - 1,
            local.origin.1 + local.rows as i64 - 1,
        );
        self.cover(local.origin, high);
        let mut changed = 0;
        for (cell, cot, distance) in observed {
            let k = self.index(cell).expect("covered");
            if distance < self.distance[k] {
                self.distance[k] = distance;
                self.cot[k] = cot;
                changed += 1;
                changed_cells.push(cell);
            }
        }
        changed
    }

    /// Marks the cells the robot's body covered as observed where no camera saw them: `driven`
    /// gives each pose's base position (world x, y) and the COT measured there (the path COT of
    /// the power log), `half_width_m` half the robot's width. The robot stood on them, so the
    /// start of a drive is on a known cell; a camera observation always wins over this one.
    /// Returns the number of cells marked.
    pub fn mark_driven(&mut self, driven: &[([f64; 2], f64)], half_width_m: f64) -> usize {
        self.mark_driven_listing(driven, half_width_m, &mut Vec::new())
    }

    /// [`CotMap::mark_driven`], also appending the lattice cells it marked to `changed_cells`.
    pub fn mark_driven_listing(
        &mut self,
        driven: &[([f64; 2], f64)],
        half_width_m: f64,
        changed_cells: &mut Vec<Cell>,
    ) -> usize {
        let mut marked = 0;
        let reach = (half_width_m / self.resolution).ceil() as i64;
        for &([x, y], cot) in driven {
            let centre = crate::cells::cell_of(x, y, self.resolution);
            let low = (centre.0 - reach, centre.1 - reach);
            let high = (centre.0 + reach, centre.1 + reach);
            self.cover(low, high);
            for row in low.1..=high.1 {
                for col in low.0..=high.0 {
                    let (cx, cy) = centre_of((col, row), self.resolution);
                    if (cx - x).hypot(cy - y) > half_width_m {
                        continue;
                    }
                    let k = self.index((col, row)).expect("covered");
                    if !self.distance[k].is_finite() {
                        self.distance[k] = DRIVEN;
                        self.cot[k] = cot as f32;
                        marked += 1;
                        changed_cells.push((col, row));
                    }
                }
            }
        }
        marked
    }

    /// Cells observed.
    pub fn observed(&self) -> usize {
        self.distance.iter().filter(|d| d.is_finite()).count()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn driven_cells_are_known_unless_a_camera_saw_them() {
        let mut map = CotMap::new(0.1);
        map.merge(&local((0, 0), &[((0, 0), 1.5, 2.0)]));
        map.mark_driven(&[([0.05, 0.05], 0.7), ([0.45, 0.05], 0.9)], 0.11);
        let at = |c: Cell| map.cot[map.index(c).unwrap()];
        assert_eq!(at((0, 0)), 1.5, "the camera's observation stays");
        assert_eq!(at((1, 0)), 0.7);
        assert_eq!(at((4, 0)), 0.9);
        assert_eq!(at((4, 1)), 0.9);
        assert!(at((2, 1)).is_nan(), "beyond the robot's half width");
        assert_eq!(map.observed(), 1 + 4 + 5);
    }

    use super::*;

    fn local(origin: Cell, cells: &[(Cell, f32, f32)]) -> LocalBev {
        let (cols, rows) = (4, 3);
        let mut bev = LocalBev {
            origin,
            cols,
            rows,
            cot: vec![0.0; cols * rows],
            distance: vec![f32::INFINITY; cols * rows],
        };
        for &(cell, cot, distance) in cells {
            let k = (cell.1 - origin.1) as usize * cols + (cell.0 - origin.0) as usize;
            bev.cot[k] = cot;
            bev.distance[k] = distance;
        }
        bev
    }

    #[test]
    fn a_cell_keeps_the_closest_observation_whatever_the_order() {
        let near = local((0, 0), &[((1, 1), 0.6, 2.0), ((2, 1), 1.2, 5.0)]);
        let far = local((1, 0), &[((1, 1), 1.6, 7.0), ((2, 1), 0.9, 3.0)]);
        for order in [[&near, &far], [&far, &near]] {
            let mut map = CotMap::new(0.1);
            for bev in order {
                map.merge(bev);
            }
            let at = |cell| map.cot[map.index(cell).unwrap()];
            assert_eq!((at((1, 1)), at((2, 1))), (0.6, 0.9));
            assert_eq!(map.observed(), 2);
        }
    }

    #[test]
    fn the_map_grows_to_far_keyframes_and_keeps_what_it_had() {
        let mut map = CotMap::new(0.5);
        map.merge(&local((0, 0), &[((0, 0), 0.55, 1.0)]));
        let first = (map.cols, map.rows);
        map.merge(&local((-1000, 700), &[((-999, 701), 1.0, 1.0)]));
        assert!(map.cols > first.0 && map.rows > first.1);
        assert_eq!(map.cot[map.index((0, 0)).unwrap()], 0.55);
        assert_eq!(map.cot[map.index((-999, 701)).unwrap()], 1.0);
        assert_eq!(map.observed(), 2);
        let (x, y) = map.origin_m();
        assert_eq!(
            (x, y),
            (map.origin.0 as f64 * 0.5, map.origin.1 as f64 * 0.5)
        );
    }
}
