//! Segmentation masks for the label extension (paper §III-D, assumption 3): segment-anything's
//! automatic mask generator output (COCO RLE JSON or PNG folder) or the built-in
//! Felzenszwalb-Huttenlocher segmenter, so the pipeline also runs without SAM.

pub mod felzenszwalb;
pub mod sam;

/// One mask: the pixels of an image region, row-major indices.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    /// Pixel indices (row * width + column), ascending.
    pub pixels: Vec<u32>,
}

impl Mask {
    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.pixels.len()
    }

    /// Bounding box (x, y, width, height) in pixels of an image `width` wide.
    pub fn bbox(&self, width: usize) -> Option<[usize; 4]> {
        let first = *self.pixels.first()? as usize;
        let last = *self.pixels.last()? as usize;
        let (mut x0, mut x1) = (usize::MAX, 0);
        for &p in &self.pixels {
            let x = p as usize % width;
            x0 = x0.min(x);
            x1 = x1.max(x);
        }
        let (y0, y1) = (first / width, last / width);
        Some([x0, y0, x1 - x0 + 1, y1 - y0 + 1])
    }
}

/// The masks of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskSet {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Masks; SAM's may overlap, a segmentation's partition the image.
    pub masks: Vec<Mask>,
}

impl MaskSet {
    /// The masks of a segmentation: one per label of `labels` (row-major, `width` wide).
    pub fn from_labels(labels: &[u32], width: usize, height: usize) -> Self {
        let count = labels.iter().copied().max().map_or(0, |m| m as usize + 1);
        let mut masks = vec![Mask { pixels: Vec::new() }; count];
        for (i, &l) in labels.iter().enumerate() {
            masks[l as usize].pixels.push(i as u32);
        }
        masks.retain(|m| !m.pixels.is_empty());
        MaskSet {
            width,
            height,
            masks,
        }
    }
}
