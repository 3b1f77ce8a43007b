//! Atomic outputs: a file or a folder is written under a temporary name and renamed into place,
//! so a killed run leaves either the old output or the new one, never a half-written one.
//!
//! One policy for existing outputs in every command: an existing output is refused unless the
//! user passes `--force` ([`Existing::Replace`]), and even then only an output that cotnav wrote
//! is replaced: a folder holding the [`MARKER`] file that every staged folder gets, or a file
//! the caller recognises as its own. The replacement is one rename (on Linux an atomic
//! exchange of the two folders), so a killed run leaves the old output or the new one.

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

/// The file every output folder of cotnav holds: its presence is what lets `--force` replace the
/// folder. It names the command that wrote it.
pub const MARKER: &str = ".cotnav-output";

/// What to do with an output that already exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse to write (the default of every command).
    Refuse,
    /// Replace it if cotnav wrote it (`--force`).
    Replace,
}

impl Existing {
    /// [`Existing::Replace`] with `force`, else [`Existing::Refuse`].
    pub fn from_force(force: bool) -> Self {
        if force {
            Existing::Replace
        } else {
            Existing::Refuse
        }
    }
}

/// What is at `target`, if anything; an error if something is and `existing` refuses it.
fn existing_output(target: &Path, existing: Existing) -> Result<Option<fs::Metadata>> {
    let Ok(meta) = fs::symlink_metadata(target) else {
        return Ok(None);
    };
    if existing == Existing::Refuse {
        return Err(DataError::format(
            target,
            "output",
            "already exists; choose another path, or pass --force to replace it",
        ));
    }
    Ok(Some(meta))
}

/// Checks that the output folder `target` may be written under `existing`: it does not exist,
/// or it is a folder holding [`MARKER`] and `existing` is [`Existing::Replace`].
pub fn check_output_folder(target: &Path, existing: Existing) -> Result<()> {
    let Some(meta) = existing_output(target, existing)? else {
        return Ok(());
    };
    if !meta.is_dir() {
        return Err(DataError::format(
            target,
            "output",
            "is a file, not an output folder of cotnav; refusing to replace it even with --force",
        ));
    }
    if !target.join(MARKER).is_file() {
        return Err(DataError::format(
            target,
            "output",
            format!(
                "was not written by cotnav (no {MARKER} in it); refusing to replace it even with --force"
            ),
        ));
    }
    Ok(())
}

/// Checks that the output file `target` may be written under `existing`: it does not exist, or
/// `existing` is [`Existing::Replace`] and `ours(bytes)` recognises its content as cotnav's.
pub fn check_output_file(
    target: &Path,
    existing: Existing,
    what: &str,
    ours: impl Fn(&[u8]) -> bool,
) -> Result<()> {
    let Some(meta) = existing_output(target, existing)? else {
        return Ok(());
    };
    let bytes = if meta.is_file() {
        fs::read(target).map_err(|e| DataError::io(target, e))?
    } else {
        Vec::new()
    };
    if !meta.is_file() || !ours(&bytes) {
        return Err(DataError::format(
            target,
            "output",
            format!("is not {what} written by cotnav; refusing to replace it even with --force"),
        ));
    }
    Ok(())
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
    /// Creates the temporary folder for `target`, with the [`MARKER`] naming `command`, after
    /// [`check_output_folder`] allowed `target` under `existing`.
    pub fn create(target: &Path, existing: Existing, command: &str) -> Result<Self> {
        check_output_folder(target, existing)?;
        let staging = temporary_sibling(target);
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| DataError::io(&staging, e))?;
        }
        fs::create_dir_all(&staging).map_err(|e| DataError::io(&staging, e))?;
        let marker = staging.join(MARKER);
        fs::write(&marker, format!("{command}\n")).map_err(|e| DataError::io(&marker, e))?;
        Ok(StagedDir {
            staging,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    /// A staged copy of the output folder `target` that cotnav wrote (it holds [`MARKER`]), to
    /// add files to or replace some of them and commit with the rest as one step: every file
    /// of `target` but those named in `replaced` is hard-linked into the temporary folder
    /// (copied where the file system cannot link), so the old files are never written to.
    pub fn update(target: &Path, replaced: &[&str]) -> Result<Self> {
        check_output_folder(target, Existing::Replace)?;
        let staging = temporary_sibling(target);
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| DataError::io(&staging, e))?;
        }
        let staged = StagedDir {
            staging,
            target: target.to_path_buf(),
            committed: false,
        };
        link_tree(target, &staged.staging, replaced)?;
        Ok(staged)
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The final path the folder is committed to.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished folder to its final path. An older folder there is replaced in one
    /// step: exchanged with the new one (Linux `renameat2(RENAME_EXCHANGE)`), then removed from
    /// the temporary name; elsewhere it is renamed aside first.
    pub fn commit(mut self) -> Result<PathBuf> {
        if fs::symlink_metadata(&self.target).is_err() {
            fs::rename(&self.staging, &self.target).map_err(|e| DataError::io(&self.target, e))?;
        } else if exchange(&self.staging, &self.target).is_ok() {
            fs::remove_dir_all(&self.staging).map_err(|e| DataError::io(&self.staging, e))?;
        } else {
            let backup = self.target.with_extension("old-cotnav");
            if backup.exists() {
                fs::remove_dir_all(&backup).map_err(|e| DataError::io(&backup, e))?;
            }
            fs::rename(&self.target, &backup).map_err(|e| DataError::io(&self.target, e))?;
            fs::rename(&self.staging, &self.target).map_err(|e| DataError::io(&self.target, e))?;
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

/// Hard-links (or copies) every file under `from` into `to`, but the top-level files named in
/// `skipped`.
fn link_tree(from: &Path, to: &Path, skipped: &[&str]) -> Result<()> {
    fs::create_dir_all(to).map_err(|e| DataError::io(to, e))?;
    for entry in fs::read_dir(from).map_err(|e| DataError::io(from, e))? {
        let entry = entry.map_err(|e| DataError::io(from, e))?;
        let (source, name) = (entry.path(), entry.file_name());
        let dest = to.join(&name);
        if source.is_dir() {
            link_tree(&source, &dest, &[])?;
        } else if !skipped.iter().any(|s| name == *s) && fs::hard_link(&source, &dest).is_err() {
            fs::copy(&source, &dest).map_err(|e| DataError::io(&source, e))?;
        }
    }
    Ok(())
}

/// Swaps the two paths in one system call.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        std::ffi::CString::new(p.as_os_str().as_bytes())
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))
    };
    let (a, b) = (c(a)?, c(b)?);
    // SAFETY: both are valid NUL-terminated paths that live across the call.
    let done = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if done == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Without an exchange call, [`StagedDir::commit`] renames the old folder aside first.
#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "no atomic exchange",
    ))
}

fn temporary_sibling(path: &Path) -> PathBuf {
    remove_abandoned_siblings(path);
    path.with_file_name(format!(".{}.tmp-{}", output_name(path), std::process::id()))
}

fn output_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into())
}

/// Removes the temporary files and folders of `path` that killed runs left (`.NAME.tmp-PID`
/// whose process is gone), so a rerun after a kill leaves nothing behind. Best effort: Linux only, where
/// `/proc/PID` tells whether a process lives.
fn remove_abandoned_siblings(path: &Path) {
    if !cfg!(target_os = "linux") {
        return;
    }
    let prefix = format!(".{}.tmp-", output_name(path));
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = match entry.file_type() {
                Ok(t) if t.is_dir() => fs::remove_dir_all(entry.path()),
                _ => fs::remove_file(entry.path()),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(target: &Path, existing: Existing, content: &str) -> Result<PathBuf> {
        let staged = StagedDir::create(target, existing, "test")?;
        fs::write(staged.path().join("a.txt"), content).unwrap();
        staged.commit()
    }

    #[test]
    fn a_killed_runs_temporary_folder_goes_at_the_next_write() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        // PID 0 is never a process of /proc.
        let dead = dir.path().join(".out.tmp-0");
        fs::create_dir(&dead).unwrap();
        stage(&out, Existing::Refuse, "first").unwrap();
        assert!(!dead.exists());
        let file = dir.path().join("f.txt");
        let half = dir.path().join(".f.txt.tmp-0");
        fs::write(&half, "half").unwrap();
        write_file_atomic(&file, b"whole").unwrap();
        assert!(!half.exists());
        let other = dir.path().join(".other.tmp-0");
        fs::create_dir(&other).unwrap();
        stage(&out, Existing::Replace, "second").unwrap();
        assert!(
            other.exists(),
            "another output's folder is not ours to remove"
        );
    }

    #[test]
    fn an_update_keeps_the_other_files_and_leaves_the_old_ones_untouched_until_commit() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        stage(&out, Existing::Refuse, "first").unwrap();
        fs::write(out.join("b.txt"), "old b").unwrap();
        let staged = StagedDir::update(&out, &["b.txt"]).unwrap();
        assert!(!staged.path().join("b.txt").exists());
        fs::write(staged.path().join("b.txt"), "new b").unwrap();
        assert_eq!(fs::read_to_string(out.join("b.txt")).unwrap(), "old b");
        staged.commit().unwrap();
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "first");
        assert_eq!(fs::read_to_string(out.join("b.txt")).unwrap(), "new b");
        assert!(out.join(MARKER).is_file());
        let plain = dir.path().join("plain");
        fs::create_dir(&plain).unwrap();
        assert!(
            StagedDir::update(&plain, &[]).is_err(),
            "not cotnav's folder"
        );
    }

    #[test]
    fn an_existing_output_is_replaced_only_with_force_and_only_if_cotnav_wrote_it() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        stage(&out, Existing::Refuse, "first").unwrap();
        assert_eq!(fs::read_to_string(out.join(MARKER)).unwrap(), "test\n");
        let refused = stage(&out, Existing::Refuse, "second")
            .unwrap_err()
            .to_string();
        assert!(refused.contains("pass --force"), "{refused}");
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "first");
        stage(&out, Existing::Replace, "second").unwrap();
        assert_eq!(fs::read_to_string(out.join("a.txt")).unwrap(), "second");
        let leftovers: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "only the output remains: {leftovers:?}");

        let notes = dir.path().join("notes");
        fs::create_dir(&notes).unwrap();
        fs::write(notes.join("todo.txt"), "mine").unwrap();
        let refused = stage(&notes, Existing::Replace, "x")
            .unwrap_err()
            .to_string();
        assert!(refused.contains("not written by cotnav"), "{refused}");
        assert_eq!(fs::read_to_string(notes.join("todo.txt")).unwrap(), "mine");

        let file = dir.path().join("afile.txt");
        fs::write(&file, "keep").unwrap();
        let refused = stage(&file, Existing::Replace, "x")
            .unwrap_err()
            .to_string();
        assert!(refused.contains("is a file"), "{refused}");
        assert_eq!(fs::read_to_string(&file).unwrap(), "keep");
    }

    #[test]
    fn a_file_output_is_replaced_only_if_recognised() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("model.onnx");
        check_output_file(&out, Existing::Refuse, "an ONNX model", |_| true).unwrap();
        fs::write(&out, b"ours").unwrap();
        assert!(check_output_file(&out, Existing::Refuse, "an ONNX model", |_| true).is_err());
        check_output_file(&out, Existing::Replace, "an ONNX model", |b| b == b"ours").unwrap();
        let refused = check_output_file(&out, Existing::Replace, "an ONNX model", |b| b == b"x")
            .unwrap_err()
            .to_string();
        assert!(
            refused.contains("is not an ONNX model written by cotnav"),
            "{refused}"
        );
    }
}
