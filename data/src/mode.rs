//! Locomotion modes (the paper's M4 drives, crawls, segways and flies): the name a robot gives
//! each of its ground modes, the key of its per-mode COT (labels, network outputs, map layers,
//! planning).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A locomotion mode's name: lowercase ASCII letters, digits and `_`, starting with a letter
/// (it names files such as `cot_<mode>.npy`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Mode(String);

impl Mode {
    /// The mode every single-mode dataset is in.
    pub fn drive() -> Mode {
        Mode("drive".into())
    }

    /// Its name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl FromStr for Mode {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let mut chars = name.chars();
        let valid = chars.next().is_some_and(|c| c.is_ascii_lowercase())
            && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if valid {
            Ok(Mode(name.to_string()))
        } else {
            Err(format!(
                "mode `{name}`: expected a name of lowercase letters, digits and _ starting with a letter (e.g. drive, crawl)"
            ))
        }
    }
}

impl TryFrom<String> for Mode {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        name.parse()
    }
}

impl From<Mode> for String {
    fn from(mode: Mode) -> String {
        mode.0
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Modes from a comma-separated list (`drive,crawl`), each once.
pub fn parse_modes(list: &str) -> Result<Vec<Mode>, String> {
    let modes: Vec<Mode> = list
        .split(',')
        .map(|m| m.trim().parse())
        .collect::<Result<_, _>>()?;
    for (i, mode) in modes.iter().enumerate() {
        if modes[..i].contains(mode) {
            return Err(format!("mode `{mode}` is listed twice in `{list}`"));
        }
    }
    Ok(modes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_names_are_checked_and_listed_once() {
        assert_eq!(parse_modes("drive, crawl").unwrap().len(), 2);
        assert!(parse_modes("drive,drive").unwrap_err().contains("twice"));
        for bad in ["", "Drive", "2wheel", "crawl-low", "a b"] {
            assert!(bad.parse::<Mode>().is_err(), "{bad}");
        }
        let json = serde_json::to_string(&Mode::drive()).unwrap();
        assert_eq!(json, "\"drive\"");
        assert!(serde_json::from_str::<Mode>("\"Fly\"").is_err());
    }
}
