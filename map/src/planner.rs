//! Energy-optimal planning on the BEV map (paper §III-G, Fig. 2): A* on the 8-connected grid with
//! edge cost = step length x mean COT of the two cells (energy / m g, in metres), admissible
//! heuristic = lowest COT on the map x octile distance; cells at or above `max_cot`, and unobserved
//! cells unless given a cost, are blocked. The shortest-distance path uses the same search with
//! unit COT.

use crate::cells::cell_of;
use crate::cot_map::CotMap;
use crate::plan_error::passable_hint;
pub use crate::plan_error::PlanError;
use radix_heap::RadixHeapMap;
use std::cmp::Reverse;

/// What a path minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// Σ step length x COT: the energy over m g.
    Energy,
    /// Σ step length; among equally short paths, the one of least energy.
    Distance,
}

/// Which cells are passable and at what COT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Cells with COT at or above this are blocked (default: the non-traversable COT).
    pub max_cot: f32,
    /// COT assumed for unobserved cells; `None` blocks them.
    pub unknown_cost: Option<f32>,
}

impl PlanOptions {
    /// The planner's COT of a map cell holding `cot` (NaN: unobserved): `f32::INFINITY` where
    /// blocked.
    pub fn cost_of(&self, cot: f32) -> f32 {
        let c = if cot.is_finite() {
            Some(cot)
        } else {
            self.unknown_cost
        };
        match c {
            Some(c) if c < self.max_cot && c > 0.0 => c,
            _ => f32::INFINITY,
        }
    }
}

/// A planned path.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// Grid cells (col, row) from start to goal.
    pub cells: Vec<(usize, usize)>,
    /// Length in metres.
    pub length_m: f64,
    /// Σ step length x mean COT of its two cells: the energy over m g, in metres.
    pub energy_m: f64,
    /// Σ COT over the path's cells (the paper's "aggregate COT" of Fig. 2).
    pub aggregate_cot: f64,
}

/// The passable cells of a map: COT per cell, infinite where blocked.
#[derive(Debug, Clone)]
pub struct CostGrid {
    /// Columns.
    pub cols: usize,
    /// Rows.
    pub rows: usize,
    /// Cell size, metres.
    pub resolution: f64,
    /// COT per cell, `f32::INFINITY` where blocked.
    pub cost: Vec<f32>,
}

impl CostGrid {
    /// The passable cells of `map` under `options`.
    pub fn of(map: &CotMap, options: &PlanOptions) -> Self {
        let cost = map.cot.iter().map(|&c| options.cost_of(c)).collect();
        CostGrid {
            cols: map.cols,
            rows: map.rows,
            resolution: map.resolution,
            cost,
        }
    }

    /// Energy, length and aggregate COT of a path of cells.
    pub fn measure(&self, cells: &[(usize, usize)]) -> (f64, f64, f64) {
        let at = |(c, r): (usize, usize)| self.cost[r * self.cols + c] as f64;
        let (mut length, mut energy) = (0.0, 0.0);
        for pair in cells.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let step = if a.0 != b.0 && a.1 != b.1 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * self.resolution;
            length += step;
            energy += step * (at(a) + at(b)) / 2.0;
        }
        let aggregate = cells.iter().map(|&c| at(c)).sum();
        (length, energy, aggregate)
    }
}

/// Weight of energy in the shortest-path search: 8-connected grids have many paths of one
/// length, and the shortest path reported is the least costly of them.
const TIE_BREAK: f64 = 1e-6;

/// The 8 neighbour offsets and their step lengths in cells.
pub(crate) const MOVES: [(i64, i64, f64); 8] = [
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 1, std::f64::consts::SQRT_2),
    (1, -1, std::f64::consts::SQRT_2),
    (-1, 1, std::f64::consts::SQRT_2),
    (-1, -1, std::f64::consts::SQRT_2),
];

/// Octile distance in cells: the shortest 8-connected path length on an empty grid.
pub(crate) fn octile(a: (usize, usize), b: (usize, usize)) -> f64 {
    let dx = a.0.abs_diff(b.0) as f64;
    let dy = a.1.abs_diff(b.1) as f64;
    dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
}

/// A* from `start` to `goal` (grid cells) minimising `objective`; `heuristic` false gives
/// plain Dijkstra (the reference the tests compare A* with).
pub fn search(
    grid: &CostGrid,
    start: (usize, usize),
    goal: (usize, usize),
    objective: Objective,
    heuristic: bool,
) -> Option<Path> {
    let n = grid.cols * grid.rows;
    let index = |(c, r): (usize, usize)| r * grid.cols + c;
    let unit = |k: usize| match objective {
        Objective::Energy => grid.cost[k] as f64,
        Objective::Distance => 1.0 + TIE_BREAK * grid.cost[k] as f64,
    };
    if !grid.cost[index(start)].is_finite() || !grid.cost[index(goal)].is_finite() {
        return None;
    }
    let lowest = grid
        .cost
        .iter()
        .copied()
        .filter(|c| c.is_finite())
        .fold(f32::INFINITY, f32::min) as f64;
    let floor = match objective {
        Objective::Energy => lowest,
        Objective::Distance => 1.0 + TIE_BREAK * lowest,
    };
    let h = |cell: (usize, usize)| {
        if heuristic {
            floor * octile(cell, goal) * grid.resolution
        } else {
            0.0
        }
    };
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let mut closed = vec![false; n];
    // A monotone queue: with a consistent heuristic no cell is pushed below the f last popped,
    // so a radix heap keyed by f's f32 bits (which order like the non-negative floats) serves
    // at a constant cost per entry, whatever its size; a key that rounding would put below the
    // last popped one is raised to it.
    let mut open: RadixHeapMap<Reverse<u32>, u32> = RadixHeapMap::new();
    let (s, t) = (index(start), index(goal));
    g[s] = 0.0;
    open.push(Reverse((h(start) as f32).to_bits()), s as u32);
    while let Some((Reverse(popped), k)) = open.pop() {
        let k = k as usize;
        if closed[k] {
            continue;
        }
        closed[k] = true;
        if k == t {
            break;
        }
        let (c, r) = ((k % grid.cols) as i64, (k / grid.cols) as i64);
        for (dc, dr, step) in MOVES {
            let (nc, nr) = (c + dc, r + dr);
            if nc < 0 || nr < 0 || nc >= grid.cols as i64 || nr >= grid.rows as i64 {
                continue;
            }
            let m = nr as usize * grid.cols + nc as usize;
            if closed[m] || !grid.cost[m].is_finite() {
                continue;
            }
            let next = g[k] + step * grid.resolution * (unit(k) + unit(m)) / 2.0;
            if next < g[m] {
                g[m] = next;
                parent[m] = k as u32;
                let f = ((next + h((nc as usize, nr as usize))) as f32).to_bits();
                open.push(Reverse(f.max(popped)), m as u32);
            }
        }
    }
    if !closed[t] {
        return None;
    }
    let mut cells = vec![goal];
    let mut k = t;
    while k != s {
        k = parent[k] as usize;
        cells.push((k % grid.cols, k / grid.cols));
    }
    cells.reverse();
    let (length_m, energy_m, aggregate_cot) = grid.measure(&cells);
    Some(Path {
        cells,
        length_m,
        energy_m,
        aggregate_cot,
    })
}

/// The grid cell of world point `p` on `map`, checked to be inside and passable.
pub(crate) fn locate(
    map: &CotMap,
    grid: &CostGrid,
    max_cot: f32,
    what: &'static str,
    p: (f64, f64),
) -> Result<(usize, usize), PlanError> {
    let cell = cell_of(p.0, p.1, map.resolution);
    let Some(k) = map.index(cell) else {
        let (x0, y0) = map.origin_m();
        return Err(PlanError::Outside {
            what,
            x: p.0,
            y: p.1,
            x0,
            x1: x0 + map.cols as f64 * map.resolution,
            y0,
            y1: y0 + map.rows as f64 * map.resolution,
        });
    };
    if !grid.cost[k].is_finite() {
        let c = map.cot[k];
        return Err(PlanError::Blocked {
            what,
            x: p.0,
            y: p.1,
            why: if c.is_finite() {
                format!("COT {c:.2}, not below --max-cot {max_cot}")
            } else {
                "unobserved".into()
            },
            hint: passable_hint(map, grid, p),
        });
    }
    Ok((k % map.cols, k / map.cols))
}

/// The energy-optimal and the shortest path from world point `start` to `goal` on `map`.
pub fn plan(
    map: &CotMap,
    start: (f64, f64),
    goal: (f64, f64),
    options: &PlanOptions,
) -> Result<(Path, Path), PlanError> {
    let (grid, s, t) = ends(map, start, goal, options)?;
    let (energy, shortest) = rayon::join(
        || search(&grid, s, t, Objective::Energy, true),
        || search(&grid, s, t, Objective::Distance, true),
    );
    Ok((
        energy.ok_or_else(|| unreachable(options))?,
        shortest.ok_or_else(|| unreachable(options))?,
    ))
}

/// The energy-optimal path alone (what the robot follows), as [`plan`] finds it.
pub fn energy_plan(
    map: &CotMap,
    start: (f64, f64),
    goal: (f64, f64),
    options: &PlanOptions,
) -> Result<Path, PlanError> {
    let (grid, s, t) = ends(map, start, goal, options)?;
    search(&grid, s, t, Objective::Energy, true).ok_or_else(|| unreachable(options))
}

/// A grid cell (col, row).
type GridCell = (usize, usize);

/// The cost grid of `map` and the grid cells of `start` and `goal`.
fn ends(
    map: &CotMap,
    start: (f64, f64),
    goal: (f64, f64),
    options: &PlanOptions,
) -> Result<(CostGrid, GridCell, GridCell), PlanError> {
    let grid = CostGrid::of(map, options);
    let s = locate(map, &grid, options.max_cot, "start", start)?;
    let t = locate(map, &grid, options.max_cot, "goal", goal)?;
    Ok((grid, s, t))
}

pub(crate) fn unreachable(options: &PlanOptions) -> PlanError {
    PlanError::Unreachable {
        max_cot: options.max_cot,
        unknown: match options.unknown_cost {
            Some(c) => format!(", unobserved cells at COT {c}"),
            None => ", unobserved cells blocked (give --unknown-cost to cross them)".into(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn grid(cols: usize, rows: usize, cost: Vec<f32>) -> CostGrid {
        CostGrid {
            cols,
            rows,
            resolution: 0.1,
            cost,
        }
    }

    #[test]
    fn a_star_costs_what_dijkstra_costs_on_random_maps() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut compared = 0;
        for _ in 0..300 {
            let (cols, rows) = (rng.random_range(2..40), rng.random_range(2..40));
            let blocked = rng.random_range(0.0..0.4);
            let cost: Vec<f32> = (0..cols * rows)
                .map(|_| {
                    if rng.random::<f64>() < blocked {
                        f32::INFINITY
                    } else {
                        rng.random_range(0.5..2.0)
                    }
                })
                .collect();
            let g = grid(cols, rows, cost);
            let pick =
                |rng: &mut ChaCha8Rng| (rng.random_range(0..cols), rng.random_range(0..rows));
            let (s, t) = (pick(&mut rng), pick(&mut rng));
            for objective in [Objective::Energy, Objective::Distance] {
                let a = search(&g, s, t, objective, true);
                let d = search(&g, s, t, objective, false);
                assert_eq!(a.is_some(), d.is_some());
                if let (Some(a), Some(d)) = (a, d) {
                    let (x, y) = match objective {
                        Objective::Energy => (a.energy_m, d.energy_m),
                        Objective::Distance => (a.length_m, d.length_m),
                    };
                    assert!(
                        (x - y).abs() <= 1e-9 * y.max(1.0),
                        "{objective:?}: A* {x}, Dijkstra {y}"
                    );
                    assert_eq!((a.cells[0], *a.cells.last().unwrap()), (s, t));
                    compared += 1;
                }
            }
        }
        assert!(compared > 300, "{compared} reachable pairs");
    }

    /// Fig. 2 in small: a grass patch (COT 1.6) between start and goal, an asphalt road (0.55)
    /// around it.
    fn detour_world() -> CotMap {
        let (cols, rows) = (60, 40);
        let mut cot = vec![1.6f32; cols * rows];
        for row in 0..rows {
            for col in 0..cols {
                let road = row < 4 || col < 4 || col >= cols - 4;
                if road {
                    cot[row * cols + col] = 0.55;
                }
            }
        }
        let distance = vec![1.0; cols * rows];
        CotMap::from_layers(0.1, (0, 0), cols, rows, cot, distance)
    }

    #[test]
    fn the_energy_optimal_path_takes_the_road_around_the_grass() {
        let map = detour_world();
        let options = PlanOptions {
            max_cot: 2.0,
            unknown_cost: None,
        };
        // From the top-left to the top-right corner region, across the grass as the crow flies.
        let (energy, shortest) = plan(&map, (0.15, 3.55), (5.85, 3.55), &options).unwrap();
        assert!(
            energy.energy_m < shortest.energy_m,
            "{} vs {}",
            energy.energy_m,
            shortest.energy_m
        );
        assert!(energy.length_m > shortest.length_m);
        // The energy path stays on the road: no grass cell.
        assert!(energy
            .cells
            .iter()
            .all(|&(c, r)| map.cot[r * map.cols + c] < 1.0));
        assert!(shortest
            .cells
            .iter()
            .any(|&(c, r)| map.cot[r * map.cols + c] > 1.0));
        // Its energy is its length times the road's COT.
        assert!((energy.energy_m - 0.55 * energy.length_m).abs() < 1e-4);
        assert!((shortest.length_m - 5.7).abs() < 1e-9);
    }

    #[test]
    fn blocked_and_unreachable_ends_are_reported() {
        let mut map = detour_world();
        for row in 0..map.rows {
            map.cot[row * map.cols + 30] = 2.0;
        }
        let mut options = PlanOptions {
            max_cot: 2.0,
            unknown_cost: None,
        };
        let unreachable = plan(&map, (0.15, 0.15), (5.85, 0.15), &options).unwrap_err();
        assert!(
            matches!(unreachable, PlanError::Unreachable { .. }),
            "{unreachable}"
        );
        let on_wall = plan(&map, (3.05, 0.15), (5.85, 0.15), &options).unwrap_err();
        assert!(
            on_wall.to_string().starts_with(
                "start (3.05, 0.15) is on a blocked cell (COT 2.00, not below --max-cot 2); passable cells span x 0.05..5.95, y 0.05.."
            ),
            "{on_wall}"
        );
        let outside = plan(&map, (0.15, 0.15), (9.0, 0.15), &options).unwrap_err();
        assert!(
            outside
                .to_string()
                .starts_with("goal (9.00, 0.15) is outside the map"),
            "{outside}"
        );
        // An unobserved wall with a cost for unknown cells can be crossed.
        for row in 0..map.rows {
            map.cot[row * map.cols + 30] = f32::NAN;
        }
        assert!(plan(&map, (0.15, 0.15), (5.85, 0.15), &options).is_err());
        options.unknown_cost = Some(1.0);
        assert!(plan(&map, (0.15, 0.15), (5.85, 0.15), &options).is_ok());
    }
}
