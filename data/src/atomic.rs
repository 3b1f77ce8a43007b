//! Atomic outputs: a file or a folder is written under a temporary name and renamed into place,
//! so a killed run leaves either the old output or the new one, never a half-written one.

use crate::error::{DataError, Result};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temporary_sibling(path);
    let result = (|| {
        let mut file = fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        DataError::io(path, e)
    })
}

/// A folder being written under a temporary name beside its final path; [`StagedDir::commit`]
/// renames it into place, and dropping it uncommitted removes it.
#[derive(Debug)]
pub struct StagedDir {
    staging: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Creates the temporary folder for `target`. Fails if `target` exists and `replace` is false.
    pub fn create(target: &Path, replace: bool) -> Result<Self> {
        if target.exists() && !replace {
            return Err(DataError::format(
                target,
                "output folder",
                "already exists; choose another folder or pass --force to replace it",
            ));
        }
        let staging = temporary_sibling(target);
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| DataError::io(&staging, e))?;
        }
        fs::create_dir_all(&staging).map_err(|e| DataError::io(&staging, e))?;
        Ok(StagedDir {
            staging,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Moves the finished folder to its final path, replacing an older one only after the new one
    /// is complete.
    pub fn commit(mut self) -> Result<PathBuf> {
        let backup = self.target.with_extension("old-cotnav");
        if self.target.exists() {
            if backup.exists() {
                fs::remove_dir_all(&backup).map_err(|e| DataError::io(&backup, e))?;
            }
            fs::rename(&self.target, &backup).map_err(|e| DataError::io(&self.target, e))?;
        }
        fs::rename(&self.staging, &self.target).map_err(|e| DataError::io(&self.target, e))?;
        if backup.exists() {
            fs::remove_dir_all(&backup).map_err(|e| DataError::io(&backup, e))?;
        }
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}
