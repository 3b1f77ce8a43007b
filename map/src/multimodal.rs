//! Planning over locomotion modes (the paper's title: cost of transport for *multimodal* path
//! planning; M4 drives, crawls, segways and flies): A* over (cell, mode) states. A step moves to
//! a neighbouring cell in the same mode at that mode's energy (step length x mean COT of the two
//! cells, as [`search`](crate::planner::search)); a switch changes mode in place at the switch
//! energy between the two modes. A cell may be passable in one mode and blocked in another (a
//! low curb a crawling robot climbs). The heuristic is the lowest COT of any mode x octile
//! distance, admissible since switches cost nothing less than 0.

use crate::cot_map::CotMap;
use crate::planner::{locate, octile, unreachable, CostGrid, PlanError, PlanOptions, MOVES};
use radix_heap::RadixHeapMap;
use std::cmp::Reverse;

/// The energy of changing from one mode to another, over m g in metres (COT x metres: the same
/// unit as a path's energy), per ordered pair of modes.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchCosts {
    modes: usize,
    /// Row-major `modes x modes`: from row, to column; 0 on the diagonal.
    energy_m: Vec<f64>,
}

impl SwitchCosts {
    /// The same `energy_m` for every switch between `modes` modes.
    pub fn uniform(modes: usize, energy_m: f64) -> Result<Self, String> {
        let matrix = (0..modes * modes)
            .map(|k| {
                if k / modes == k % modes {
                    0.0
                } else {
                    energy_m
                }
            })
            .collect();
        SwitchCosts::from_matrix(modes, matrix)
    }

    /// Switch energies from a row-major `modes x modes` matrix (from row to column), finite,
    /// non-negative and 0 on the diagonal.
    pub fn from_matrix(modes: usize, energy_m: Vec<f64>) -> Result<Self, String> {
        if energy_m.len() != modes * modes {
            return Err(format!(
                "{} switch energies for {modes} modes; expected {}",
                energy_m.len(),
                modes * modes
            ));
        }
        for (k, &e) in energy_m.iter().enumerate() {
            let (from, to) = (k / modes, k % modes);
            if !(e.is_finite() && e >= 0.0) || (from == to && e != 0.0) {
                return Err(format!(
                    "switch energy {e} from mode {from} to mode {to}; expected a finite energy >= 0 (0 from a mode to itself)"
                ));
            }
        }
        Ok(SwitchCosts { modes, energy_m })
    }

    /// Modes it is for.
    pub fn modes(&self) -> usize {
        self.modes
    }

    /// The energy of switching from mode `from` to mode `to`.
    pub fn between(&self, from: usize, to: usize) -> f64 {
        self.energy_m[from * self.modes + to]
    }
}

/// A state's parent code of the start.
const NONE: u8 = u8::MAX;
/// A state's parent code of a switch: this plus the mode switched from.
const SWITCHED: u8 = 8;

/// A path over (cell, mode) states from start to goal.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalPath {
    /// The states (col, row) and mode index, in order; a switch is two states of one cell.
    pub states: Vec<((usize, usize), usize)>,
    /// Length in metres.
    pub length_m: f64,
    /// Energy over m g in metres: the steps' and the switches'.
    pub energy_m: f64,
    /// The switches' part of `energy_m`.
    pub switch_energy_m: f64,
}

/// A stretch of a [`ModalPath`] in one mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The mode.
    pub mode: usize,
    /// Its cells, in order.
    pub cells: Vec<(usize, usize)>,
    /// Length in metres.
    pub length_m: f64,
    /// Energy over m g of its steps, metres.
    pub energy_m: f64,
}

impl ModalPath {
    /// Where it switches mode: (the cell, the mode before, the mode after), in order.
    pub fn switches(&self) -> Vec<((usize, usize), usize, usize)> {
        self.states
            .windows(2)
            .filter(|p| p[0].1 != p[1].1)
            .map(|p| (p[0].0, p[0].1, p[1].1))
            .collect()
    }

    /// The path cut where it switches mode, each stretch measured on its mode's grid.
    pub fn segments(&self, grids: &[CostGrid]) -> Vec<Segment> {
        let mut segments: Vec<Segment> = Vec::new();
        for &(cell, mode) in &self.states {
            match segments.last_mut() {
                Some(segment) if segment.mode == mode => segment.cells.push(cell),
                _ => segments.push(Segment {
                    mode,
                    cells: vec![cell],
                    length_m: 0.0,
                    energy_m: 0.0,
                }),
            }
        }
        for segment in &mut segments {
            let (length, energy, _) = grids[segment.mode].measure(&segment.cells);
            (segment.length_m, segment.energy_m) = (length, energy);
        }
        segments
    }
}

/// A* over (cell, mode) on `grids` (one per mode, the same size) from `start` in `start_mode`
/// (any mode passable there if `None`) to `goal` in any mode, minimising energy; `heuristic`
/// false gives plain Dijkstra on the product graph.
pub fn search_modes(
    grids: &[CostGrid],
    switch: &SwitchCosts,
    start: (usize, usize),
    start_mode: Option<usize>,
    goal: (usize, usize),
    heuristic: bool,
) -> Option<ModalPath> {
    let modes = grids.len();
    assert!((1..=64).contains(&modes), "1 to 64 modes");
    assert_eq!(switch.modes(), modes, "a switch energy per pair of modes");
    let (cols, rows, resolution) = (grids[0].cols, grids[0].rows, grids[0].resolution);
    assert!(
        grids.iter().all(|g| (g.cols, g.rows) == (cols, rows)),
        "one grid size for every mode"
    );
    let n = cols * rows;
    let index = |(c, r): (usize, usize)| r * cols + c;
    let floor = grids
        .iter()
        .flat_map(|g| g.cost.iter().copied())
        .filter(|c| c.is_finite())
        .fold(f32::INFINITY, f32::min) as f64;
    let h = |cell: (usize, usize)| {
        if heuristic {
            floor * octile(cell, goal) * resolution
        } else {
            0.0
        }
    };
    // States are interleaved, cell by cell: (k, mode) is k << shift | mode (a power of two of
    // slots per cell, so no division), so a switch and a step to a neighbour touch nearby
    // memory; so are the costs (infinite in unused slots), and the closed states are bits (the
    // search is memory-bound).
    let shift = modes.next_power_of_two().trailing_zeros();
    let slots = n << shift;
    assert!(slots <= u32::MAX as usize, "states fit 32 bits");
    let state_of = |k: usize, mode: usize| k << shift | mode;
    let cost: Vec<f32> = (0..slots)
        .map(|state| {
            let mode = state & ((1 << shift) - 1);
            grids
                .get(mode)
                .map_or(f32::INFINITY, |g| g.cost[state >> shift])
        })
        .collect();
    let mut g = vec![f64::INFINITY; slots];
    // How each state was last reached, a byte: the index of the move into it (MOVES), or
    // SWITCHED + the mode switched from; NONE for the start.
    let mut parent = vec![NONE; slots];
    let mut closed = vec![0u64; slots.div_ceil(64)];
    let is_closed = |closed: &[u64], state: usize| closed[state >> 6] >> (state & 63) & 1 == 1;
    // A monotone queue: with a consistent heuristic no state is pushed below the f last popped,
    // so a radix heap keyed by f's f32 bits (which order like the non-negative floats) serves
    // at a constant cost per entry, whatever its size; a key that rounding would put below the
    // last popped one is raised to it.
    let mut open: RadixHeapMap<Reverse<u32>, u32> = RadixHeapMap::new();
    let (s, t) = (index(start), index(goal));
    for mode in 0..modes {
        let state = state_of(s, mode);
        if start_mode.is_none_or(|m| m == mode) && cost[state].is_finite() {
            g[state] = 0.0;
            open.push(Reverse((h(start) as f32).to_bits()), state as u32);
        }
    }
    let mut reached = None;
    while let Some((Reverse(popped), state)) = open.pop() {
        let state = state as usize;
        if is_closed(&closed, state) {
            continue;
        }
        closed[state >> 6] |= 1 << (state & 63);
        let (k, mode) = (state >> shift, state & ((1 << shift) - 1));
        if k == t {
            reached = Some(state);
            break;
        }
        let here = g[state];
        let at = cost[state] as f64;
        let (c, r) = ((k % cols) as i64, (k / cols) as i64);
        let mut relax = |next: usize, via: f64, cell: (usize, usize), how: u8| {
            if via < g[next] {
                g[next] = via;
                parent[next] = how;
                let f = ((via + h(cell)) as f32).to_bits().max(popped);
                open.push(Reverse(f), next as u32);
            }
        };
        for (how, (dc, dr, step)) in MOVES.into_iter().enumerate() {
            let (nc, nr) = (c + dc, r + dr);
            if nc < 0 || nr < 0 || nc >= cols as i64 || nr >= rows as i64 {
                continue;
            }
            let next = state_of(nr as usize * cols + nc as usize, mode);
            if is_closed(&closed, next) || !cost[next].is_finite() {
                continue;
            }
            let via = here + step * resolution * (at + cost[next] as f64) / 2.0;
            relax(next, via, (nc as usize, nr as usize), how as u8);
        }
        for other in (0..modes).filter(|&o| o != mode) {
            let next = state_of(k, other);
            if is_closed(&closed, next) || !cost[next].is_finite() {
                continue;
            }
            let via = here + switch.between(mode, other);
            relax(next, via, (c as usize, r as usize), SWITCHED + mode as u8);
        }
    }
    let mut state = reached?;
    let of = |state: usize| {
        let k = state >> shift;
        ((k % cols, k / cols), state & ((1 << shift) - 1))
    };
    let mut states = vec![of(state)];
    // Start states keep no parent (nothing costs less than their 0).
    while parent[state] != NONE {
        let ((c, r), mode) = of(state);
        state = match parent[state] {
            how if how >= SWITCHED => state_of(r * cols + c, (how - SWITCHED) as usize),
            how => {
                let (dc, dr, _) = MOVES[how as usize];
                let (pc, pr) = ((c as i64 - dc) as usize, (r as i64 - dr) as usize);
                state_of(pr * cols + pc, mode)
            }
        };
        states.push(of(state));
    }
    states.reverse();
    let (mut length_m, mut energy_m, mut switch_energy_m) = (0.0, 0.0, 0.0);
    for pair in states.windows(2) {
        let ((a, from), (b, to)) = (pair[0], pair[1]);
        if from != to {
            switch_energy_m += switch.between(from, to);
            continue;
        }
        let (length, energy, _) = grids[from].measure(&[a, b]);
        length_m += length;
        energy_m += energy;
    }
    Some(ModalPath {
        states,
        length_m,
        energy_m: energy_m + switch_energy_m,
        switch_energy_m,
    })
}

/// The energy-optimal path over modes from world point `start` (in `start_mode`, or any) to
/// `goal` on `maps`, one per mode on one grid, with `options` per mode and `switch` energies.
pub fn plan_modes(
    maps: &[CotMap],
    switch: &SwitchCosts,
    start: (f64, f64),
    start_mode: Option<usize>,
    goal: (f64, f64),
    options: &PlanOptions,
) -> Result<(ModalPath, Vec<CostGrid>), PlanError> {
    let grids: Vec<CostGrid> = maps.iter().map(|m| CostGrid::of(m, options)).collect();
    // A point must be inside the grid and passable in some mode (the start: in its own).
    let find = |what: &'static str, p: (f64, f64), only: Option<usize>| {
        let mut first_error = None;
        for (mode, (map, grid)) in maps.iter().zip(&grids).enumerate() {
            if only.is_some_and(|m| m != mode) {
                continue;
            }
            match locate(map, grid, options.max_cot, what, p) {
                Ok(cell) => return Ok(cell),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        Err(first_error.expect("at least one mode"))
    };
    let s = find("start", start, start_mode)?;
    let t = find("goal", goal, None)?;
    let path =
        search_modes(&grids, switch, s, start_mode, t, true).ok_or_else(|| unreachable(options))?;
    Ok((path, grids))
}

#[cfg(test)]
mod tests;
