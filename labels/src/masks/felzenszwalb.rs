//! Felzenszwalb-Huttenlocher graph-based segmentation (IJCV 2004) with scikit-image's
//! parameters (`scale`, `sigma`, `min_size`) and results: Gaussian smoothing with reflected
//! borders, 8-connected edges weighted by the Euclidean colour distance, greedy merging while an
//! edge is lighter than both components' internal difference plus `scale / size`, then merging of
//! components under `min_size`.

use super::MaskSet;
use cotnav_data::camera::Camera;
use cotnav_data::images::{Gray16Image, RgbImage};
use serde::{Deserialize, Serialize};

/// Parameters of the built-in segmenter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FelzenszwalbParams {
    /// Observation scale (scikit-image's `scale`): higher gives larger segments.
    pub scale: f64,
    /// Standard deviation of the Gaussian pre-smoothing, pixels.
    pub sigma: f64,
    /// Smallest segment, as a share of the image's pixels (at least 20 pixels).
    pub min_size_fraction: f64,
    /// Weight of depth (metres / max depth) as a fourth channel beside RGB in [0, 1]; 0 for RGB only.
    pub depth_weight: f64,
    /// The colour the edges between neighbouring pixels are measured in.
    pub colour: SegmentColour,
}

/// The colour space of the segmenter's edge weights.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentColour {
    /// RGB in [0, 1], as scikit-image: a cast shadow, which scales a pixel's RGB by its
    /// shadow's darkening, shrinks the distance between the pixels it covers by as much, so
    /// shadowed neighbours of different terrain merge sooner than lit ones.
    #[default]
    Rgb,
    /// The logarithm of RGB, scaled to match RGB's distances at mid-grey
    /// ([`log_rgb`]): a shadow (a factor on RGB) adds the same offset to every pixel it covers,
    /// so the distances between them are those of the same pixels lit; the shadow's border
    /// stays an edge.
    LogRgb,
}

/// The darkest level [`SegmentColour::LogRgb`] tells apart (about 5 of 255), so sensor noise in
/// black pixels is not magnified without bound.
const LOG_FLOOR: f64 = 0.02;

/// A channel value `v` in [0, 1] on the log-RGB scale: `(0.5 + LOG_FLOOR) ln(v + LOG_FLOOR)`,
/// whose slope at mid-grey (0.5) is 1, so lit terrain of middle brightness segments as in RGB.
pub fn log_rgb(v: f64) -> f64 {
    (0.5 + LOG_FLOOR) * (v + LOG_FLOOR).ln()
}

impl SegmentColour {
    /// The segmenter's value of an 8-bit channel `byte` in this colour space.
    pub fn value(self, byte: u8) -> f64 {
        let v = byte as f64 / 255.0;
        match self {
            SegmentColour::Rgb => v,
            SegmentColour::LogRgb => log_rgb(v),
        }
    }
}

impl Default for FelzenszwalbParams {
    fn default() -> Self {
        FelzenszwalbParams {
            scale: 200.0,
            sigma: 0.8,
            min_size_fraction: 0.002,
            depth_weight: 2.0,
            colour: SegmentColour::Rgb,
        }
    }
}

/// Segments an interleaved image of `channels` channels (row-major, values as scikit-image's
/// `img_as_float`) and returns one label per pixel, numbered in raster order of first appearance.
pub fn felzenszwalb(
    image: &[f64],
    width: usize,
    height: usize,
    channels: usize,
    scale: f64,
    sigma: f64,
    min_size: usize,
) -> Vec<u32> {
    let n = width * height;
    let smooth = gaussian_reflect(image, width, height, channels, sigma);
    let scale = scale / 255.0;
    let distance = |a: usize, b: usize| {
        let mut s = 0.0;
        for c in 0..channels {
            let d = smooth[a * channels + c] - smooth[b * channels + c];
            s += d * d;
        }
        s.sqrt()
    };
    // Edges in scikit-image's order: right, down, down-right, up-right; each (later, earlier).
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(4 * n);
    for y in 0..height {
        for x in 1..width {
            edges.push(((y * width + x) as u32, (y * width + x - 1) as u32));
        }
    }
    for y in 1..height {
        for x in 0..width {
            edges.push(((y * width + x) as u32, ((y - 1) * width + x) as u32));
        }
    }
    for y in 1..height {
        for x in 1..width {
            edges.push(((y * width + x) as u32, ((y - 1) * width + x - 1) as u32));
        }
    }
    for y in 0..height.saturating_sub(1) {
        for x in 1..width {
            edges.push(((y * width + x) as u32, ((y + 1) * width + x - 1) as u32));
        }
    }
    let costs: Vec<f64> = edges
        .iter()
        .map(|&(a, b)| distance(a as usize, b as usize))
        .collect();
    // Sort by cost (f32 bits order non-negative floats as numbers), ties by edge index, as one
    // u64 key; merging still compares the f64 costs.
    let mut keys: Vec<u64> = costs
        .iter()
        .enumerate()
        .map(|(e, &c)| ((c as f32).to_bits() as u64) << 32 | e as u64)
        .collect();
    keys.sort_unstable();
    let sorted: Vec<(u32, u32, f64)> = keys
        .iter()
        .map(|&k| {
            let (a, b) = edges[k as u32 as usize];
            (a, b, costs[k as u32 as usize])
        })
        .collect();
    let mut forest = Forest::new(n);
    let mut size = vec![1usize; n];
    let mut internal = vec![0.0f64; n];
    for &(a, b, cost) in &sorted {
        let (ra, rb) = (forest.root(a as usize), forest.root(b as usize));
        if ra == rb {
            continue;
        }
        let inner_a = (internal[ra] + scale / size[ra] as f64) as f32;
        let inner_b = (internal[rb] + scale / size[rb] as f64) as f32;
        if cost < inner_a.min(inner_b) as f64 {
            let root = forest.join(ra, rb);
            size[root] = size[ra] + size[rb];
            internal[root] = cost;
        }
    }
    for &(a, b, _) in &sorted {
        let (ra, rb) = (forest.root(a as usize), forest.root(b as usize));
        if ra != rb && (size[ra] < min_size || size[rb] < min_size) {
            let root = forest.join(ra, rb);
            size[root] = size[ra] + size[rb];
        }
    }
    let mut label_of_root = vec![u32::MAX; n];
    let mut next = 0u32;
    (0..n)
        .map(|i| {
            let r = forest.root(i);
            if label_of_root[r] == u32::MAX {
                label_of_root[r] = next;
                next += 1;
            }
            label_of_root[r]
        })
        .collect()
}

/// Union-find whose root is the smallest index of its set (as scikit-image's `join_trees`).
struct Forest {
    parent: Vec<u32>,
}

impl Forest {
    fn new(n: usize) -> Self {
        Forest {
            parent: (0..n as u32).collect(),
        }
    }

    fn root(&mut self, mut i: usize) -> usize {
        let mut r = i;
        while self.parent[r] as usize != r {
            r = self.parent[r] as usize;
        }
        while self.parent[i] as usize != r {
            let next = self.parent[i] as usize;
            self.parent[i] = r as u32;
            i = next;
        }
        r
    }

    fn join(&mut self, a: usize, b: usize) -> usize {
        let root = a.min(b);
        self.parent[a.max(b)] = root as u32;
        root
    }
}

/// Gaussian smoothing along both image axes as `scipy.ndimage.gaussian_filter` with
/// `mode='reflect'` and `truncate=4`.
fn gaussian_reflect(
    image: &[f64],
    width: usize,
    height: usize,
    channels: usize,
    sigma: f64,
) -> Vec<f64> {
    if sigma <= 0.0 {
        return image.to_vec();
    }
    let radius = (4.0 * sigma + 0.5) as i64;
    let mut weights: Vec<f64> = (-radius..=radius)
        .map(|x| (-0.5 * (x * x) as f64 / (sigma * sigma)).exp())
        .collect();
    let sum: f64 = weights.iter().sum();
    weights.iter_mut().for_each(|w| *w /= sum);
    // For each position along an axis of length n, the source index of each tap (reflected).
    let taps = |n: usize| -> Vec<usize> {
        let period = 2 * n as i64;
        (0..n as i64)
            .flat_map(|i| {
                (-radius..=radius).map(move |k| {
                    let m = (i + k).rem_euclid(period);
                    (if m < n as i64 { m } else { period - 1 - m }) as usize
                })
            })
            .collect()
    };
    let k = weights.len();
    let (down, across) = (taps(height), taps(width));
    let mut rows = vec![0.0; image.len()];
    for y in 0..height {
        let sources = &down[y * k..(y + 1) * k];
        let out = &mut rows[y * width * channels..(y + 1) * width * channels];
        for (w, &yy) in weights.iter().zip(sources) {
            let src = &image[yy * width * channels..(yy + 1) * width * channels];
            for (o, v) in out.iter_mut().zip(src) {
                *o += w * v;
            }
        }
    }
    let mut out = vec![0.0; image.len()];
    for y in 0..height {
        let row = &rows[y * width * channels..(y + 1) * width * channels];
        for x in 0..width {
            let sources = &across[x * k..(x + 1) * k];
            for c in 0..channels {
                let mut s = 0.0;
                for (w, &xx) in weights.iter().zip(sources) {
                    s += w * row[xx * channels + c];
                }
                out[(y * width + x) * channels + c] = s;
            }
        }
    }
    out
}

/// The built-in segmentation of a keyframe on RGB, plus depth as a fourth channel when
/// `depth_weight` > 0 (a missing return counts as the far end of the range, like the sky).
pub fn segment_keyframe(
    rgb: &RgbImage,
    depth: &Gray16Image,
    camera: &Camera,
    params: &FelzenszwalbParams,
) -> MaskSet {
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let channels = if params.depth_weight > 0.0 { 4 } else { 3 };
    let mut image = Vec::with_capacity(w * h * channels);
    let raw = depth.as_raw();
    for (i, p) in rgb.pixels().enumerate() {
        image.extend(p.0.iter().map(|&v| params.colour.value(v)));
        if channels == 4 {
            let z = camera.depth_m(raw[i]).unwrap_or(camera.max_depth_m);
            image.push(z.min(camera.max_depth_m) / camera.max_depth_m * params.depth_weight);
        }
    }
    let min_size = ((w * h) as f64 * params.min_size_fraction)
        .round()
        .max(20.0) as usize;
    let labels = felzenszwalb(&image, w, h, channels, params.scale, params.sigma, min_size);
    MaskSet::from_labels(&labels, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use std::path::PathBuf;

    fn fixtures() -> PathBuf {
        std::env::var_os("CARGO_MANIFEST_DIR")
            .map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
            .join("../tests/fixtures/felzenszwalb")
    }

    /// Adjusted Rand index of two labellings (Hubert and Arabie).
    fn adjusted_rand_index(a: &[u32], b: &[u32]) -> f64 {
        let pairs = |n: f64| n * (n - 1.0) / 2.0;
        let mut joint: HashMap<(u32, u32), f64> = HashMap::new();
        let mut rows: HashMap<u32, f64> = HashMap::new();
        let mut cols: HashMap<u32, f64> = HashMap::new();
        for (&x, &y) in a.iter().zip(b) {
            *joint.entry((x, y)).or_default() += 1.0;
            *rows.entry(x).or_default() += 1.0;
            *cols.entry(y).or_default() += 1.0;
        }
        let index: f64 = joint.values().map(|&n| pairs(n)).sum();
        let sa: f64 = rows.values().map(|&n| pairs(n)).sum();
        let sb: f64 = cols.values().map(|&n| pairs(n)).sum();
        let expected = sa * sb / pairs(a.len() as f64);
        let max = (sa + sb) / 2.0;
        if max == expected {
            return 1.0;
        }
        (index - expected) / (max - expected)
    }

    /// Two greys side by side (153 and 102 of 255), their lower half in a shadow that keeps
    /// 30 % of the light: four regions as `colour` encodes them.
    fn two_terrains_half_shadowed(colour: SegmentColour) -> (Vec<f64>, usize, usize) {
        let (w, h) = (40, 20);
        let image = (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                let lit: f64 = if x < w / 2 { 153.0 } else { 102.0 };
                let byte = if y < h / 2 { lit } else { lit * 0.3 }.round() as u8;
                [colour.value(byte); 3]
            })
            .collect();
        (image, w, h)
    }

    #[test]
    fn log_rgb_keeps_a_terrain_border_inside_a_shadow_where_rgb_merges_it() {
        // Each quadrant is 200 uniform pixels: their border merges when its cost is under
        // scale / 255 / 200 = 0.196. In RGB the lit border costs 0.2 sqrt(3) = 0.35 and the
        // shadowed one 0.3 times that, 0.10; in log-RGB both cost about 0.33.
        let (x0, x1, y0, y1) = (5, 35, 5, 15);
        let regions = |colour| {
            let (image, w, h) = two_terrains_half_shadowed(colour);
            let labels = felzenszwalb(&image, w, h, 3, 10_000.0, 0.0, 20);
            let at = |x: usize, y: usize| labels[y * w + x];
            let lit_apart = at(x0, y0) != at(x1, y0);
            let shadowed_apart = at(x0, y1) != at(x1, y1);
            let shadow_border = at(x0, y0) != at(x0, y1) && at(x1, y0) != at(x1, y1);
            (lit_apart, shadowed_apart, shadow_border)
        };
        assert_eq!(regions(SegmentColour::Rgb), (true, false, true));
        assert_eq!(regions(SegmentColour::LogRgb), (true, true, true));
        // The scale's anchor: at mid-grey one step of log-RGB is one step of RGB.
        let slope = (log_rgb(0.5 + 1e-6) - log_rgb(0.5 - 1e-6)) / 2e-6;
        assert!((slope - 1.0).abs() < 1e-6, "{slope}");
    }

    fn picture() -> (Vec<f64>, usize, usize) {
        let image = cotnav_data::images::read_rgb(&fixtures().join("image.png"), None).unwrap();
        let values = image.as_raw().iter().map(|&v| v as f64 / 255.0).collect();
        (values, image.width() as usize, image.height() as usize)
    }

    fn reference(name: &str) -> Vec<u32> {
        let labels =
            cotnav_data::images::read_gray16(&fixtures().join(format!("{name}.png")), None)
                .unwrap();
        labels.as_raw().iter().map(|&v| v as u32).collect()
    }

    #[test]
    fn segments_equal_scikit_image_felzenszwalb() {
        let params: HashMap<String, (f64, f64, usize)> =
            serde_json::from_slice(&std::fs::read(fixtures().join("params.json")).unwrap())
                .unwrap();
        let (rgb, w, h) = picture();
        for name in ["default", "coarse", "large"] {
            let (scale, sigma, min_size) = params[name];
            let ours = felzenszwalb(&rgb, w, h, 3, scale, sigma, min_size);
            let theirs = reference(name);
            // The README promises identical labels: the same segment number on every pixel.
            let count = |l: &[u32]| l.iter().max().unwrap() + 1;
            assert!(
                ours == theirs,
                "{name}: ARI {}, {} segments vs scikit-image's {}",
                adjusted_rand_index(&ours, &theirs),
                count(&ours),
                count(&theirs)
            );
        }
    }

    #[test]
    fn four_channel_segments_equal_scikit_image() {
        let (rgb, w, h) = picture();
        let depth = cotnav_data::images::read_gray16(&fixtures().join("depth.png"), None).unwrap();
        let mut rgbd = Vec::with_capacity(w * h * 4);
        for (i, d) in depth.as_raw().iter().enumerate() {
            rgbd.extend_from_slice(&rgb[i * 3..i * 3 + 3]);
            rgbd.push(*d as f64 / 65535.0);
        }
        let ours = felzenszwalb(&rgbd, w, h, 4, 50.0, 0.8, 20);
        let theirs = reference("rgbd");
        assert!(
            ours == theirs,
            "ARI {}",
            adjusted_rand_index(&ours, &theirs)
        );
    }

    #[test]
    fn two_flat_halves_are_two_segments_numbered_in_raster_order() {
        let (w, h) = (10, 6);
        let image: Vec<f64> = (0..w * h)
            .flat_map(|i| if i % w < 4 { [0.1; 3] } else { [0.9; 3] })
            .collect();
        let labels = felzenszwalb(&image, w, h, 3, 1.0, 0.0, 1);
        for (i, &l) in labels.iter().enumerate() {
            assert_eq!(l, u32::from(i % w >= 4), "pixel {i}");
        }
    }

    #[test]
    fn the_reflected_gaussian_keeps_constants_and_matches_a_hand_computed_edge() {
        let flat = vec![0.5; 7 * 5];
        assert!(gaussian_reflect(&flat, 7, 5, 1, 1.0)
            .iter()
            .all(|v| (v - 0.5).abs() < 1e-12));
        // One row [1, 0, 0, 0, 0]: sigma 0.5 gives radius 2 and weights w0, w1, w2 (normalised
        // exp(-2 x^2)); reflection at the left edge gives pixel 0 = w0 + w1 (its mirror).
        let row: Vec<f64> = (0..5).map(|i| f64::from(i == 0)).collect();
        let out = gaussian_reflect(&row, 5, 1, 1, 0.5);
        let raw = [1.0, (-2.0f64).exp(), (-8.0f64).exp()];
        let sum = raw[0] + 2.0 * raw[1] + 2.0 * raw[2];
        assert!(
            (out[0] - (raw[0] + raw[1]) / sum).abs() < 1e-12,
            "{}",
            out[0]
        );
        assert!(
            (out[1] - (raw[1] + raw[2]) / sum).abs() < 1e-12,
            "{}",
            out[1]
        );
    }
}
