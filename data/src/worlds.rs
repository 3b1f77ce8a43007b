//! Synthetic worlds on request: what training asks for when a config names no recorded dataset
//! (the embedded demo world) and what the evaluation suite trains on. The world generator
//! (`cotnav-synth`) implements [`WorldSource`]; training and the suite take one as an argument,
//! so they read dataset v1 and never depend on how a world is made.

use std::path::{Path, PathBuf};

/// Where a world's surfaces get their look.
#[derive(Debug, Clone, PartialEq)]
pub enum WorldLook {
    /// The built-in procedural textures of the world's seed.
    Procedural,
    /// Variant texture set `n` of the generator: the same surfaces with other colours and grain.
    Variant(u64),
    /// A folder of the user's `<surface>.png` textures.
    Folder(PathBuf),
}

impl WorldLook {
    /// A short name for folder names and tables.
    pub fn label(&self) -> String {
        match self {
            WorldLook::Procedural => "procedural".into(),
            WorldLook::Variant(n) => format!("variant-{n}"),
            WorldLook::Folder(dir) => format!(
                "textures-{}",
                dir.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            ),
        }
    }
}

/// One synthetic world: a size preset by name (`tiny`, `demo`, `paper`), the seed of its
/// layout, drive, lighting and sensor noise, and its look.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldRequest {
    /// Size preset (the config key `data.synthetic_preset` names it).
    pub preset: String,
    /// Seed of every random choice of the world.
    pub seed: u64,
    /// Its look.
    pub look: WorldLook,
}

/// Why a world could not be made (a bad preset name, or the generator's own error).
pub type WorldError = Box<dyn std::error::Error + Send + Sync>;

/// Something that writes synthetic worlds as dataset v1.
pub trait WorldSource: Sync {
    /// Writes the world of `request` to `out` (a folder that does not hold a dataset yet),
    /// keeping any generated textures under `scratch`.
    fn write_world(
        &self,
        request: &WorldRequest,
        out: &Path,
        scratch: &Path,
    ) -> Result<(), WorldError>;
}
