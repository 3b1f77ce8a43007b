//! The synthetic robot's locomotion modes (the paper's M4 drives and crawls): the true COT of
//! each terrain in each mode, which obstacles each mode can cross, and the legs of the route
//! driven in each mode.

use cotnav_data::gt::Surface;
use cotnav_data::mode::Mode;
use cotnav_data::names::UnknownName;

/// A ground mode the synthetic robot can move in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Locomotion {
    /// Rolling on its four wheels: cheap on hard ground, dear where the wheels sink or plough.
    Drive,
    /// Walking on its wheel-legs: dearer on hard ground, nearly as cheap on soft ground, and able
    /// to step over low curbs.
    Crawl,
}

impl Locomotion {
    /// The mode's name in `dataset.toml`, `power.csv` and the `cot_<mode>.npy` files.
    pub fn mode(self) -> Mode {
        match self {
            Locomotion::Drive => Mode::drive(),
            Locomotion::Crawl => "crawl".parse().expect("a valid mode name"),
        }
    }

    /// The locomotion of a mode name.
    pub fn from_mode(mode: &Mode) -> Result<Self, UnknownName> {
        match mode.as_str() {
            "drive" => Ok(Locomotion::Drive),
            "crawl" => Ok(Locomotion::Crawl),
            other => Err(UnknownName {
                what: "synthetic mode",
                given: other.into(),
                expected: "drive or crawl",
            }),
        }
    }

    /// The true COT of moving over `surface` in this mode, `None` where the mode cannot cross it.
    ///
    /// Driving is the world's existing table ([`Surface::terrain_cot`]). Crawling lifts the body
    /// and swings the legs every stride, so it pays a higher base cost on hard ground (asphalt
    /// 0.90 against 0.55 rolling); but its feet press a small area straight down instead of
    /// rolling a wheel that sinks, ploughs stems and slips, so its COT grows little with the
    /// softness of the ground: about the same as driving on dirt and gravel, clearly lower on
    /// short grass (1.05 against 1.20) and much lower on tall grass (1.10 against 1.60). The ranking
    /// therefore flips between paved ground and grass. A curb is a 15 cm step that a leg climbs
    /// at some extra cost (1.30) and a wheel cannot ([`Locomotion::climb_m`]); every other
    /// obstacle is taller than either mode can cross.
    pub fn terrain_cot(self, surface: Surface) -> Option<f64> {
        match self {
            Locomotion::Drive => surface.terrain_cot(),
            Locomotion::Crawl => match surface {
                Surface::Asphalt => Some(0.90),
                Surface::Concrete => Some(0.92),
                Surface::Dirt => Some(0.88),
                Surface::Gravel => Some(0.97),
                Surface::ShortGrass => Some(1.05),
                Surface::TallGrass => Some(1.10),
                Surface::Curb => Some(1.30),
                Surface::Bark | Surface::Foliage | Surface::Rock | Surface::Wall => None,
            },
        }
    }

    /// Height of the tallest step the mode crosses (`[modes.climb_m]`): a wheel of the M4-like
    /// robot rolls over 10 cm; a leg steps onto 20 cm (above a curb's 15 cm).
    pub fn climb_m(self) -> f64 {
        match self {
            Locomotion::Drive => 0.12,
            Locomotion::Crawl => 0.25,
        }
    }

    /// The COT a pixel or cell of `surface` carries for this mode: its terrain COT, or
    /// `non_traversable_cot` where the mode cannot cross it.
    pub fn cot(self, surface: Surface, non_traversable_cot: f64) -> f64 {
        self.terrain_cot(surface).unwrap_or(non_traversable_cot)
    }
}

/// The modes of a synthetic drive and where each is in force: the route is cut into legs of
/// `leg_m` metres taken in turn by the modes, starting with the first.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSchedule {
    /// The modes, the first being the dataset's first (`[modes] names`).
    pub modes: Vec<Locomotion>,
    /// Length of each leg of the route.
    pub leg_m: f64,
    /// Energy of a switch between modes over m g, in COT·metres (`[modes] switch_energy_m`):
    /// the synthetic robot folds or unfolds its legs in about two metres' worth of driving.
    pub switch_energy_m: f64,
}

impl Default for ModeSchedule {
    fn default() -> Self {
        ModeSchedule {
            modes: vec![Locomotion::Drive],
            leg_m: 12.0,
            switch_energy_m: 2.0,
        }
    }
}

impl ModeSchedule {
    /// Whether the drive is in more than one mode.
    pub fn is_multimodal(&self) -> bool {
        self.modes.len() > 1
    }

    /// The mode in force at arc length `s` of the route.
    pub fn at(&self, s: f64) -> Locomotion {
        let leg = (s.max(0.0) / self.leg_m).floor() as usize;
        self.modes[leg % self.modes.len()]
    }

    /// Whether the schedule can cross obstacles of `surface` in some mode (the world then
    /// holds them: curbs only exist where a mode climbs them).
    pub fn climbs(&self, surface: Surface) -> bool {
        self.modes
            .iter()
            .any(|m| surface.terrain_cot().is_none() && m.terrain_cot(surface).is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ranking_flips_between_paved_ground_and_grass() {
        let better = |s| {
            Locomotion::Crawl.terrain_cot(s).unwrap() < Locomotion::Drive.terrain_cot(s).unwrap()
        };
        assert!(!better(Surface::Asphalt) && !better(Surface::Concrete));
        assert!(better(Surface::TallGrass) && better(Surface::ShortGrass));
        assert_eq!(Locomotion::Drive.terrain_cot(Surface::Curb), None);
        assert_eq!(Locomotion::Crawl.cot(Surface::Curb, 2.0), 1.3);
        assert_eq!(Locomotion::Crawl.cot(Surface::Rock, 2.0), 2.0);
    }

    #[test]
    fn legs_take_the_modes_in_turn_and_names_round_trip() {
        let schedule = ModeSchedule {
            modes: vec![Locomotion::Drive, Locomotion::Crawl],
            leg_m: 10.0,
            ..ModeSchedule::default()
        };
        let legs: Vec<_> = [0.0, 9.9, 10.0, 19.9, 20.0, 35.0]
            .map(|s| schedule.at(s))
            .to_vec();
        use Locomotion::{Crawl, Drive};
        assert_eq!(legs, [Drive, Drive, Crawl, Crawl, Drive, Crawl]);
        assert!(schedule.climbs(Surface::Curb) && !schedule.climbs(Surface::Rock));
        assert!(!ModeSchedule::default().climbs(Surface::Curb));
        for l in [Drive, Crawl] {
            assert_eq!(Locomotion::from_mode(&l.mode()).unwrap(), l);
        }
        let err = Locomotion::from_mode(&"swim".parse().unwrap()).unwrap_err();
        assert!(err.to_string().contains("drive or crawl"), "{err}");
    }
}
