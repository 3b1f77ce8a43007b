//! The physical power model of the synthetic robot: P = COT_true(terrain under the footprint)
//! · m g v (paper eq. 1 read backwards), with correlated multiplicative noise, occasional slip
//! spikes, and a battery whose voltage falls and sags under load.

use super::drive::Drive;
use super::locomotion::{Locomotion, ModeSchedule};
use super::terrain::Terrain;
use cotnav_data::power::PowerSample;
use cotnav_data::spec::Robot;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Parameters of the battery log.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerParams {
    /// Sample rate.
    pub hz: f64,
    /// Standard deviation of the multiplicative noise on P.
    pub noise_sigma: f64,
    /// Correlation time of that noise.
    pub noise_correlation_s: f64,
    /// Mean rate of slip spikes.
    pub spike_rate_hz: f64,
    /// Power factor during a spike.
    pub spike_gain: f64,
    /// Spike duration.
    pub spike_duration_s: f64,
    /// Open-circuit voltage at departure.
    pub full_voltage_v: f64,
    /// Open-circuit voltage drop per second of driving.
    pub voltage_drop_vps: f64,
    /// Internal resistance (voltage sag under load).
    pub internal_resistance_ohm: f64,
    /// Speed added to the commanded speed's noise, logged in `speed_mps`.
    pub speed_noise_mps: f64,
}

impl Default for PowerParams {
    fn default() -> Self {
        PowerParams {
            hz: 50.0,
            noise_sigma: 0.06,
            noise_correlation_s: 0.2,
            spike_rate_hz: 0.03,
            spike_gain: 1.8,
            spike_duration_s: 0.3,
            full_voltage_v: 16.6,
            voltage_drop_vps: 0.0008,
            internal_resistance_ohm: 0.04,
            speed_noise_mps: 0.01,
        }
    }
}

/// Mean true COT in `mode` of the terrain under the robot's footprint at (x, y) heading `yaw`
/// (a 3 x 5 grid of points over width x length).
pub fn footprint_cot(
    terrain: &Terrain,
    robot: &Robot,
    mode: Locomotion,
    x: f64,
    y: f64,
    yaw: f64,
    non_traversable_cot: f64,
) -> f64 {
    let (s, c) = yaw.sin_cos();
    let mut sum = 0.0;
    let mut n = 0.0;
    for i in 0..5 {
        let along = (i as f64 / 4.0 - 0.5) * robot.length_m;
        for j in 0..3 {
            let across = (j as f64 / 2.0 - 0.5) * robot.width_m;
            let (px, py) = (x + along * c - across * s, y + along * s + across * c);
            sum += mode.cot(terrain.surface_at(px, py), non_traversable_cot);
            n += 1.0;
        }
    }
    sum / n
}

/// The battery log of `drive` over its whole duration, each sample in the mode `schedule` puts
/// in force where the robot is (named in the log when the drive has several modes).
pub fn battery_log(
    rng: &mut impl Rng,
    drive: &Drive,
    schedule: &ModeSchedule,
    terrain: &Terrain,
    robot: &Robot,
    params: &PowerParams,
    non_traversable_cot: f64,
) -> Vec<PowerSample> {
    let dt = 1.0 / params.hz;
    let rho = (-dt / params.noise_correlation_s).exp();
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let mut noise = 0.0;
    let mut spike_left = 0.0;
    drive
        .sample_times(params.hz)
        .into_iter()
        .map(|t| {
            let s = drive.arc_at(t);
            let v = drive.speed_at(t);
            let [x, y] = drive.route.position(s);
            let mode = schedule.at(s);
            let cot = footprint_cot(
                terrain,
                robot,
                mode,
                x,
                y,
                drive.route.heading(s),
                non_traversable_cot,
            );
            noise = rho * noise + params.noise_sigma * (1.0 - rho * rho).sqrt() * unit.sample(rng);
            if spike_left <= 0.0 && v > 0.0 && rng.random_bool((params.spike_rate_hz * dt).min(1.0))
            {
                spike_left = params.spike_duration_s;
            }
            let spike = if spike_left > 0.0 {
                spike_left -= dt;
                params.spike_gain
            } else {
                1.0
            };
            let power = (cot * robot.weight_n() * v * (1.0 + noise) * spike).max(0.0);
            let open_circuit =
                params.full_voltage_v - params.voltage_drop_vps * (t - drive.start_time);
            let current = power / open_circuit;
            let voltage = open_circuit - params.internal_resistance_ohm * current;
            let speed = (v + params.speed_noise_mps * unit.sample(rng)).max(0.0);
            PowerSample {
                timestamp: t,
                voltage_v: round_to(voltage, 4),
                current_a: round_to(power / voltage, 5),
                speed_mps: Some(round_to(speed, 4)),
                mode: schedule.is_multimodal().then(|| mode.mode()),
            }
        })
        .collect()
}

fn round_to(value: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (value * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::route::Route;
    use crate::terrain::{Grid, Layout, Relief};
    use crate::{Preset, SynthConfig};
    use cotnav_data::gt::Surface;
    use cotnav_data::Robot;
    use rand::SeedableRng;

    /// The M4-like robot of the synthetic world.
    fn robot() -> Robot {
        SynthConfig::preset(Preset::Tiny, 1).robot
    }

    /// The battery log of a straight drive of `length_m` over flat `surface` with `schedule`.
    fn straight_log(
        surface: Surface,
        length_m: f64,
        schedule: &ModeSchedule,
        seed: u64,
    ) -> (Drive, Vec<PowerSample>) {
        let terrain = Terrain::new(
            Relief::flat(),
            Layout::uniform(surface),
            Grid::covering([-10.0, -10.0], [length_m + 10.0, 10.0], 0.5),
        );
        let drive = Drive {
            route: Route::from_polyline(vec![[0.0, 0.0], [length_m, 0.0]]),
            speed_mps: 0.8,
            accel_mps2: 0.8,
            start_time: 100.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let log = battery_log(
            &mut rng,
            &drive,
            schedule,
            &terrain,
            &robot(),
            &PowerParams::default(),
            2.0,
        );
        (drive, log)
    }

    /// COT = E / (m g d) of a straight 60 m drive on one terrain in `mode`, from the logged V
    /// and I.
    fn logged_cot(surface: Surface, seed: u64, mode: Locomotion) -> f64 {
        let schedule = ModeSchedule {
            modes: vec![mode],
            ..ModeSchedule::default()
        };
        let (drive, log) = straight_log(surface, 60.0, &schedule, seed);
        let energy_j: f64 = log
            .windows(2)
            .map(|w| w[0].power_w() * (w[1].timestamp - w[0].timestamp))
            .sum();
        energy_j / (robot().weight_n() * drive.route.length_m())
    }

    #[test]
    fn the_power_log_reproduces_the_true_cot_of_a_straight_drive_within_5_percent() {
        for (surface, seed) in [
            (Surface::Asphalt, 1),
            (Surface::Gravel, 2),
            (Surface::TallGrass, 3),
        ] {
            for mode in [Locomotion::Drive, Locomotion::Crawl] {
                let truth = mode.terrain_cot(surface).unwrap();
                let cot = logged_cot(surface, seed, mode);
                assert!(
                    ((cot - truth) / truth).abs() < 0.05,
                    "{surface:?} {mode:?}: logged COT {cot}, true {truth}"
                );
            }
        }
    }

    #[test]
    fn a_multimodal_log_names_the_mode_of_each_leg() {
        let schedule = ModeSchedule {
            modes: vec![Locomotion::Drive, Locomotion::Crawl],
            leg_m: 25.0,
            ..ModeSchedule::default()
        };
        let (_, log) = straight_log(Surface::TallGrass, 40.0, &schedule, 9);
        let (drive_mode, crawl_mode) = (Locomotion::Drive.mode(), Locomotion::Crawl.mode());
        let mean_power = |m: &cotnav_data::mode::Mode| {
            let cruising: Vec<f64> = log
                .iter()
                .filter(|p| p.mode.as_ref() == Some(m) && p.speed_mps.unwrap() > 0.75)
                .map(|p| p.power_w())
                .collect();
            cruising.iter().sum::<f64>() / cruising.len() as f64
        };
        assert_eq!(log[0].mode.as_ref(), Some(&drive_mode));
        assert_eq!(log.last().unwrap().mode.as_ref(), Some(&crawl_mode));
        // Same speed, tall grass: the power ratio is the COT ratio, 1.60 / 1.10.
        let ratio = mean_power(&drive_mode) / mean_power(&crawl_mode);
        assert!((ratio - 1.6 / 1.1).abs() < 0.08, "{ratio}");
    }

    #[test]
    fn the_log_is_50_hz_with_falling_voltage() {
        let (drive, log) = straight_log(Surface::Dirt, 20.0, &ModeSchedule::default(), 5);
        assert!((log[1].timestamp - log[0].timestamp - 0.02).abs() < 1e-12);
        assert_eq!(log.len(), (drive.duration_s() * 50.0) as usize + 1);
        assert!(log.last().unwrap().voltage_v < log[0].voltage_v);
        assert!(log
            .iter()
            .all(|s| s.current_a >= 0.0 && s.voltage_v.is_finite()));
    }
}
