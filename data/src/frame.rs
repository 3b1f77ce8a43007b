//! One keyframe seen as COT: what a label image or a network's prediction gives the map.

/// A keyframe's per-pixel COT (0 = unknown) and metric depth (0 = no return), row-major at the
/// dataset's image size.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// COT per pixel.
    pub cot: Vec<f32>,
    /// Depth per pixel, metres along the optical axis.
    pub depth: Vec<f32>,
}
