//! Reading and writing the dataset's CSV tables (`keyframes.csv`, `trajectory.csv`, `power.csv`)
//! with their header checked and every row tagged with its line number.

use crate::error::{DataError, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// A table row with the 1-based line of the file it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Line<T> {
    /// 1-based line in the file (the header is line 1).
    pub line: u64,
    /// The parsed row.
    pub value: T,
}

/// Reads a CSV table whose header must contain `required` (in any order; `optional` columns may
/// also appear, nothing else may); the first bad row is the error.
pub fn read_table<T: DeserializeOwned>(
    path: &Path,
    required: &[&str],
    optional: &[&str],
) -> Result<Vec<Line<T>>> {
    let (rows, mut bad) = read_rows(path, required, optional)?;
    match bad.is_empty() {
        true => Ok(rows),
        false => Err(bad.swap_remove(0)),
    }
}

/// Like [`read_table`], but every bad row is kept as an error beside the rows that parsed (the
/// file and its header must still be readable): what `cotnav check` lists.
pub fn read_rows<T: DeserializeOwned>(
    path: &Path,
    required: &[&str],
    optional: &[&str],
) -> Result<(Vec<Line<T>>, Vec<DataError>)> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| csv_error(path, e))?;
    let headers = reader.headers().map_err(|e| csv_error(path, e))?.clone();
    let expected = required.join(",");
    for column in required {
        if !headers.iter().any(|h| h == *column) {
            return Err(DataError::format(
                path,
                "line 1 (header)",
                format!("missing column `{column}`; expected columns {expected}"),
            ));
        }
    }
    if let Some(extra) = headers
        .iter()
        .find(|h| !required.contains(h) && !optional.contains(h))
    {
        return Err(DataError::format(
            path,
            "line 1 (header)",
            format!("unknown column `{extra}`; expected columns {expected}"),
        ));
    }
    let mut rows = Vec::new();
    let mut bad = Vec::new();
    for record in reader.records() {
        let record = match record {
            Ok(record) => record,
            Err(e) => {
                bad.push(csv_error(path, e));
                continue;
            }
        };
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        let value: Result<T> = record.deserialize(Some(&headers)).map_err(|e| {
            let field = match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err
                    .field()
                    .and_then(|i| headers.get(i as usize))
                    .map(|name| format!(", field `{name}`"))
                    .unwrap_or_default(),
                _ => String::new(),
            };
            let message = match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err.kind().to_string(),
                other => format!("{other:?}"),
            };
            DataError::format(path, format!("line {line}{field}"), message)
        });
        match value {
            Ok(value) => rows.push(Line { line, value }),
            Err(e) => bad.push(e),
        }
    }
    Ok((rows, bad))
}

/// Writes `rows` as a CSV table with a header, atomically; a table without rows is its header
/// of `columns` alone.
pub fn write_table<T: Serialize>(
    path: &Path,
    columns: &[&str],
    rows: impl IntoIterator<Item = T>,
) -> Result<()> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let mut written = 0usize;
    for row in rows {
        writer
            .serialize(row)
            .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
        written += 1;
    }
    if written == 0 {
        // serde writes the header with the first row; a table without rows still has one.
        writer
            .write_record(columns)
            .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
    crate::atomic::write_file_atomic(path, &bytes)
}

fn csv_error(path: &Path, e: csv::Error) -> DataError {
    let at = e
        .position()
        .map(|p| format!("line {}", p.line()))
        .unwrap_or_else(|| "file".into());
    match e.into_kind() {
        csv::ErrorKind::Io(io) => DataError::io(path, io),
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => DataError::format(
            path,
            at,
            format!("found {len} fields, expected {expected_len} as in the header"),
        ),
        csv::ErrorKind::Utf8 { err, .. } => {
            DataError::format(path, at, format!("expected UTF-8 text: {err}"))
        }
        other => DataError::format(path, at, format!("{other:?}")),
    }
}
