use super::*;
use crate::local_bev::LocalBev;
use crate::planner::energy_plan;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OPTIONS: PlanOptions = PlanOptions {
    max_cot: 2.0,
    unknown_cost: None,
};

/// A COT drawn as a network's map holds it: mostly 0.5-1.9, some non-traversable (2.0) and
/// some unobserved (NaN).
fn random_cot(rng: &mut ChaCha8Rng, blocked: f64) -> f32 {
    let roll = rng.random::<f64>();
    if roll < blocked / 2.0 {
        2.0
    } else if roll < blocked {
        f32::NAN
    } else {
        rng.random_range(0.5..1.9)
    }
}

/// Has `replanner` take in the cells `low..=high` of `map`.
fn observe_box(replanner: &mut Replanner, map: &CotMap, low: Cell, high: Cell) {
    let cells: Vec<Cell> = (low.1..=high.1)
        .flat_map(|row| (low.0..=high.0).map(move |col| (col, row)))
        .collect();
    replanner.observe_cells(map, &cells);
}

fn centre(map: &CotMap, (col, row): (usize, usize)) -> (f64, f64) {
    crate::cells::centre_of(map.cell_at(col, row), map.resolution)
}

/// The replanner and a fresh A* agree on reachability and energy from `start`.
fn agree(
    replanner: &mut Replanner,
    map: &CotMap,
    start: (f64, f64),
    options: &PlanOptions,
    fresh_searches: &mut usize,
) -> Option<Path> {
    let fresh = energy_plan(map, start, replanner.goal_m, options);
    let repaired = replanner.plan(map, start).map(|(path, work)| {
        *fresh_searches += work.fresh as usize;
        path
    });
    match (fresh, repaired) {
        (Ok(a), Ok(d)) => {
            assert!(
                (a.energy_m - d.energy_m).abs() <= 1e-9 * a.energy_m.max(1.0),
                "A* {} vs D* Lite {}",
                a.energy_m,
                d.energy_m
            );
            assert_eq!(d.cells.first(), a.cells.first());
            assert_eq!(d.cells.last(), a.cells.last());
            for pair in d.cells.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                assert!(
                    a.0.abs_diff(b.0) <= 1 && a.1.abs_diff(b.1) <= 1 && a != b,
                    "{a:?} -> {b:?}"
                );
            }
            Some(d)
        }
        (Err(a), Err(d)) => {
            assert_eq!(a, d);
            None
        }
        (a, d) => panic!("A* {a:?} vs D* Lite {d:?}"),
    }
}

#[test]
fn repaired_plans_cost_what_fresh_searches_cost_as_the_map_changes_and_the_robot_moves() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut compared, mut fresh) = (0, 0);
    for world in 0..300 {
        let (cols, rows) = (rng.random_range(3..40), rng.random_range(3..40));
        let blocked = rng.random_range(0.0..0.4);
        let cot: Vec<f32> = (0..cols * rows)
            .map(|_| random_cot(&mut rng, blocked))
            .collect();
        let mut map = CotMap::from_layers(0.1, (-7, 3), cols, rows, cot, vec![1.0; cols * rows]);
        let options = PlanOptions {
            unknown_cost: (world % 3 == 0).then_some(1.3),
            ..OPTIONS
        };
        let pick = |rng: &mut ChaCha8Rng| (rng.random_range(0..cols), rng.random_range(0..rows));
        let goal = centre(&map, pick(&mut rng));
        let mut replanner = Replanner::new(goal, options);
        let mut start = pick(&mut rng);
        for _ in 0..8 {
            let path = agree(
                &mut replanner,
                &map,
                centre(&map, start),
                &options,
                &mut fresh,
            );
            compared += 1;
            // The robot moves a few cells along the plan (or anywhere without one), and a
            // window of cells changes, some below the heuristic's floor: around the robot (what
            // a frame sees) or across the plan further on (what it does to a repair).
            let ahead = path
                .as_ref()
                .map(|p| p.cells[rng.random_range(0..p.cells.len())]);
            start = match &path {
                Some(p) => p.cells[rng.random_range(0..p.cells.len().min(4))],
                None => pick(&mut rng),
            };
            let at = ahead.filter(|_| rng.random::<bool>()).unwrap_or(start);
            let (c0, r0) = (at.0.saturating_sub(3), at.1.saturating_sub(3));
            let (c1, r1) = ((at.0 + 3).min(cols - 1), (at.1 + 3).min(rows - 1));
            for row in r0..=r1 {
                for col in c0..=c1 {
                    if rng.random::<f64>() < 0.3 {
                        let cot = if rng.random::<f64>() < 0.002 {
                            0.3
                        } else {
                            random_cot(&mut rng, blocked)
                        };
                        map.cot[row * cols + col] = cot;
                    }
                }
            }
            observe_box(
                &mut replanner,
                &map,
                map.cell_at(c0, r0),
                map.cell_at(c1, r1),
            );
        }
    }
    // Most plans are repairs of the last search (a fresh one at each world's first reachable
    // goal and after a COT below the floor).
    assert_eq!(compared, 2400);
    assert!(fresh < 600, "{fresh} fresh searches of {compared}");
    println!("{fresh} fresh searches of {compared}");
}

#[test]
fn the_replanner_follows_a_map_that_grows_under_it() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for unknown_cost in [None, Some(1.1)] {
        let options = PlanOptions {
            unknown_cost,
            ..OPTIONS
        };
        let mut map = CotMap::new(0.1);
        let mut replanner = Replanner::new((0.55, 0.55), options);
        // A robot at the origin looking around: windows of observations ever farther out, the
        // map growing by whole blocks to the west, south, east and north.
        for (n, origin) in [(0, 0), (-150, -20), (-300, -200), (100, 150), (260, 300)]
            .into_iter()
            .enumerate()
        {
            let (cols, rows) = (40usize, 30usize);
            let mut local = LocalBev {
                origin: (origin.0.min(0), origin.1.min(0)),
                cols: cols + origin.0.unsigned_abs() as usize,
                rows: rows + origin.1.unsigned_abs() as usize,
                cot: Vec::new(),
                distance: Vec::new(),
            };
            let cells = local.cols * local.rows;
            local.cot = (0..cells).map(|_| rng.random_range(0.5..1.9)).collect();
            local.distance = (0..cells).map(|_| rng.random_range(1.0..10.0)).collect();
            let before = (map.origin, map.cols, map.rows);
            map.merge(&local);
            let high = (
                local.origin.0 + local.cols as i64 - 1,
                local.origin.1 + local.rows as i64 - 1,
            );
            observe_box(&mut replanner, &map, local.origin, high);
            if n > 0 {
                assert_ne!(before, (map.origin, map.cols, map.rows), "the map grew");
            }
            let start = crate::cells::centre_of((origin.0 / 2, origin.1 / 2), 0.1);
            assert!(agree(&mut replanner, &map, start, &options, &mut 0).is_some());
        }
    }
}

#[test]
fn a_change_near_the_robot_is_repaired_with_a_fraction_of_a_fresh_search() {
    let (cols, rows) = (300, 300);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cot: Vec<f32> = (0..cols * rows)
        .map(|_| rng.random_range(0.5..1.9))
        .collect();
    let mut map = CotMap::from_layers(0.1, (0, 0), cols, rows, cot, vec![1.0; cols * rows]);
    let mut replanner = Replanner::new(centre(&map, (290, 290)), OPTIONS);
    let (_, first) = replanner.plan(&map, centre(&map, (10, 10))).unwrap();
    assert!(first.fresh);
    // The robot moves two cells and sees a 20 x 20 window around it anew.
    for row in 2..22 {
        for col in 2..22 {
            map.cot[row * cols + col] = rng.random_range(0.5..1.9);
        }
    }
    observe_box(&mut replanner, &map, (2, 2), (21, 21));
    let start = centre(&map, (12, 12));
    let (path, again) = replanner.plan(&map, start).unwrap();
    assert!(!again.fresh);
    assert_eq!(again.changed_cells, 400);
    let fresh = energy_plan(&map, start, centre(&map, (290, 290)), &OPTIONS).unwrap();
    assert!((path.energy_m - fresh.energy_m).abs() < 1e-9 * fresh.energy_m);
    assert!(
        again.expanded * 10 < first.expanded,
        "repair expanded {} cells, the first search {}",
        again.expanded,
        first.expanded
    );
    // A COT below the heuristic's floor makes the next search fresh.
    map.cot[5 * cols + 5] = 0.1;
    observe_box(&mut replanner, &map, (5, 5), (5, 5));
    let (_, lower) = replanner.plan(&map, start).unwrap();
    assert!(lower.fresh);
}
