//! The battery log (`power.csv`): voltage and current, P = V I, the numerator of
//! COT = P / (m g v) (paper eq. 1).

use crate::mode::Mode;
use serde::{Deserialize, Serialize};

/// Required columns of `power.csv`, in order.
pub const POWER_COLUMNS: [&str; 3] = ["timestamp", "voltage_v", "current_a"];
/// Optional columns of `power.csv`.
pub const POWER_OPTIONAL_COLUMNS: [&str; 2] = ["speed_mps", "mode"];

/// One battery sample; also a row of `power.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PowerSample {
    /// Time (s).
    pub timestamp: f64,
    /// Battery voltage (V).
    pub voltage_v: f64,
    /// Battery current (A), positive when drawing power.
    pub current_a: f64,
    /// Speed over ground from wheel odometry (m/s), when logged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
    /// The locomotion mode in force (one of `dataset.toml`'s `[modes] names`), when logged;
    /// absent means the first mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<Mode>,
}

impl PowerSample {
    /// Electrical power drawn, P = V I (W).
    pub fn power_w(&self) -> f64 {
        self.voltage_v * self.current_a
    }
}
