//! Repeated wall-clock measurements behind every `cotnav bench` figure: a figure is the median
//! of several timed runs after untimed warm-up runs, printed with its smallest and largest run,
//! since these machines are noisy.
//!
//! ```
//! use cotnav_data::timing::{repeat, Timing};
//! let (t, last) = repeat(1, 5, || Ok::<_, ()>(2 + 2)).unwrap();
//! assert_eq!((t.runs, last), (5, 4));
//! assert!(t.min_s <= t.median_s && t.median_s <= t.max_s);
//! let fixed = Timing::of(&[0.3, 0.1, 0.2]);
//! assert_eq!(fixed.ms(1.0), "200.0 ms (min 100.0, max 300.0; 3 runs)");
//! ```

use std::time::Instant;

/// Timed runs of a benchmark figure when the user gives none (`--runs`).
pub const RUNS: usize = 5;

/// The spread of one measurement over its timed runs, in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Median run.
    pub median_s: f64,
    /// Fastest run.
    pub min_s: f64,
    /// Slowest run.
    pub max_s: f64,
    /// Number of timed runs.
    pub runs: usize,
}

impl Timing {
    /// The timing of the runs that took `seconds` (not empty); the median of an even count is
    /// the mean of the middle two.
    pub fn of(seconds: &[f64]) -> Timing {
        assert!(!seconds.is_empty(), "a timing needs at least one run");
        let mut sorted = seconds.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
        };
        Timing {
            median_s: median,
            min_s: sorted[0],
            max_s: sorted[n - 1],
            runs: n,
        }
    }

    /// The timing of a measurement made in rounds (not empty), each round timed on its own: the
    /// median of the rounds' medians, the fastest and slowest run of all, every run counted.
    pub fn across(rounds: &[Timing]) -> Timing {
        let medians: Vec<f64> = rounds.iter().map(|t| t.median_s).collect();
        Timing {
            median_s: Timing::of(&medians).median_s,
            min_s: rounds.iter().map(|t| t.min_s).fold(f64::INFINITY, f64::min),
            max_s: rounds.iter().map(|t| t.max_s).fold(0.0, f64::max),
            runs: rounds.iter().map(|t| t.runs).sum(),
        }
    }

    /// The same spread per item of a run of `items` (frames, steps, cells).
    pub fn per(&self, items: f64) -> Timing {
        Timing {
            median_s: self.median_s / items,
            min_s: self.min_s / items,
            max_s: self.max_s / items,
            ..*self
        }
    }

    /// "M ms (min A, max B; N runs)" for a run of `per` items (two decimals below 10 ms, one
    /// above).
    pub fn ms(&self, per: f64) -> String {
        let t = self.per(per);
        let ms = |s: f64| {
            let v = s * 1e3;
            if v < 10.0 {
                format!("{v:.2}")
            } else {
                format!("{v:.1}")
            }
        };
        format!(
            "{} ms (min {}, max {}; {} runs)",
            ms(t.median_s),
            ms(t.min_s),
            ms(t.max_s),
            t.runs
        )
    }

    /// "R UNIT/s (min A, max B; N runs)": the rate of `items` per run (the slowest run gives
    /// the smallest rate).
    pub fn rate(&self, items: f64, unit: &str) -> String {
        format!(
            "{:.2} {unit}/s (min {:.2}, max {:.2}; {} runs)",
            items / self.median_s,
            items / self.max_s,
            items / self.min_s,
            self.runs
        )
    }
}

/// Runs `f` `warmup` times untimed, then `runs` times timed (at least once); returns the
/// timing and the last run's result, or the first error.
pub fn repeat<T, E>(
    warmup: usize,
    runs: usize,
    mut f: impl FnMut() -> Result<T, E>,
) -> Result<(Timing, T), E> {
    for _ in 0..warmup {
        f()?;
    }
    let mut seconds = Vec::with_capacity(runs.max(1));
    let mut last = None;
    for _ in 0..runs.max(1) {
        let started = Instant::now();
        last = Some(f()?);
        seconds.push(started.elapsed().as_secs_f64());
    }
    Ok((Timing::of(&seconds), last.expect("at least one run")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_min_and_max_of_odd_and_even_counts() {
        let t = Timing::of(&[5.0, 1.0, 4.0, 2.0, 3.0]);
        assert_eq!((t.median_s, t.min_s, t.max_s, t.runs), (3.0, 1.0, 5.0, 5));
        assert_eq!(Timing::of(&[4.0, 1.0, 2.0, 3.0]).median_s, 2.5);
        assert_eq!(
            Timing::of(&[2.0, 4.0, 1.0]).rate(8.0, "frames"),
            "4.00 frames/s (min 2.00, max 8.00; 3 runs)"
        );
    }

    #[test]
    fn across_rounds_is_the_median_of_their_medians_with_every_run() {
        let rounds = [
            Timing::of(&[1.0, 2.0, 9.0]),
            Timing::of(&[4.0, 5.0]),
            Timing::of(&[0.5, 3.0, 3.5]),
        ];
        // Round medians 2.0, 4.5 and 3.0: their median is 3.0, where the eight runs pooled
        // would give (3.0 + 3.5) / 2.
        let t = Timing::across(&rounds);
        assert_eq!((t.median_s, t.min_s, t.max_s, t.runs), (3.0, 0.5, 9.0, 8));
        let two = Timing::across(&rounds[..2]);
        assert_eq!((two.median_s, two.runs), (3.25, 5));
    }

    #[test]
    fn repeat_warms_up_then_times_and_stops_at_an_error() {
        let mut calls = 0;
        let (t, last) = repeat(2, 3, || {
            calls += 1;
            Ok::<_, ()>(calls)
        })
        .unwrap();
        assert_eq!((t.runs, last, calls), (3, 5, 5));
        let mut calls = 0;
        let failed = repeat(1, 5, || {
            calls += 1;
            if calls == 3 {
                Err("third")
            } else {
                Ok(())
            }
        });
        assert_eq!((failed, calls), (Err("third"), 3));
    }
}
