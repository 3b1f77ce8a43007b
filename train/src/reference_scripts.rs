//! The reference scripts `cotnav bench` measures against (scripts/reference/: the PyTorch twins
//! of the networks and of a training step, the official implementations' loaders they import,
//! the rosbags writer and Python twin of the ingest benchmark with its lens, and the OpenCV twin
//! of the camera benchmark), built into the binary so that an installed `cotnav` finds them
//! wherever its source tree is, or without one; unpacked into a temporary folder for each use.

use std::path::PathBuf;

/// Every script a benchmark runs or imports, by file name, with its text.
const SCRIPTS: [(&str, &str); 9] = [
    (
        "bench_models.py",
        include_str!("../../scripts/reference/bench_models.py"),
    ),
    (
        "bench_train.py",
        include_str!("../../scripts/reference/bench_train.py"),
    ),
    (
        "official_asymformer.py",
        include_str!("../../scripts/reference/official_asymformer.py"),
    ),
    (
        "official_dformer_cmx.py",
        include_str!("../../scripts/reference/official_dformer_cmx.py"),
    ),
    (
        "torch_devices.py",
        include_str!("../../scripts/reference/torch_devices.py"),
    ),
    (
        "dataset_to_bag.py",
        include_str!("../../scripts/reference/dataset_to_bag.py"),
    ),
    ("lens.py", include_str!("../../scripts/reference/lens.py")),
    (
        "bench_camera.py",
        include_str!("../../scripts/reference/bench_camera.py"),
    ),
    (
        "bench_ingest.py",
        include_str!("../../scripts/reference/bench_ingest.py"),
    ),
];

/// The reference scripts written out side by side (so one imports another), removed when
/// dropped.
#[derive(Debug)]
pub struct ReferenceScripts {
    dir: tempfile::TempDir,
}

impl ReferenceScripts {
    /// Writes every script into a new temporary folder.
    pub fn unpack() -> std::io::Result<Self> {
        let dir = tempfile::Builder::new()
            .prefix("cotnav-reference-")
            .tempdir()?;
        for (name, text) in SCRIPTS {
            std::fs::write(dir.path().join(name), text)?;
        }
        Ok(ReferenceScripts { dir })
    }

    /// The path of the script called `name`; `None` if no benchmark uses a script of that name.
    pub fn script(&self, name: &str) -> Option<PathBuf> {
        SCRIPTS
            .iter()
            .any(|(known, _)| *known == name)
            .then(|| self.dir.path().join(name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unpacked_scripts_are_the_source_tree_s_byte_for_byte() {
        let scripts = ReferenceScripts::unpack().unwrap();
        let source = std::env::var_os("CARGO_MANIFEST_DIR")
            .map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
            .join("../scripts/reference");
        for (name, _) in SCRIPTS {
            let unpacked = std::fs::read(scripts.script(name).unwrap()).unwrap();
            assert_eq!(
                unpacked,
                std::fs::read(source.join(name)).unwrap(),
                "{name}"
            );
        }
        assert_eq!(scripts.script("no_such_script.py"), None);
        let dir = scripts.dir.path().to_path_buf();
        drop(scripts);
        assert!(!dir.exists());
    }
}
