//! Replanning while the robot drives (paper Fig. 1: every frame's map gets a new plan from the
//! robot's position): D* Lite (Koenig and Likhachev, AAAI 2002) on the planner's 8-connected
//! grid. The search runs from the goal back to the robot, so what a frame changes (cells near
//! the robot) and the robot's own move repair the last search instead of repeating it; far
//! from the changes nothing is searched again. Edge costs and the heuristic are
//! [`search`](crate::planner::search)'s, so the energy found equals
//! [`energy_plan`](crate::planner::energy_plan)'s on the same map (among paths of equal energy
//! either may be taken).
//!
//! The heuristic's COT floor is the lowest passable COT when the search was made; a later cell
//! below it would make the heuristic overestimate, so the search is then made afresh, as it is
//! when the goal first becomes reachable.

use crate::cells::Cell;
use crate::cot_map::CotMap;
use crate::planner::{locate, octile, unreachable, CostGrid, Path, PlanError, PlanOptions, MOVES};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// A D* Lite priority, (k1, k2) as the bits of their non-negative floats (which order like the
/// floats, infinity last).
type Key = (u64, u64);

/// The priority of a vertex that is not in the queue.
const NOT_QUEUED: Key = (u64::MAX, u64::MAX);

/// What the last [`Replanner::plan`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReplanWork {
    /// Whether the search was made from scratch (the first plan, a new heuristic floor or a
    /// goal that became reachable) rather than repaired.
    pub fresh: bool,
    /// Vertices taken from the queue.
    pub expanded: usize,
    /// Cells whose cost changed since the previous plan.
    pub changed_cells: usize,
}

/// An energy-optimal planner to one goal that follows a growing [`CotMap`].
#[derive(Debug, Clone)]
pub struct Replanner {
    goal_m: (f64, f64),
    options: PlanOptions,
    /// Lattice cell of the grid's column 0, row 0 (the map's, as last seen).
    origin: Cell,
    /// The planner's costs, kept equal to the map's through [`Replanner::observe`].
    grid: CostGrid,
    /// Energy over m g from each cell to the goal, as last expanded.
    g: Vec<f64>,
    /// The one-step lookahead of `g`.
    rhs: Vec<f64>,
    /// Each vertex's priority in `open`, [`NOT_QUEUED`] if absent (older heap entries are stale).
    queued: Vec<Key>,
    open: BinaryHeap<Reverse<(Key, u32)>>,
    /// D* Lite's key modifier: the heuristic distance the robot has moved since the search began.
    km: f64,
    /// The robot's cell at the last plan.
    last_start: usize,
    /// The goal's grid index, while a search exists.
    goal: Option<usize>,
    /// The heuristic's COT (the lowest passable one when the search was made).
    floor: f64,
    /// A cell fell below `floor`: the next plan starts afresh.
    stale: bool,
    changed: usize,
}

impl Replanner {
    /// A planner to world point `goal_m` (x, y) crossing cells as `options` allow.
    pub fn new(goal_m: (f64, f64), options: PlanOptions) -> Self {
        Replanner {
            goal_m,
            options,
            origin: (0, 0),
            grid: CostGrid {
                cols: 0,
                rows: 0,
                resolution: 0.0,
                cost: Vec::new(),
            },
            g: Vec::new(),
            rhs: Vec::new(),
            queued: Vec::new(),
            open: BinaryHeap::new(),
            km: 0.0,
            last_start: 0,
            goal: None,
            floor: 0.0,
            stale: false,
            changed: 0,
        }
    }

    /// Takes in `cells` (lattice cells; those outside the map are skipped) of `map` after they
    /// may have changed, and the map's growth since the last call. Every changed cell must be
    /// observed before the next [`Replanner::plan`].
    pub fn observe_cells(&mut self, map: &CotMap, cells: &[Cell]) {
        self.follow(map);
        for &cell in cells {
            if let Some(k) = map.index(cell) {
                self.refresh(k, map.cot[k]);
            }
        }
    }

    /// The energy-optimal path from world point `start_m` to the goal on `map` (whose changes
    /// since the last plan were all observed), as [`energy_plan`](crate::planner::energy_plan)
    /// finds it, and what the search did.
    pub fn plan(
        &mut self,
        map: &CotMap,
        start_m: (f64, f64),
    ) -> Result<(Path, ReplanWork), PlanError> {
        self.follow(map);
        let mut work = ReplanWork {
            changed_cells: std::mem::take(&mut self.changed),
            ..ReplanWork::default()
        };
        let max_cot = self.options.max_cot;
        let (sc, sr) = locate(map, &self.grid, max_cot, "start", start_m)?;
        let (tc, tr) = locate(map, &self.grid, max_cot, "goal", self.goal_m)?;
        let (s, t) = (sr * self.grid.cols + sc, tr * self.grid.cols + tc);
        if self.goal != Some(t) || self.stale {
            self.restart(s, t);
            work.fresh = true;
        } else if s != self.last_start {
            self.km += self.h(self.last_start, s);
            self.last_start = s;
        }
        work.expanded = self.repair(s);
        if !self.g[s].is_finite() {
            return Err(unreachable(&self.options));
        }
        let cells = self
            .descend(s, t)
            .ok_or_else(|| unreachable(&self.options))?;
        let (length_m, energy_m, aggregate_cot) = self.grid.measure(&cells);
        Ok((
            Path {
                cells,
                length_m,
                energy_m,
                aggregate_cot,
            },
            work,
        ))
    }

    /// Mirrors the map's grid: on growth the state moves to the new indices, and the new cells
    /// take the map's costs.
    fn follow(&mut self, map: &CotMap) {
        if (map.origin, map.cols, map.rows) == (self.origin, self.grid.cols, self.grid.rows) {
            return;
        }
        let n = map.cols * map.rows;
        if self.grid.cols == 0 {
            *self = Replanner {
                origin: map.origin,
                grid: CostGrid {
                    cols: map.cols,
                    rows: map.rows,
                    resolution: map.resolution,
                    cost: vec![f32::INFINITY; n],
                },
                g: vec![f64::INFINITY; n],
                rhs: vec![f64::INFINITY; n],
                queued: vec![NOT_QUEUED; n],
                ..Replanner::new(self.goal_m, self.options)
            };
            for (k, &cot) in map.cot.iter().enumerate() {
                self.refresh(k, cot);
            }
            return;
        }
        let mut cost = vec![f32::INFINITY; n];
        let mut g = vec![f64::INFINITY; n];
        let mut rhs = vec![f64::INFINITY; n];
        let mut queued = vec![NOT_QUEUED; n];
        let shift = (
            (self.origin.0 - map.origin.0) as usize,
            (self.origin.1 - map.origin.1) as usize,
        );
        let moved =
            |k: usize| (k / self.grid.cols + shift.1) * map.cols + k % self.grid.cols + shift.0;
        for row in 0..self.grid.rows {
            let src = row * self.grid.cols;
            let dst = moved(src);
            let width = self.grid.cols;
            cost[dst..dst + width].copy_from_slice(&self.grid.cost[src..src + width]);
            g[dst..dst + width].copy_from_slice(&self.g[src..src + width]);
            rhs[dst..dst + width].copy_from_slice(&self.rhs[src..src + width]);
            queued[dst..dst + width].copy_from_slice(&self.queued[src..src + width]);
        }
        let open = self
            .open
            .drain()
            .filter(|Reverse((key, k))| self.queued[*k as usize] == *key)
            .map(|Reverse((key, k))| Reverse((key, moved(k as usize) as u32)))
            .collect();
        let was_inside = |col: usize, row: usize| {
            col >= shift.0
                && row >= shift.1
                && col < shift.0 + self.grid.cols
                && row < shift.1 + self.grid.rows
        };
        let new_cells: Vec<usize> = (0..n)
            .filter(|&k| !was_inside(k % map.cols, k / map.cols))
            .collect();
        self.goal = self.goal.map(moved);
        self.last_start = moved(self.last_start);
        self.origin = map.origin;
        self.grid = CostGrid {
            cols: map.cols,
            rows: map.rows,
            resolution: map.resolution,
            cost,
        };
        (self.g, self.rhs, self.queued, self.open) = (g, rhs, queued, open);
        for k in new_cells {
            self.refresh(k, map.cot[k]);
        }
    }

    /// Gives cell `k` the planner's cost of map COT `cot`, and repairs the search's vertices
    /// around it if it changed.
    fn refresh(&mut self, k: usize, cot: f32) {
        let cost = self.options.cost_of(cot);
        if cost.to_bits() == self.grid.cost[k].to_bits() {
            return;
        }
        self.grid.cost[k] = cost;
        self.changed += 1;
        if self.goal.is_none() || self.stale {
            return;
        }
        if (cost as f64) < self.floor {
            self.stale = true;
            return;
        }
        self.update(k);
        self.for_neighbours(k, |planner, m| planner.update(m));
    }

    /// A new search from goal `t`, the robot at `s`.
    fn restart(&mut self, s: usize, t: usize) {
        self.g.fill(f64::INFINITY);
        self.rhs.fill(f64::INFINITY);
        self.queued.fill(NOT_QUEUED);
        self.open.clear();
        self.km = 0.0;
        self.last_start = s;
        self.goal = Some(t);
        self.stale = false;
        self.floor = self
            .grid
            .cost
            .iter()
            .copied()
            .filter(|c| c.is_finite())
            .fold(f32::INFINITY, f32::min) as f64;
        self.rhs[t] = 0.0;
        self.enqueue(t);
    }

    /// The heuristic energy between cells `a` and `b`: the floor COT x octile distance.
    fn h(&self, a: usize, b: usize) -> f64 {
        let cols = self.grid.cols;
        self.floor * octile((a % cols, a / cols), (b % cols, b / cols)) * self.grid.resolution
    }

    fn key(&self, k: usize) -> Key {
        let best = self.g[k].min(self.rhs[k]);
        (
            (best + self.h(self.last_start, k) + self.km).to_bits(),
            best.to_bits(),
        )
    }

    fn enqueue(&mut self, k: usize) {
        let key = self.key(k);
        if self.queued[k] != key {
            self.queued[k] = key;
            self.open.push(Reverse((key, k as u32)));
        }
    }

    /// Calls `f` with each in-grid neighbour of cell `k`.
    fn for_neighbours(&mut self, k: usize, mut f: impl FnMut(&mut Self, usize)) {
        let (cols, rows) = (self.grid.cols as i64, self.grid.rows as i64);
        let (c, r) = ((k as i64) % cols, (k as i64) / cols);
        for (dc, dr, _) in MOVES {
            let (nc, nr) = (c + dc, r + dr);
            if nc >= 0 && nr >= 0 && nc < cols && nr < rows {
                f(self, (nr * cols + nc) as usize);
            }
        }
    }

    /// The cheapest step from cell `k` to a neighbour and on to the goal: (its energy, the
    /// neighbour), infinite where `k` has no passable neighbour with a path.
    fn best_step(&self, k: usize) -> (f64, usize) {
        let (cols, rows) = (self.grid.cols as i64, self.grid.rows as i64);
        let (c, r) = ((k as i64) % cols, (k as i64) / cols);
        let here = self.grid.cost[k] as f64;
        let mut best = (f64::INFINITY, k);
        if !here.is_finite() {
            return best;
        }
        for (dc, dr, step) in MOVES {
            let (nc, nr) = (c + dc, r + dr);
            if nc < 0 || nr < 0 || nc >= cols || nr >= rows {
                continue;
            }
            let m = (nr * cols + nc) as usize;
            let there = self.grid.cost[m] as f64;
            if !there.is_finite() || !self.g[m].is_finite() {
                continue;
            }
            let via = step * self.grid.resolution * (here + there) / 2.0 + self.g[m];
            if via < best.0 {
                best = (via, m);
            }
        }
        best
    }

    /// D* Lite's UpdateVertex: `rhs` from the neighbours, queued while inconsistent.
    fn update(&mut self, k: usize) {
        if Some(k) != self.goal {
            self.rhs[k] = self.best_step(k).0;
        }
        if self.g[k] != self.rhs[k] {
            self.enqueue(k);
        } else {
            self.queued[k] = NOT_QUEUED;
        }
    }

    /// D* Lite's ComputeShortestPath until the robot's cell `s` is consistent and nothing
    /// queued can improve it; returns the vertices expanded.
    fn repair(&mut self, s: usize) -> usize {
        let mut expanded = 0;
        while let Some(&Reverse((key, k))) = self.open.peek() {
            let k = k as usize;
            if self.queued[k] != key {
                self.open.pop();
                continue;
            }
            if key >= self.key(s) && self.rhs[s] == self.g[s] {
                break;
            }
            self.open.pop();
            expanded += 1;
            let now = self.key(k);
            if key < now {
                self.queued[k] = now;
                self.open.push(Reverse((now, k as u32)));
            } else if self.g[k] > self.rhs[k] {
                self.g[k] = self.rhs[k];
                self.queued[k] = NOT_QUEUED;
                self.for_neighbours(k, |planner, m| planner.update(m));
            } else {
                self.g[k] = f64::INFINITY;
                self.update(k);
                self.for_neighbours(k, |planner, m| planner.update(m));
            }
        }
        expanded
    }

    /// The path from `s` to `t` down the costs to go, each cell on it made consistent first
    /// (more of the same repair: a cell on an optimal path whose key ties the robot's may still
    /// be queued). `None` only if the search state is broken (a step that does not lead on).
    fn descend(&mut self, s: usize, t: usize) -> Option<Vec<(usize, usize)>> {
        let cols = self.grid.cols;
        let mut cells = vec![(s % cols, s / cols)];
        let mut k = s;
        while k != t {
            if self.g[k] != self.rhs[k] {
                self.repair(k);
            }
            let (energy, next) = self.best_step(k);
            if !energy.is_finite() || cells.len() > self.g.len() {
                return None;
            }
            k = next;
            cells.push((k % cols, k / cols));
        }
        Some(cells)
    }
}

#[cfg(test)]
mod tests;
