//! Shared fixtures of the unit tests: the M4-like robot, straight drives and battery logs.

use cotnav_data::pose::Pose;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::Robot;
use cotnav_data::trajectory::TrajectorySample;
use nalgebra::{UnitQuaternion, Vector3};

/// The M4-like robot of the synthetic world (3 kg, 0.34 x 0.70 x 0.33 m).
pub fn robot() -> Robot {
    Robot {
        mass_kg: 3.0,
        width_m: 0.34,
        length_m: 0.7,
        height_m: 0.33,
        base_height_m: 0.08,
    }
}

/// A drive along +x on flat ground for `seconds`, base `base_height_m` up, at `speed(t)`,
/// sampled at 30 Hz from t = 0.
pub fn straight_drive(
    seconds: f64,
    base_height_m: f64,
    speed: impl Fn(f64) -> f64,
) -> Vec<TrajectorySample> {
    let mut x = 0.0;
    (0..=(seconds * 30.0) as usize)
        .map(|i| {
            let t = i as f64 / 30.0;
            if i > 0 {
                x += speed(t) / 30.0;
            }
            TrajectorySample {
                timestamp: t,
                world_t_base: Pose::new(
                    Vector3::new(x, 0.0, base_height_m),
                    UnitQuaternion::identity(),
                ),
            }
        })
        .collect()
}

/// A 50 Hz battery log at 16 V drawing `power(t)` watts, with `speed` logged if given.
pub fn battery_log(
    seconds: f64,
    power: impl Fn(f64) -> f64,
    speed: Option<f64>,
) -> Vec<PowerSample> {
    (0..=(seconds * 50.0) as usize)
        .map(|i| {
            let t = i as f64 / 50.0;
            PowerSample {
                timestamp: t,
                voltage_v: 16.0,
                current_a: power(t) / 16.0,
                speed_mps: speed,
                mode: None,
            }
        })
        .collect()
}
