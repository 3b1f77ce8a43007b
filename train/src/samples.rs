//! Training samples: [`Sample`], a keyframe's RGB, depth and the COT labels of one label set as
//! buffers for augmentation and batching, read from a dataset and cropped or padded to the
//! network's input size ([`fit`]).

use cotnav_data::dataset::{files, Dataset};
use cotnav_data::error::{DataError, Result};
use cotnav_data::gt::gt_dir;
use cotnav_data::images::{decode_cot, read_gray16};
use cotnav_data::keyframe::Keyframe;
use cotnav_labels::LabelSet;
use std::path::{Path, PathBuf};

/// One training sample at a fixed size: RGB in [0, 1] (interleaved), depth in metres (0 = no
/// return) and COT labels (0 = unknown), row-major; with several locomotion modes the labels
/// are one plane per mode, in the dataset's mode order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// RGB, 3 values per pixel.
    pub rgb: Vec<f32>,
    /// Depth per pixel.
    pub depth: Vec<f32>,
    /// COT label per pixel, one plane per mode.
    pub label: Vec<f32>,
}

impl Sample {
    /// Pixels per plane.
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Label planes: the number of locomotion modes labelled.
    pub fn modes(&self) -> usize {
        self.label.len() / self.pixels().max(1)
    }

    /// Mirrors the sample left-right.
    pub fn flip_horizontally(&mut self) {
        let (w, n) = (self.width, self.pixels());
        for y in 0..self.height {
            let row = y * w;
            for x in 0..w / 2 {
                let (a, b) = (row + x, row + w - 1 - x);
                self.depth.swap(a, b);
                for plane in 0..self.modes() {
                    self.label.swap(plane * n + a, plane * n + b);
                }
                for c in 0..3 {
                    self.rgb.swap(a * 3 + c, b * 3 + c);
                }
            }
        }
    }
}

/// The crop offset of `fit`: `offset`, or centred.
pub(crate) fn crop_offset(
    (w, h): (usize, usize),
    (height, width): (usize, usize),
    offset: Option<(usize, usize)>,
) -> (usize, usize) {
    offset.unwrap_or((w.saturating_sub(width) / 2, h.saturating_sub(height) / 2))
}

/// Crops `plane` (`w` x `h`, `channels` values per pixel) at `(dx, dy)` to `height` x `width`,
/// filling with `fill` where it is smaller.
pub(crate) fn crop_plane<T: Copy>(
    plane: &[T],
    (w, h, channels): (usize, usize, usize),
    (height, width): (usize, usize),
    (dx, dy): (usize, usize),
    fill: T,
) -> Vec<T> {
    let mut out = vec![fill; width * height * channels];
    let (rows, cols) = (height.min(h - dy), width.min(w - dx));
    for y in 0..rows {
        let src = ((y + dy) * w + dx) * channels;
        let dst = y * width * channels;
        out[dst..dst + cols * channels].copy_from_slice(&plane[src..src + cols * channels]);
    }
    out
}

/// Crops (at `offset`, or centred) or zero-pads a sample to `height` x `width`.
pub fn fit(s: &Sample, height: usize, width: usize, offset: Option<(usize, usize)>) -> Sample {
    let at = crop_offset((s.width, s.height), (height, width), offset);
    let crop = |plane: &[f32], channels| {
        crop_plane(
            plane,
            (s.width, s.height, channels),
            (height, width),
            at,
            0.0,
        )
    };
    Sample {
        width,
        height,
        rgb: crop(&s.rgb, 3),
        depth: crop(&s.depth, 1),
        label: s
            .label
            .chunks(s.pixels())
            .flat_map(|plane| crop(plane, 1))
            .collect(),
    }
}

/// The folder of label set `set` of `dataset`, checked to exist and to hold a label for every
/// keyframe.
pub fn label_set_dir(dataset: &Dataset, set: LabelSet) -> Result<PathBuf> {
    let dir = dataset.root.join(files::LABELS).join(set.name());
    if !dir.is_dir() {
        let root = dataset.root.display();
        let command = if set.needs_model() {
            format!("cotnav confidence {root}")
        } else {
            format!("cotnav label {root} --set {set}")
        };
        return Err(DataError::format(
            &dir,
            "folder",
            format!("does not exist; expected the `{set}` labels (run `{command}`)"),
        ));
    }
    if let Some(k) = dataset
        .keyframes
        .iter()
        .find(|k| !dir.join(format!("{}.png", k.file_stem())).is_file())
    {
        return Err(DataError::format(
            dir.join(format!("{}.png", k.file_stem())),
            "file",
            format!("does not exist; expected a `{set}` label for keyframe {} (run `cotnav label` again)", k.id),
        ));
    }
    Ok(dir)
}

/// The sample of `keyframe` without labels: RGB in [0, 1], depth in metres, labels all 0.
pub fn load_rgbd(dataset: &Dataset, keyframe: &Keyframe) -> Result<Sample> {
    let rgb = dataset.read_rgb(keyframe)?;
    let depth = dataset.read_depth(keyframe)?;
    let camera = &dataset.spec.camera;
    Ok(Sample {
        width: rgb.width() as usize,
        height: rgb.height() as usize,
        rgb: rgb.as_raw().iter().map(|&v| v as f32 / 255.0).collect(),
        depth: depth
            .as_raw()
            .iter()
            .map(|&v| camera.depth_m(v).unwrap_or(0.0) as f32)
            .collect(),
        label: vec![0.0; depth.as_raw().len()],
    })
}

/// The sample of `keyframe`: RGB in [0, 1], depth in metres, one label plane per folder of
/// `label_dirs` (a label set's folders per mode, [`mode_label_dirs`], or `gt/` per mode).
pub fn load_sample(
    dataset: &Dataset,
    keyframe: &Keyframe,
    label_dirs: &[PathBuf],
) -> Result<Sample> {
    let mut sample = load_rgbd(dataset, keyframe)?;
    sample.label.clear();
    for dir in label_dirs {
        let label = read_gray16(
            &dir.join(format!("{}.png", keyframe.file_stem())),
            Some(dataset.image_size()),
        )?;
        sample.label.extend(
            label
                .as_raw()
                .iter()
                .map(|&v| decode_cot(v).unwrap_or(0.0) as f32),
        );
    }
    Ok(sample)
}

/// The folders of a label set's labels per mode of `dataset`: `set_dir` for the first mode,
/// `set_dir/modes/<mode>` for the others.
pub fn mode_label_dirs(dataset: &Dataset, set_dir: &Path) -> Vec<PathBuf> {
    dataset
        .spec
        .mode_names()
        .iter()
        .enumerate()
        .map(|(i, mode)| match i {
            0 => set_dir.to_path_buf(),
            _ => set_dir.join(files::LABEL_MODES).join(mode.as_str()),
        })
        .collect()
}

/// The folders of `dataset`'s true COT per mode (`gt/`, `gt/modes/<mode>/`).
pub fn mode_gt_dirs(dataset: &Dataset) -> Vec<PathBuf> {
    let modes = dataset.spec.mode_names();
    modes
        .iter()
        .map(|mode| dataset.root.join(gt_dir(mode, &modes)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use cotnav_labels::{LabelParams, LabelSet, Labeller, MaskSource};
    use cotnav_synth::{Preset, SynthConfig, SynthPlan};

    #[test]
    fn samples_carry_the_dataset_values_and_a_missing_set_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let mut config = SynthConfig::preset(Preset::Tiny, 8);
        config.set_keyframes(4);
        let root = dir.path().join("ds");
        SynthPlan::new(&config, None)
            .unwrap()
            .write(&root, false, &|| {})
            .unwrap();
        let dataset = Dataset::open(&root).unwrap();
        let err = label_set_dir(&dataset, LabelSet::Sl)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(
                "labels/sl: folder: does not exist; expected the `sl` labels (run `cotnav label"
            ),
            "{err}"
        );
        Labeller::new(&dataset, LabelParams::default())
            .unwrap()
            .write_set(
                LabelSet::Sl,
                MaskSource::Builtin,
                false,
                cotnav_data::atomic::Existing::Replace,
                &|| {},
            )
            .unwrap();
        let labels = label_set_dir(&dataset, LabelSet::Sl).unwrap();
        let k = &dataset.keyframes[1];
        let s = load_sample(&dataset, k, std::slice::from_ref(&labels)).unwrap();
        let rgb = dataset.read_rgb(k).unwrap();
        let depth = dataset.read_depth(k).unwrap();
        assert_eq!((s.width, s.height), (80, 60));
        assert_eq!(s.rgb[5], rgb.as_raw()[5] as f32 / 255.0);
        let i = depth.as_raw().iter().position(|&d| d != 0).unwrap();
        assert!((s.depth[i] as f64 - depth.as_raw()[i] as f64 * 0.001).abs() < 1e-6);
        assert!(s.label.iter().any(|&l| l > 0.0) && s.label.iter().all(|&l| l >= 0.0));
        std::fs::remove_file(labels.join("000003.png")).unwrap();
        let err = label_set_dir(&dataset, LabelSet::Sl)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("000003.png: file: does not exist; expected a `sl` label for keyframe 3"),
            "{err}"
        );
    }
}
