//! The reconstructed point cloud (`cloud.ply`, world frame), as RTAB-Map exports it
//! (paper §III-B); the source of the non-traversable labels of §III-C.

use crate::error::{DataError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A world-frame point cloud with optional per-point colour.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointCloud {
    /// Points (x, y, z) in metres, world frame.
    pub points: Vec<[f32; 3]>,
    /// Colours (r, g, b), one per point, when the file has them.
    pub colors: Option<Vec<[u8; 3]>>,
}

#[derive(Deserialize)]
struct VertexIn {
    x: f32,
    y: f32,
    z: f32,
    #[serde(default)]
    red: Option<u8>,
    #[serde(default)]
    green: Option<u8>,
    #[serde(default)]
    blue: Option<u8>,
}

#[derive(Deserialize)]
struct PlyIn {
    vertex: Vec<VertexIn>,
}

#[derive(Serialize)]
struct Vertex {
    x: f32,
    y: f32,
    z: f32,
}

#[derive(Serialize)]
struct ColoredVertex {
    x: f32,
    y: f32,
    z: f32,
    red: u8,
    green: u8,
    blue: u8,
}

#[derive(Serialize)]
struct PlyOut<V> {
    vertex: Vec<V>,
}

impl PointCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Reads a PLY file (ASCII or binary) with a `vertex` element of float x, y, z and optional
    /// uchar red, green, blue.
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
        let ply: PlyIn = serde_ply::from_reader(std::io::BufReader::new(file)).map_err(|e| {
            DataError::format(
                path,
                "vertex element",
                format!("expected a PLY file with float x, y, z per vertex: {e}"),
            )
        })?;
        let points = ply.vertex.iter().map(|v| [v.x, v.y, v.z]).collect();
        let colors = ply
            .vertex
            .iter()
            .map(|v| Some([v.red?, v.green?, v.blue?]))
            .collect::<Option<Vec<_>>>()
            .filter(|c| !c.is_empty());
        Ok(PointCloud { points, colors })
    }

    /// Writes a binary little-endian PLY file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let options = serde_ply::SerializeOptions::binary_le()
            .with_comments(vec!["written by cotnav".into()]);
        let bytes = match &self.colors {
            Some(colors) => {
                if colors.len() != self.points.len() {
                    return Err(DataError::format(
                        path,
                        "vertex element",
                        format!(
                            "{} colours for {} points; expected one colour per point",
                            colors.len(),
                            self.points.len()
                        ),
                    ));
                }
                let vertex = self
                    .points
                    .iter()
                    .zip(colors)
                    .map(|(p, c)| ColoredVertex {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                        red: c[0],
                        green: c[1],
                        blue: c[2],
                    })
                    .collect();
                serde_ply::to_bytes(&PlyOut { vertex }, options)
            }
            None => {
                let vertex = self
                    .points
                    .iter()
                    .map(|p| Vertex {
                        x: p[0],
                        y: p[1],
                        z: p[2],
                    })
                    .collect();
                serde_ply::to_bytes(&PlyOut { vertex }, options)
            }
        }
        .map_err(|e| DataError::format(path, "serialisation", e.to_string()))?;
        crate::atomic::write_file_atomic(path, &bytes)
    }
}
