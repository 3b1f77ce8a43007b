//! The locomotion mode of each battery sample of an ingested recording: from a mode topic
//! (`--mode-topic`, std_msgs/String or UInt8 read through `--mode-names`) or a power CSV's
//! `mode` column, and the `[modes]` table of `dataset.toml` they make.

use cotnav_data::error::{DataError, Result};
use cotnav_data::mode::Mode;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::ModesInfo;
use std::path::Path;

/// The `[modes]` table of a recording in `names` (none, or `drive` alone: the single-mode
/// default, not written).
pub fn modes_info(names: &[Mode]) -> ModesInfo {
    if names.is_empty() || names == [Mode::drive()] {
        ModesInfo::default()
    } else {
        ModesInfo {
            names: names.to_vec(),
            ..ModesInfo::default()
        }
    }
}

/// Refuses a power sample (of `file`, `lines[i]` the line of `power[i]`) whose mode is not
/// one of `names` (empty: the single mode `drive`), naming the line.
pub fn check_power_modes(
    power: &[PowerSample],
    lines: &[u64],
    names: &[Mode],
    file: &Path,
) -> Result<()> {
    let single = [Mode::drive()];
    let names = if names.is_empty() { &single[..] } else { names };
    for (p, line) in power.iter().zip(lines) {
        if let Some(mode) = p.mode.as_ref().filter(|m| !names.contains(m)) {
            return Err(DataError::format(
                file,
                format!("line {line}, column mode"),
                format!(
                    "`{mode}` is not one of the modes ({}); list the robot's modes with --mode-names",
                    join(names)
                ),
            ));
        }
    }
    Ok(())
}

/// Sets each sample's mode to the one in force at its time: the last of `changes` (time, index
/// into `names`, sorted by time) at or before it, the first mode before any.
pub fn apply_mode_changes(power: &mut [PowerSample], changes: &[(f64, usize)], names: &[Mode]) {
    for p in power {
        let i = changes.partition_point(|c| c.0 <= p.timestamp);
        let index = i.checked_sub(1).map_or(0, |j| changes[j].1);
        p.mode = Some(names[index].clone());
    }
}

/// The names of `modes`, comma-separated.
pub fn join(modes: &[Mode]) -> String {
    modes
        .iter()
        .map(Mode::as_str)
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64) -> PowerSample {
        PowerSample {
            timestamp: t,
            voltage_v: 16.0,
            current_a: 1.0,
            speed_mps: None,
            mode: None,
        }
    }

    #[test]
    fn each_sample_takes_the_mode_last_announced_and_the_first_before_any() {
        let names = cotnav_data::mode::parse_modes("drive,crawl").unwrap();
        let mut power: Vec<PowerSample> = [0.5, 1.0, 1.5, 3.0, 4.5].map(sample).to_vec();
        apply_mode_changes(&mut power, &[(1.0, 1), (3.5, 0)], &names);
        let got: Vec<&str> = power
            .iter()
            .map(|p| p.mode.as_ref().unwrap().as_str())
            .collect();
        assert_eq!(got, ["drive", "crawl", "crawl", "crawl", "drive"]);
        assert_eq!(modes_info(&names).names, names);
        assert!(modes_info(&[Mode::drive()]).is_single() && modes_info(&[]).is_single());
        let err = check_power_modes(&power, &[2, 3, 4, 5, 6], &names[..1], Path::new("p.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("p.csv") && err.contains("line 3") && err.contains("`crawl`"),
            "{err}"
        );
        assert!(check_power_modes(&power, &[2, 3, 4, 5, 6], &names, Path::new("p.csv")).is_ok());
    }
}
