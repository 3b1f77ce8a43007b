//! `--verify`: an exported file checked by the ONNX checker (`full_check`) and run in ONNX
//! Runtime (Python `onnx` and `onnxruntime`), its outputs compared with burn's.

use npyz::WriterBuilder;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The checker and runtime script, written next to the inputs at each run.
const SCRIPT: &str = include_str!("onnx_check.py");

/// What ONNX Runtime saw of a model.
#[derive(Debug, Clone, Deserialize)]
pub struct RuntimeView {
    /// Operator set imports.
    pub opset: Vec<Opset>,
    /// Operator types in the graph, sorted.
    pub ops: Vec<String>,
    /// `metadata_props`.
    pub metadata: std::collections::BTreeMap<String, String>,
    /// Graph inputs (symbolic axes as their names).
    pub inputs: Vec<Boundary>,
    /// Graph outputs.
    pub outputs: Vec<Boundary>,
    /// Number of initialisers (weights and constants).
    pub initializers: usize,
}

/// One opset import.
#[derive(Debug, Clone, Deserialize)]
pub struct Opset {
    /// Domain ("" is the default ONNX domain).
    pub domain: String,
    /// Version.
    pub version: i64,
}

/// A graph input or output as the runtime reports it.
#[derive(Debug, Clone, Deserialize)]
pub struct Boundary {
    /// Name.
    pub name: String,
    /// Axes: sizes, or the names of symbolic axes.
    pub shape: Vec<serde_json::Value>,
}

/// One input tensor: name, shape and values (row-major float32).
pub struct Feed {
    /// Graph input name.
    pub name: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Values.
    pub values: Vec<f32>,
}

/// A run of a model in ONNX Runtime.
pub struct RuntimeRun {
    /// What the runtime saw.
    pub view: RuntimeView,
    /// Each output: name, shape, values.
    pub outputs: Vec<(String, Vec<usize>, Vec<f32>)>,
}

/// The Python of the test environment, if there is one: `COTNAV_PYTHON`, else the environment
/// `scripts/setup-python.sh` makes (`COTNAV_VENV` or `~/.cache/cotnav-venv`).
pub fn test_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("COTNAV_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = std::env::var_os("COTNAV_VENV")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cache/cotnav-venv")))?;
    Some(venv.join("bin/python")).filter(|p| p.is_file())
}

/// The Python with `onnx` and `onnxruntime`: [`test_python`], else `python3`.
pub fn python() -> PathBuf {
    test_python().unwrap_or_else(|| PathBuf::from("python3"))
}

/// A [`crate::ExportError::Runtime`] error naming `path`.
fn on_path(path: &Path, e: impl std::fmt::Display) -> crate::ExportError {
    crate::ExportError::Runtime(format!("{}: {e}", path.display()))
}

fn write_npy(path: &Path, shape: &[usize], values: &[f32]) -> Result<(), crate::ExportError> {
    let mut bytes = Vec::new();
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&shape)
        .writer(&mut bytes)
        .begin_nd()
        .map_err(|e| on_path(path, e))?;
    writer
        .extend(values.iter().copied())
        .map_err(|e| on_path(path, e))?;
    writer.finish().map_err(|e| on_path(path, e))?;
    std::fs::write(path, bytes).map_err(|e| on_path(path, e))
}

fn read_npy(path: &Path) -> Result<(Vec<usize>, Vec<f32>), crate::ExportError> {
    let bytes = std::fs::read(path).map_err(|e| on_path(path, e))?;
    let file = npyz::NpyFile::new(&bytes[..]).map_err(|e| on_path(path, e))?;
    let shape = file.shape().iter().map(|&d| d as usize).collect();
    let values = file.into_vec::<f32>().map_err(|e| on_path(path, e))?;
    Ok((shape, values))
}

/// Checks the model at `model` and runs it on `feeds` in ONNX Runtime (CPU, graph
/// optimisations off, so the file's own operators run).
pub fn run(model: &Path, feeds: &[Feed]) -> Result<RuntimeRun, crate::ExportError> {
    use crate::ExportError::Runtime;
    let dir = tempfile::tempdir().map_err(|e| Runtime(format!("temporary folder: {e}")))?;
    let script = dir.path().join("onnx_check.py");
    std::fs::write(&script, SCRIPT).map_err(|e| on_path(&script, e))?;
    let mut args = vec![
        script.display().to_string(),
        model.display().to_string(),
        dir.path().display().to_string(),
    ];
    for feed in feeds {
        let path = dir.path().join(format!("in-{}.npy", feed.name));
        write_npy(&path, &feed.shape, &feed.values)?;
        args.push(format!("{}={}", feed.name, path.display()));
    }
    let python = python();
    let output = Command::new(&python).args(&args).output().map_err(|e| {
        Runtime(format!(
            "{}: {e}; install onnx and onnxruntime (scripts/setup-python.sh) or set COTNAV_PYTHON",
            python.display()
        ))
    })?;
    if !output.status.success() {
        return Err(Runtime(format!(
            "the ONNX checker or ONNX Runtime rejected {}:\n{}",
            model.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    let view: RuntimeView = serde_json::from_str(stdout.trim())
        .map_err(|e| Runtime(format!("onnx_check.py printed `{}`: {e}", stdout.trim())))?;
    let mut outputs = Vec::new();
    if !feeds.is_empty() {
        for boundary in &view.outputs {
            let (shape, values) = read_npy(&dir.path().join(format!("{}.npy", boundary.name)))?;
            outputs.push((boundary.name.clone(), shape, values));
        }
    }
    Ok(RuntimeRun { view, outputs })
}

/// Largest absolute difference between two equally long value lists (NaN where either is NaN).
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, nan_max)
}

/// The larger of two differences, NaN if either is (f32::max would drop a NaN).
pub(crate) fn nan_max(a: f32, b: f32) -> f32 {
    if a.is_nan() || b.is_nan() {
        f32::NAN
    } else {
        a.max(b)
    }
}
