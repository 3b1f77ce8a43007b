//! Path COT (paper §III-C, assumption 1): for each trajectory point, the energy drawn over a
//! short window of the path centred on it divided by m g times the distance covered,
//! COT = ∫ V I dt / (m g Δs), leaving out samples slower than `min_speed_mps` (COT diverges as
//! v → 0) and dropping COT outside [`min_cot`, `max_cot`] as the authors' code does.
//!
//! The authors take the battery samples between a pose's neighbours i-1 and i+1 (RTAB-Map
//! keyframe poses, a few tenths of a metre apart); with a trajectory at camera rate the same idea
//! is a window of a given length centred on the point. The power at a point reflects the
//! terrain under the robot there, so a long window smears COT across terrain borders.
//!
//! [`min_cot`]: PathCotParams::min_cot
//! [`max_cot`]: PathCotParams::max_cot

use cotnav_data::error::{DataError, Result};
use cotnav_data::mode::Mode;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::Robot;
use cotnav_data::trajectory::TrajectorySample;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Parameters of the path COT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathCotParams {
    /// Samples slower than this are left out of both energy and distance (the authors' 0.4 km/h:
    /// their `min_speed` is multiplied by `SPEED_KM_TO_MS`).
    pub min_speed_mps: f64,
    /// Window length ahead of the point along the path.
    pub window_ahead_m: f64,
    /// Window length behind the point.
    pub window_behind_m: f64,
    /// Path COT below this is dropped (no label), the authors' `min_cost_of_transport`.
    pub min_cot: f64,
    /// Path COT above this is dropped, the authors' `max_cost_of_transport`.
    pub max_cot: f64,
    /// Share of the window that valid samples must cover for a label.
    pub min_window_coverage: f64,
    /// Largest gap (s) allowed between the ends of the power log and of the trajectory.
    pub max_power_gap_s: f64,
}

impl Default for PathCotParams {
    fn default() -> Self {
        PathCotParams {
            min_speed_mps: 0.4 / 3.6,
            window_ahead_m: 0.5,
            window_behind_m: 0.5,
            min_cot: 0.5,
            max_cot: 2.0,
            min_window_coverage: 0.5,
            max_power_gap_s: 1.0,
        }
    }
}

/// The path's arc length, COT and locomotion mode at every trajectory sample.
#[derive(Debug, Clone, PartialEq)]
pub struct PathCot {
    /// Arc length of each trajectory sample from the start (m).
    pub arc_m: Vec<f64>,
    /// COT of each trajectory sample; `None` where the window has too few valid samples or
    /// spans a switch of mode (its energy would mix two modes).
    pub cot: Vec<Option<f64>>,
    /// Mode of each trajectory sample, as an index into the dataset's modes
    /// ([`cotnav_data::spec::DatasetSpec::mode_names`]): the mode of the battery sample in
    /// force at its time.
    pub mode: Vec<usize>,
    timestamps: Vec<f64>,
}

impl PathCot {
    /// Arc length at time `t`, interpolated (clamped to the trajectory).
    pub fn arc_at(&self, t: f64) -> f64 {
        interpolate(&self.timestamps, &self.arc_m, t)
    }

    /// COT at arc length `s`: that of the nearest trajectory sample.
    pub fn cot_at_arc(&self, s: f64) -> Option<f64> {
        let i = self.arc_m.partition_point(|&a| a < s);
        let i = match i {
            0 => 0,
            i if i >= self.arc_m.len() => self.arc_m.len() - 1,
            i if s - self.arc_m[i - 1] < self.arc_m[i] - s => i - 1,
            i => i,
        };
        self.cot.get(i).copied().flatten()
    }

    /// Mode index at arc length `s`: that of the nearest trajectory sample at or before it.
    pub fn mode_at_arc(&self, s: f64) -> usize {
        let i = self.arc_m.partition_point(|&a| a <= s).saturating_sub(1);
        self.mode.get(i).copied().unwrap_or(0)
    }

    /// COT of every trajectory sample, a sample without one taking that of the nearest sample
    /// along the path that has one (the robot's standstill at the start gets the COT of its
    /// first metres); `None` when no sample has a COT.
    pub fn filled(&self) -> Option<Vec<f64>> {
        let known: Vec<(f64, f64)> = self
            .arc_m
            .iter()
            .zip(&self.cot)
            .filter_map(|(&s, c)| c.map(|c| (s, c)))
            .collect();
        if known.is_empty() {
            return None;
        }
        Some(
            self.arc_m
                .iter()
                .zip(&self.cot)
                .map(|(&s, c)| {
                    c.unwrap_or_else(|| {
                        let i = known.partition_point(|k| k.0 < s);
                        let near = |j: usize| (known[j].0 - s).abs();
                        match i {
                            0 => known[0].1,
                            i if i == known.len() => known[i - 1].1,
                            i if near(i - 1) <= near(i) => known[i - 1].1,
                            i => known[i].1,
                        }
                    })
                })
                .collect(),
        )
    }

    /// Share of trajectory samples with a COT.
    pub fn coverage(&self) -> f64 {
        self.cot.iter().filter(|c| c.is_some()).count() as f64 / self.cot.len().max(1) as f64
    }
}

/// Where the robot of `dataset` drove and what it cost: each trajectory sample's base position
/// (world x, y) with its path COT ([`PathCot::filled`]); empty when no sample has a COT.
pub fn driven_cot(
    dataset: &cotnav_data::Dataset,
    params: &PathCotParams,
) -> Result<Vec<([f64; 2], f64)>> {
    Ok(driven_cot_by_mode(dataset, params)?
        .into_iter()
        .map(|(xy, cot, _)| (xy, cot))
        .collect())
}

/// [`driven_cot`] with each sample's mode (index into the dataset's modes).
pub fn driven_cot_by_mode(
    dataset: &cotnav_data::Dataset,
    params: &PathCotParams,
) -> Result<Vec<([f64; 2], f64, usize)>> {
    let path = path_cot(
        &dataset.trajectory,
        &dataset.power,
        &dataset.spec.robot,
        params,
        &dataset.spec.mode_names(),
        &dataset.root.join(cotnav_data::dataset::files::POWER),
    )?;
    Ok(path.filled().map_or_else(Vec::new, |cot| {
        dataset
            .trajectory
            .iter()
            .zip(cot)
            .zip(&path.mode)
            .map(|((s, c), &m)| {
                let t = s.world_t_base.0.translation.vector;
                ([t.x, t.y], c, m)
            })
            .collect()
    }))
}

fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let i = xs.partition_point(|&a| a <= x);
    if i == 0 {
        return ys[0];
    }
    if i >= xs.len() {
        return ys[ys.len() - 1];
    }
    let f = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
    ys[i - 1] + f * (ys[i] - ys[i - 1])
}

/// The path COT of a drive in `modes` (the dataset's, the first being that of battery samples
/// without a mode). `power_file` names the battery log in errors.
pub fn path_cot(
    trajectory: &[TrajectorySample],
    power: &[PowerSample],
    robot: &Robot,
    params: &PathCotParams,
    modes: &[Mode],
    power_file: &Path,
) -> Result<PathCot> {
    let (Some(first), Some(last)) = (trajectory.first(), trajectory.last()) else {
        return Err(DataError::format(
            power_file,
            "file",
            "the trajectory is empty; expected a drive",
        ));
    };
    let (p0, p1) = match (power.first(), power.last()) {
        (Some(a), Some(b)) => (a.timestamp, b.timestamp),
        _ => {
            return Err(DataError::format(
                power_file,
                "file",
                "no samples; expected a battery log covering the drive",
            ))
        }
    };
    if p0 > first.timestamp + params.max_power_gap_s || p1 < last.timestamp - params.max_power_gap_s
    {
        return Err(DataError::format(
            power_file,
            "timestamps",
            format!(
                "the log covers [{p0}, {p1}] s but the trajectory spans [{}, {}] s; expected the battery log to cover the drive (within {} s at each end)",
                first.timestamp, last.timestamp, params.max_power_gap_s
            ),
        ));
    }
    let power_modes = power
        .iter()
        .enumerate()
        .map(|(i, p)| match &p.mode {
            None => Ok(0),
            Some(m) => modes.iter().position(|n| n == m).ok_or_else(|| {
                DataError::format(
                    power_file,
                    format!("sample {} (line {}), column mode", i + 1, i + 2),
                    format!("`{m}` is no mode of dataset.toml's [modes] names"),
                )
            }),
        })
        .collect::<Result<Vec<usize>>>()?;
    let timestamps: Vec<f64> = trajectory.iter().map(|s| s.timestamp).collect();
    let mut arc_m = Vec::with_capacity(trajectory.len());
    let mut s = 0.0;
    for (i, sample) in trajectory.iter().enumerate() {
        if i > 0 {
            s += (sample.world_t_base.translation() - trajectory[i - 1].world_t_base.translation())
                .norm();
        }
        arc_m.push(s);
    }
    // Energy and distance of each valid power interval, keyed by the arc where it starts.
    let mut starts = Vec::with_capacity(power.len());
    let mut energy_cum = vec![0.0];
    let mut distance_cum = vec![0.0];
    // switches_cum[k]: switches of mode between intervals 0..k.
    let mut switches_cum = vec![0usize];
    for (k, w) in power.windows(2).enumerate() {
        let switched = k > 0 && power_modes[k] != power_modes[k - 1];
        switches_cum.push(switches_cum[k] + usize::from(switched));
        let (a, b) = (&w[0], &w[1]);
        let dt = b.timestamp - a.timestamp;
        let (sa, sb) = (
            interpolate(&timestamps, &arc_m, a.timestamp),
            interpolate(&timestamps, &arc_m, b.timestamp),
        );
        let inside = a.timestamp >= first.timestamp && b.timestamp <= last.timestamp;
        let speed = a
            .speed_mps
            .unwrap_or(if dt > 0.0 { (sb - sa) / dt } else { 0.0 });
        let valid = inside && dt > 0.0 && speed >= params.min_speed_mps && a.power_w().is_finite();
        starts.push(sa);
        let (e, d) = if valid {
            (a.power_w() * dt, sb - sa)
        } else {
            (0.0, 0.0)
        };
        energy_cum.push(energy_cum.last().unwrap_or(&0.0) + e);
        distance_cum.push(distance_cum.last().unwrap_or(&0.0) + d);
    }
    let weight = robot.weight_n();
    let window = params.window_ahead_m + params.window_behind_m;
    let cot = arc_m
        .iter()
        .map(|&s| {
            let lo = starts.partition_point(|&a| a < s - params.window_behind_m);
            let hi = starts.partition_point(|&a| a < s + params.window_ahead_m);
            let energy = energy_cum[hi] - energy_cum[lo];
            let distance = distance_cum[hi] - distance_cum[lo];
            let one_mode = hi <= lo + 1 || switches_cum[hi] == switches_cum[lo + 1];
            (one_mode && distance > 0.0 && distance >= params.min_window_coverage * window)
                .then(|| energy / (weight * distance))
                .filter(|c| c.is_finite() && (params.min_cot..=params.max_cot).contains(c))
        })
        .collect();
    let mode = timestamps
        .iter()
        .map(|&t| {
            let i = power
                .partition_point(|p| p.timestamp <= t)
                .saturating_sub(1);
            power_modes[i]
        })
        .collect();
    Ok(PathCot {
        arc_m,
        cot,
        mode,
        timestamps,
    })
}

#[cfg(test)]
mod tests {
    use super::PathCot;

    #[test]
    fn gaps_take_the_nearest_known_cot_along_the_path() {
        let path = PathCot {
            arc_m: vec![0.0, 0.0, 1.0, 2.0, 2.9, 4.0],
            cot: vec![None, None, Some(0.7), None, Some(1.2), None],
            mode: vec![0; 6],
            timestamps: vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
        };
        assert_eq!(path.filled().unwrap(), vec![0.7, 0.7, 0.7, 1.2, 1.2, 1.2]);
        let none = PathCot {
            cot: vec![None; 6],
            ..path
        };
        assert_eq!(none.filled(), None);
    }

    use super::*;
    use crate::testing::{battery_log, robot, straight_drive};

    /// The path COT of a test drive (the battery log named power.csv).
    fn cot(
        trajectory: &[TrajectorySample],
        power: &[PowerSample],
        params: &PathCotParams,
    ) -> PathCot {
        let modes = [Mode::drive()];
        path_cot(
            trajectory,
            power,
            &robot(),
            params,
            &modes,
            Path::new("power.csv"),
        )
        .unwrap()
    }

    #[test]
    fn each_mode_keeps_its_own_cot_and_a_window_across_a_switch_gives_no_label() {
        // 0.8 m/s on one terrain for 20 s: driving at 18 W (COT 0.76) until t = 10 s, then
        // crawling at 30 W (COT 1.27); the switch lies at 8 m of arc.
        let trajectory = straight_drive(20.0, 0.08, |_| 0.8);
        let (drive, crawl): (Mode, Mode) = (Mode::drive(), "crawl".parse().unwrap());
        let mut power = battery_log(20.0, |t| if t < 10.0 { 18.0 } else { 30.0 }, None);
        for p in &mut power {
            p.mode = Some(if p.timestamp < 10.0 { &drive } else { &crawl }.clone());
        }
        let modes = [drive, crawl];
        let path = path_cot(
            &trajectory,
            &power,
            &robot(),
            &PathCotParams::default(),
            &modes,
            Path::new("power.csv"),
        )
        .unwrap();
        let cot_of = |w: f64| w / (3.0 * cotnav_data::GRAVITY_MPS2 * 0.8);
        let (mut labelled, mut unlabelled_near_switch) = ([0, 0], 0);
        for ((s, c), &m) in path.arc_m.iter().zip(&path.cot).zip(&path.mode) {
            if (s - 8.0).abs() > 1e-3 {
                assert_eq!(m, usize::from(*s > 8.0), "mode at {s} m");
            }
            match c {
                Some(c) => {
                    assert!((s - 8.0).abs() >= 0.45, "a label at {s} m mixes the modes");
                    let expected = cot_of(if m == 0 { 18.0 } else { 30.0 });
                    assert!((c - expected).abs() < 0.01 * expected, "{c} at {s} m");
                    labelled[m] += 1;
                }
                None if (s - 8.0).abs() < 0.5 => unlabelled_near_switch += 1,
                None => {}
            }
        }
        assert!(labelled[0] > 200 && labelled[1] > 200, "{labelled:?}");
        assert!(unlabelled_near_switch > 20);
        assert_eq!(path.mode_at_arc(7.9), 0);
        assert_eq!(path.mode_at_arc(8.1), 1);
        // A mode the dataset does not list is an error naming the sample's line.
        let err = path_cot(
            &trajectory,
            &power,
            &robot(),
            &PathCotParams::default(),
            &modes[..1],
            Path::new("power.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("power.csv") && err.contains("line 502") && err.contains("`crawl`"),
            "{err}"
        );
    }

    #[test]
    fn constant_power_at_constant_speed_gives_p_over_m_g_v() {
        let trajectory = straight_drive(20.0, 0.08, |_| 0.8);
        let power = battery_log(20.0, |_| 30.0, None);
        let path = cot(&trajectory, &power, &PathCotParams::default());
        let expected = 30.0 / (3.0 * cotnav_data::GRAVITY_MPS2 * 0.8);
        let middle = path.cot[300].unwrap();
        assert!(
            (middle - expected).abs() < 1e-3 * expected,
            "{middle} vs {expected}"
        );
        assert!(path
            .cot
            .iter()
            .flatten()
            .all(|c| (c - expected).abs() < 0.02 * expected));
        assert!((path.arc_m.last().unwrap() - 16.0).abs() < 0.05);
        // With 2 m ahead and 1 m behind, the last point's window is the final metre behind it
        // alone: under half of 3 m.
        let long_ahead = PathCotParams {
            window_ahead_m: 2.0,
            window_behind_m: 1.0,
            ..PathCotParams::default()
        };
        let cut = cot(&trajectory, &power, &long_ahead);
        assert_eq!(*cut.cot.last().unwrap(), None);
        assert!(cut.cot[300].is_some());
    }

    #[test]
    fn a_centred_window_keeps_a_terrain_border_sharp_and_out_of_range_cot_is_dropped() {
        // 0.8 m/s for 20 s; 18 W before t = 10 s (COT 0.76), 40 W after (COT 1.70): the border
        // lies at 8 m of arc.
        let trajectory = straight_drive(20.0, 0.08, |_| 0.8);
        let power = battery_log(20.0, |t| if t < 10.0 { 18.0 } else { 40.0 }, None);
        let path = cot(&trajectory, &power, &PathCotParams::default());
        let cot_of = |w: f64| w / (3.0 * cotnav_data::GRAVITY_MPS2 * 0.8);
        let border = 8.0;
        for (s, c) in path.arc_m.iter().zip(&path.cot) {
            let Some(c) = c else { continue };
            if *s < border - 0.55 {
                assert!((c - cot_of(18.0)).abs() < 0.01, "{c} at {s} m");
            } else if *s > border + 0.55 {
                assert!((c - cot_of(40.0)).abs() < 0.02, "{c} at {s} m");
            }
        }
        // The authors' range [0.5, 2.0]: 10 W (COT 0.42) and 50 W (COT 2.12) give no label.
        for watts in [10.0, 50.0] {
            let power = battery_log(20.0, |_| watts, None);
            let path = cot(&trajectory, &power, &PathCotParams::default());
            assert!(path.cot.iter().all(Option::is_none), "{watts} W");
        }
    }

    #[test]
    fn slow_samples_are_left_out_and_windows_without_enough_give_no_label() {
        // 10 s at 0.8 m/s, 10 s standing with 5 W of electronics, 10 s at 0.8 m/s.
        let speed = |t: f64| if (10.0..20.0).contains(&t) { 0.0 } else { 0.8 };
        let trajectory = straight_drive(30.0, 0.08, speed);
        let power = battery_log(
            30.0,
            |t| if (10.0..20.0).contains(&t) { 5.0 } else { 24.0 },
            None,
        );
        let path = cot(&trajectory, &power, &PathCotParams::default());
        let moving = 24.0 / (3.0 * cotnav_data::GRAVITY_MPS2 * 0.8);
        for c in path.cot.iter().flatten() {
            assert!(c.is_finite() && *c > 0.0);
            assert!(
                (c - moving).abs() < 0.03 * moving,
                "the standing energy leaked in: {c} vs {moving}"
            );
        }
        let with_speed_column = battery_log(
            30.0,
            |t| if (10.0..20.0).contains(&t) { 5.0 } else { 24.0 },
            Some(0.1),
        );
        let none = cot(&trajectory, &with_speed_column, &PathCotParams::default());
        assert!(
            none.cot.iter().all(Option::is_none),
            "every logged speed is under 0.4 m/s"
        );
    }

    #[test]
    fn a_power_log_not_covering_the_trajectory_is_an_error_naming_it() {
        let trajectory = straight_drive(20.0, 0.08, |_| 0.8);
        let power = battery_log(12.0, |_| 30.0, None);
        let err = path_cot(
            &trajectory,
            &power,
            &robot(),
            &PathCotParams::default(),
            &[Mode::drive()],
            Path::new("ds/power.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("ds/power.csv: timestamps: the log covers [0, 12] s but the trajectory spans [0, 20] s"), "{err}");
    }
}
