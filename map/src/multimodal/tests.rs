use super::*;
use crate::planner::{search, Objective};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BLOCKED: f32 = f32::INFINITY;

fn grid(cols: usize, rows: usize, resolution: f64, cost: Vec<f32>) -> CostGrid {
    CostGrid {
        cols,
        rows,
        resolution,
        cost,
    }
}

#[test]
fn a_corridor_with_a_curb_is_crawled_over_and_driven_elsewhere_as_computed_by_hand() {
    // Five 1 m cells in a row; drive 0.5 but blocked by the curb in the middle, crawl 1.0
    // everywhere, a switch 0.2. Crawling all the way costs 4 x 1.0 = 4.0; driving, crawling
    // over the curb from cell 1 to 3 and driving on costs 0.5 + 0.2 + 2.0 + 0.2 + 0.5 = 3.4.
    let drive = grid(5, 1, 1.0, vec![0.5, 0.5, BLOCKED, 0.5, 0.5]);
    let crawl = grid(5, 1, 1.0, vec![1.0; 5]);
    let switch = SwitchCosts::uniform(2, 0.2).unwrap();
    let grids = [drive, crawl];
    let path = search_modes(&grids, &switch, (0, 0), None, (4, 0), true).unwrap();
    assert!((path.energy_m - 3.4).abs() < 1e-12, "{}", path.energy_m);
    assert!((path.switch_energy_m - 0.4).abs() < 1e-12);
    assert_eq!(path.length_m, 4.0);
    let states: Vec<(usize, usize)> = path.states.iter().map(|&((c, _), m)| (c, m)).collect();
    assert_eq!(
        states,
        [(0, 0), (1, 0), (1, 1), (2, 1), (3, 1), (3, 0), (4, 0)]
    );
    let segments = path.segments(&grids);
    let cut: Vec<(usize, f64)> = segments.iter().map(|s| (s.mode, s.energy_m)).collect();
    assert_eq!(cut, [(0, 0.5), (1, 2.0), (0, 0.5)]);
    // At a switch energy of 1.1 the two switches cost more than they save: crawl throughout.
    let dear = SwitchCosts::uniform(2, 1.1).unwrap();
    let path = search_modes(&grids, &dear, (0, 0), None, (4, 0), true).unwrap();
    assert!((path.energy_m - 4.0).abs() < 1e-12);
    assert!(path.states.iter().all(|&(_, m)| m == 1));
    // Starting in drive: drive to the curb and crawl on, 0.5 + 1.1 + 3.0 = 4.6 (switching at
    // once costs 1.1 + 4.0, switching back too 5.2).
    let driving = search_modes(&grids, &dear, (0, 0), Some(0), (4, 0), true).unwrap();
    assert!(
        (driving.energy_m - 4.6).abs() < 1e-12,
        "{}",
        driving.energy_m
    );
    let modes: Vec<usize> = driving.states.iter().map(|&(_, m)| m).collect();
    assert_eq!(modes, [0, 0, 1, 1, 1, 1]);
}

#[test]
fn bad_switch_energies_are_refused() {
    assert!(SwitchCosts::uniform(2, -1.0).is_err());
    assert!(SwitchCosts::uniform(2, f64::NAN).is_err());
    assert!(SwitchCosts::from_matrix(2, vec![0.0, 1.0, 1.0]).is_err());
    assert!(SwitchCosts::from_matrix(2, vec![0.5, 1.0, 1.0, 0.0]).is_err());
    let asymmetric = SwitchCosts::from_matrix(2, vec![0.0, 1.0, 0.25, 0.0]).unwrap();
    assert_eq!(
        (asymmetric.between(0, 1), asymmetric.between(1, 0)),
        (1.0, 0.25)
    );
}

/// Dijkstra on the product graph written out state by state: the reference A* over modes is
/// compared with (no heap packing, no heuristic, a scan for the next state).
fn product_dijkstra(
    grids: &[CostGrid],
    switch: &SwitchCosts,
    start: (usize, usize),
    start_mode: Option<usize>,
    goal: (usize, usize),
) -> Option<f64> {
    let (cols, rows) = (grids[0].cols, grids[0].rows);
    let n = cols * rows;
    let mut g = vec![f64::INFINITY; grids.len() * n];
    let mut done = vec![false; g.len()];
    for (mode, grid) in grids.iter().enumerate() {
        if start_mode.is_none_or(|m| m == mode) && grid.cost[start.1 * cols + start.0].is_finite() {
            g[mode * n + start.1 * cols + start.0] = 0.0;
        }
    }
    loop {
        let next = (0..g.len())
            .filter(|&k| !done[k] && g[k].is_finite())
            .min_by(|&a, &b| g[a].total_cmp(&g[b]))?;
        done[next] = true;
        let (mode, k) = (next / n, next % n);
        let (c, r) = (k % cols, k / cols);
        if (c, r) == goal {
            return Some(g[next]);
        }
        for dr in -1i64..=1 {
            for dc in -1i64..=1 {
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if (dc, dr) == (0, 0) || nc < 0 || nr < 0 || nc >= cols as i64 || nr >= rows as i64
                {
                    continue;
                }
                let m = nr as usize * cols + nc as usize;
                let cost = &grids[mode].cost;
                if !cost[m].is_finite() {
                    continue;
                }
                let step = if dc != 0 && dr != 0 { 2f64.sqrt() } else { 1.0 };
                let via = g[next]
                    + step * grids[mode].resolution * (cost[k] as f64 + cost[m] as f64) / 2.0;
                g[mode * n + m] = g[mode * n + m].min(via);
            }
        }
        for other in 0..grids.len() {
            if other != mode && grids[other].cost[k].is_finite() {
                let via = g[next] + switch.between(mode, other);
                g[other * n + k] = g[other * n + k].min(via);
            }
        }
    }
}

#[test]
fn a_star_over_modes_costs_what_dijkstra_on_the_product_graph_costs_on_random_grids() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut reached = 0;
    for _ in 0..300 {
        let (cols, rows) = (rng.random_range(2..16), rng.random_range(2..16));
        let modes = rng.random_range(1..4);
        let grids: Vec<CostGrid> = (0..modes)
            .map(|_| {
                let blocked = rng.random_range(0.0..0.5);
                let cost = (0..cols * rows)
                    .map(|_| {
                        if rng.random::<f64>() < blocked {
                            BLOCKED
                        } else {
                            rng.random_range(0.5..2.0)
                        }
                    })
                    .collect();
                grid(cols, rows, 0.1, cost)
            })
            .collect();
        let matrix = (0..modes * modes)
            .map(|k| {
                if k / modes == k % modes {
                    0.0
                } else {
                    rng.random_range(0.0..0.5)
                }
            })
            .collect();
        let switch = SwitchCosts::from_matrix(modes, matrix).unwrap();
        let pick = |rng: &mut ChaCha8Rng| (rng.random_range(0..cols), rng.random_range(0..rows));
        let (s, t) = (pick(&mut rng), pick(&mut rng));
        let start_mode = rng.random::<bool>().then(|| rng.random_range(0..modes));
        let expected = product_dijkstra(&grids, &switch, s, start_mode, t);
        let found = search_modes(&grids, &switch, s, start_mode, t, true);
        assert_eq!(
            found.is_some(),
            expected.is_some(),
            "{cols}x{rows}, {modes} modes"
        );
        let (Some(found), Some(expected)) = (found, expected) else {
            continue;
        };
        assert!(
            (found.energy_m - expected).abs() <= 1e-9 * expected.max(1.0),
            "A* over modes {} vs Dijkstra {expected}",
            found.energy_m
        );
        // The path is one: steps between neighbours in one mode, switches in place, from the
        // start (in its mode) to the goal.
        assert_eq!(found.states[0].0, s);
        assert!(start_mode.is_none_or(|m| found.states[0].1 == m));
        assert_eq!(found.states.last().unwrap().0, t);
        for pair in found.states.windows(2) {
            let (((ac, ar), am), ((bc, br), bm)) = (pair[0], pair[1]);
            let moved = ac.abs_diff(bc) <= 1 && ar.abs_diff(br) <= 1 && (ac, ar) != (bc, br);
            assert!(if am == bm {
                moved
            } else {
                (ac, ar) == (bc, br)
            });
            assert!(grids[bm].cost[br * cols + bc].is_finite());
        }
        // With one mode it is the single-mode planner.
        if modes == 1 && start_mode.is_none() {
            let single = search(&grids[0], s, t, Objective::Energy, true).unwrap();
            assert!((single.energy_m - found.energy_m).abs() <= 1e-9 * expected.max(1.0));
        }
        reached += 1;
    }
    assert!(reached > 150, "{reached} reachable");
}

#[test]
fn across_the_grass_field_the_robot_crawls_and_around_it_it_drives() {
    // 0.1 m cells. A 20 m x 20 m tall-grass field (x 5-25 m, y 1-21 m) inside a low curb (one
    // cell) and a 0.9 m road ring; a 1 m road leads to it from the start (x 1 m) on the left
    // and on from it to the goal (x 29 m) on the right; the rest is blocked in both modes.
    // Drive pays 0.55 on the road and 1.6 on the grass and cannot take the curb; crawl pays
    // 0.9 on the road (its higher base cost on hard ground), 0.7 on the grass (it sinks and
    // slips less) and climbs the curb at 1.0; a switch costs 0.3.
    let (cols, rows) = (300, 220);
    let (mut drive, mut crawl) = (vec![BLOCKED; cols * rows], vec![BLOCKED; cols * rows]);
    let field = |c: usize, r: usize| (50..250).contains(&c) && (10..210).contains(&r);
    let curb = |c: usize, r: usize| (49..=250).contains(&c) && (9..=210).contains(&r);
    let ring = |c: usize| (39..=260).contains(&c);
    let stub = |c: usize, r: usize| (105..115).contains(&r) && !(39..=260).contains(&c);
    for r in 0..rows {
        for c in 0..cols {
            let k = r * cols + c;
            (drive[k], crawl[k]) = if field(c, r) {
                (1.6, 0.7)
            } else if curb(c, r) {
                (BLOCKED, 1.0)
            } else if ring(c) || stub(c, r) {
                (0.55, 0.9)
            } else {
                (BLOCKED, BLOCKED)
            };
        }
    }
    let grids = [grid(cols, rows, 0.1, drive), grid(cols, rows, 0.1, crawl)];
    let switch = SwitchCosts::uniform(2, 0.3).unwrap();
    let (s, t) = ((10, 110), (290, 110));
    let both = search_modes(&grids, &switch, s, None, t, true).unwrap();
    let drive_only = search(&grids[0], s, t, Objective::Energy, true).unwrap();
    let crawl_only = search(&grids[1], s, t, Objective::Energy, true).unwrap();
    assert!(both.energy_m <= drive_only.energy_m && both.energy_m <= crawl_only.energy_m);
    assert!(
        both.energy_m <= 0.85 * drive_only.energy_m,
        "multimodal {:.2} vs drive only {:.2} (crawl only {:.2})",
        both.energy_m,
        drive_only.energy_m,
        crawl_only.energy_m
    );
    // It drives to the curb, crawls over it and across the field, and drives on from the road
    // cell beyond the far curb: the switches are on the road cells beside the curb.
    let segments = both.segments(&grids);
    let modes: Vec<usize> = segments.iter().map(|s| s.mode).collect();
    assert_eq!(modes, [0, 1, 0], "{segments:?}");
    for &((c, r), mode) in &both.states {
        if field(c, r) {
            assert_eq!(mode, 1, "the field at ({c}, {r}) is crawled");
        }
    }
    let switches: Vec<usize> = both.switches().iter().map(|s| s.0 .0).collect();
    assert_eq!(switches, [48, 251]);
    println!(
        "multimodal {:.2}, drive only {:.2}, crawl only {:.2}",
        both.energy_m, drive_only.energy_m, crawl_only.energy_m
    );
}
