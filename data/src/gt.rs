//! The synthetic world's ground truth beside its COT images (`gt/<id>.png`): the surface class
//! per pixel (`gt/class/<id>.png`, 8-bit [`Surface::index`], [`NO_SURFACE`] for sky), whether
//! the sun lights it (`gt/shadow/<id>.png`, [`Sunlight`]), and the true COT of each terrain
//! class, inside the paper's 0.5-2.0 colour scale (Fig. 2, Fig. 4); obstacle materials are
//! non-traversable.

use crate::mode::Mode;
use crate::tables::files;
use std::path::{Path, PathBuf};

/// A surface of the synthetic world: what a pixel sees and, for terrain, what the robot drives on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Surface {
    /// Asphalt road.
    Asphalt,
    /// Concrete footpath.
    Concrete,
    /// Packed dirt.
    Dirt,
    /// Loose gravel.
    Gravel,
    /// Mown grass.
    ShortGrass,
    /// Tall grass.
    TallGrass,
    /// Tree trunks.
    Bark,
    /// Tree crowns and bushes.
    Foliage,
    /// Rocks.
    Rock,
    /// Walls.
    Wall,
    /// Low curbs along paved ground: an obstacle for wheels, a step a crawling robot climbs
    /// (only in worlds with a crawl mode).
    Curb,
}

impl Surface {
    /// Every surface, in index order.
    pub const ALL: [Surface; 11] = [
        Surface::Asphalt,
        Surface::Concrete,
        Surface::Dirt,
        Surface::Gravel,
        Surface::ShortGrass,
        Surface::TallGrass,
        Surface::Bark,
        Surface::Foliage,
        Surface::Rock,
        Surface::Wall,
        Surface::Curb,
    ];

    /// Name used in files (`--textures DIR/<name>.png`, `world/map.json`).
    pub fn name(self) -> &'static str {
        match self {
            Surface::Asphalt => "asphalt",
            Surface::Concrete => "concrete",
            Surface::Dirt => "dirt",
            Surface::Gravel => "gravel",
            Surface::ShortGrass => "short_grass",
            Surface::TallGrass => "tall_grass",
            Surface::Bark => "bark",
            Surface::Foliage => "foliage",
            Surface::Rock => "rock",
            Surface::Wall => "wall",
            Surface::Curb => "curb",
        }
    }

    /// The surface called `name`.
    pub fn from_name(name: &str) -> Option<Surface> {
        Surface::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Index in [`Surface::ALL`], the value of `gt/class/<id>.png` and `world/classes.npy`.
    pub fn index(self) -> u8 {
        Surface::ALL.iter().position(|s| *s == self).unwrap_or(0) as u8
    }

    /// The surface of an index.
    pub fn from_index(index: u8) -> Option<Surface> {
        Surface::ALL.get(index as usize).copied()
    }

    /// True cost of transport of driving on this terrain, `None` for obstacles.
    pub fn terrain_cot(self) -> Option<f64> {
        match self {
            Surface::Asphalt => Some(0.55),
            Surface::Concrete => Some(0.62),
            Surface::Dirt => Some(0.85),
            Surface::Gravel => Some(1.0),
            Surface::ShortGrass => Some(1.2),
            Surface::TallGrass => Some(1.6),
            Surface::Bark | Surface::Foliage | Surface::Rock | Surface::Wall | Surface::Curb => {
                None
            }
        }
    }

    /// The COT a pixel of this surface carries in `gt/`: the terrain's COT, or
    /// `non_traversable_cot` for obstacles.
    pub fn cot(self, non_traversable_cot: f64) -> f64 {
        self.terrain_cot().unwrap_or(non_traversable_cot)
    }
}

/// The folder, relative to the dataset, of the true COT images of `mode` in a dataset of
/// `modes`: `gt/` for the first mode, `gt/modes/<mode>/` for the others.
pub fn gt_dir(mode: &Mode, modes: &[Mode]) -> PathBuf {
    if modes.first() == Some(mode) {
        PathBuf::from(files::GT)
    } else {
        Path::new(files::GT_MODES).join(mode.as_str())
    }
}

/// Value marking "no surface" (sky, or beyond the depth range) in class images.
pub const NO_SURFACE: u8 = 255;

/// Whether direct sunlight reaches the surface a pixel sees: `gt/shadow/` stores the
/// discriminant (0 sky, 1 sun, 2 shadow).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Sunlight {
    /// No surface: the pixel sees the sky.
    Sky = 0,
    /// Lit by the sun.
    Sun = 1,
    /// In a cast shadow, or facing away from the sun.
    Shadow = 2,
}

impl Sunlight {
    /// Every value in `gt/shadow/` order.
    pub const ALL: [Sunlight; 3] = [Sunlight::Sky, Sunlight::Sun, Sunlight::Shadow];

    /// The value of a `gt/shadow/` pixel, if valid.
    pub fn from_index(index: u8) -> Option<Self> {
        Self::ALL.get(index as usize).copied()
    }

    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Sunlight::Sky => "sky",
            Sunlight::Sun => "sun",
            Sunlight::Shadow => "shadow",
        }
    }
}
