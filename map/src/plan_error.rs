//! Why a plan cannot be made, with what the user can do about it.

use crate::cells::centre_of;
use crate::cot_map::CotMap;
use crate::planner::CostGrid;

/// Why there is no path.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    /// A point outside the map.
    #[error("{what} ({x:.2}, {y:.2}) is outside the map (x {x0:.2}..{x1:.2}, y {y0:.2}..{y1:.2})")]
    Outside {
        /// `start` or `goal`.
        what: &'static str,
        /// World x.
        x: f64,
        /// World y.
        y: f64,
        /// Map x range.
        x0: f64,
        /// Map x range.
        x1: f64,
        /// Map y range.
        y0: f64,
        /// Map y range.
        y1: f64,
    },
    /// A point on a blocked cell.
    #[error("{what} ({x:.2}, {y:.2}) is on a blocked cell ({why}){hint}")]
    Blocked {
        /// `start` or `goal`.
        what: &'static str,
        /// World x.
        x: f64,
        /// World y.
        y: f64,
        /// COT of the cell or "unobserved".
        why: String,
        /// Where to look instead: the observed area and its nearest passable cell.
        hint: String,
    },
    /// No passable path joins them.
    #[error("the goal cannot be reached from the start: no path through cells with COT below {max_cot}{unknown}")]
    Unreachable {
        /// The blocking threshold.
        max_cot: f32,
        /// What was assumed of unobserved cells.
        unknown: String,
    },
}

/// Where the passable cells of `grid` lie (their extent) and which is nearest to `p`, for a
/// message.
pub(crate) fn passable_hint(map: &CotMap, grid: &CostGrid, p: (f64, f64)) -> String {
    let mut extent = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut nearest: Option<(f64, (f64, f64))> = None;
    for (k, cost) in grid.cost.iter().enumerate() {
        if !cost.is_finite() {
            continue;
        }
        let (x, y) = centre_of(map.cell_at(k % map.cols, k / map.cols), map.resolution);
        extent = [
            extent[0].min(x),
            extent[1].max(x),
            extent[2].min(y),
            extent[3].max(y),
        ];
        let d = (x - p.0).hypot(y - p.1);
        if nearest.is_none_or(|(best, _)| d < best) {
            nearest = Some((d, (x, y)));
        }
    }
    match nearest {
        None => "; the map has no passable cell".into(),
        Some((_, (x, y))) => format!(
            "; passable cells span x {:.2}..{:.2}, y {:.2}..{:.2}, the nearest is ({x:.2}, {y:.2}); or pass --unknown-cost to cross unobserved cells",
            extent[0], extent[1], extent[2], extent[3]
        ),
    }
}
