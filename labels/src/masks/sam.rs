//! Reading segment-anything's automatic mask generator output (`amg.py`): a JSON file per image
//! with COCO run-length encodings (`--convert-to-rle`, decoded with hotcoco), or a folder per
//! image with one binary PNG per mask and `metadata.csv`.

use super::{Mask, MaskSet};
use cotnav_data::error::{DataError, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(untagged)]
enum Counts {
    Compressed(String),
    Runs(Vec<u32>),
}

#[derive(Deserialize)]
struct Segmentation {
    size: [u32; 2],
    counts: Counts,
}

#[derive(Deserialize)]
struct Record {
    segmentation: Segmentation,
}

/// Where the SAM masks of the image with file stem `stem` live under `masks_dir`, if anywhere:
/// `<stem>.json` or `<stem>/metadata.csv`.
pub fn mask_source(masks_dir: &Path, stem: &str) -> Option<PathBuf> {
    let json = masks_dir.join(format!("{stem}.json"));
    if json.is_file() {
        return Some(json);
    }
    let folder = masks_dir.join(stem);
    folder.join("metadata.csv").is_file().then_some(folder)
}

/// Reads the masks of one image from a JSON file or a PNG folder, checking they are
/// `width` x `height`.
pub fn read_masks(path: &Path, width: usize, height: usize) -> Result<MaskSet> {
    if path.is_dir() {
        read_png_folder(path, width, height)
    } else {
        read_rle_json(path, width, height)
    }
}

/// Reads a `--convert-to-rle` JSON file: a list of records with `segmentation.size` [h, w] and
/// `segmentation.counts` (compressed string or run list).
pub fn read_rle_json(path: &Path, width: usize, height: usize) -> Result<MaskSet> {
    let text = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
    let records: Vec<Record> = serde_json::from_slice(&text).map_err(|e| {
        DataError::format(
            path,
            format!("line {}", e.line()),
            format!("expected segment-anything AMG JSON (a list of {{\"segmentation\": {{\"size\", \"counts\"}}}}): {e}"),
        )
    })?;
    if records.is_empty() {
        return Err(DataError::format(
            path,
            "file",
            "no masks; expected at least one",
        ));
    }
    let masks = records
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let [h, w] = r.segmentation.size;
            if (w as usize, h as usize) != (width, height) {
                return Err(DataError::format(
                    path,
                    format!("mask {i}, field segmentation.size"),
                    format!("found [{h}, {w}] (height, width), expected [{height}, {width}] as the keyframe's images"),
                ));
            }
            let rle = match &r.segmentation.counts {
                Counts::Compressed(s) => hotcoco::mask::rle_from_string(s, h, w),
                Counts::Runs(runs) => hotcoco::types::Rle::new(h, w, runs.clone()),
            }
            .map_err(|e| DataError::format(path, format!("mask {i}, field segmentation.counts"), format!("not a valid COCO RLE: {e}")))?;
            Ok(column_major_to_mask(&hotcoco::mask::decode(&rle), width, height))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(MaskSet {
        width,
        height,
        masks,
    })
}

fn column_major_to_mask(bits: &[u8], width: usize, height: usize) -> Mask {
    let mut pixels = Vec::new();
    for y in 0..height {
        for x in 0..width {
            if bits[x * height + y] != 0 {
                pixels.push((y * width + x) as u32);
            }
        }
    }
    Mask { pixels }
}

#[derive(Deserialize)]
struct MetadataRow {
    id: u32,
}

/// Reads an `amg.py` output folder: `metadata.csv` lists the mask ids, `<id>.png` are binary masks.
pub fn read_png_folder(dir: &Path, width: usize, height: usize) -> Result<MaskSet> {
    let metadata = dir.join("metadata.csv");
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(&metadata)
        .map_err(|e| DataError::format(&metadata, "file", e.to_string()))?;
    let mut masks = Vec::new();
    for (row, record) in reader.deserialize::<MetadataRow>().enumerate() {
        let record = record.map_err(|e| {
            DataError::format(
                &metadata,
                format!("line {}", row + 2),
                format!("expected an `id` column: {e}"),
            )
        })?;
        let path = dir.join(format!("{}.png", record.id));
        let image = cotnav_data::images::read_gray8(&path, Some((width as u32, height as u32)))
            .map_err(|e| {
                DataError::format(
                    &metadata,
                    format!("line {}, field id", row + 2),
                    format!("mask {} listed, but {e}", record.id),
                )
            })?;
        let pixels = image
            .as_raw()
            .iter()
            .enumerate()
            .filter(|(_, &v)| v != 0)
            .map(|(i, _)| i as u32)
            .collect();
        masks.push(Mask { pixels });
    }
    if masks.is_empty() {
        return Err(DataError::format(
            &metadata,
            "file",
            "no masks listed; expected at least one",
        ));
    }
    Ok(MaskSet {
        width,
        height,
        masks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixtures() -> PathBuf {
        std::env::var_os("CARGO_MANIFEST_DIR")
            .map_or(env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
            .join("../tests/fixtures/sam")
    }

    #[derive(Deserialize)]
    struct Reference {
        area: u64,
        bbox: [f64; 4],
    }

    /// pycocotools' area and bbox of each fixture mask, from its JSON.
    fn references() -> Vec<Reference> {
        serde_json::from_slice(&std::fs::read(fixtures().join("000001.json")).unwrap()).unwrap()
    }

    #[test]
    fn rle_decoding_equals_pycocotools() {
        let json = read_masks(&fixtures().join("000001.json"), 53, 37).unwrap();
        let plain = read_masks(&fixtures().join("000002.json"), 53, 37).unwrap();
        // The fixture holds both layouts of image 000001: the JSON is preferred.
        assert_eq!(
            mask_source(&fixtures(), "000001"),
            Some(fixtures().join("000001.json"))
        );
        // With the PNG folder alone, the folder is the source.
        let only_png = tempfile::tempdir().unwrap();
        let copy = only_png.path().join("000001");
        std::fs::create_dir(&copy).unwrap();
        for entry in std::fs::read_dir(fixtures().join("000001")).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
        }
        assert_eq!(mask_source(only_png.path(), "000001"), Some(copy.clone()));
        assert_eq!(mask_source(only_png.path(), "000002"), None);
        let png = read_masks(&copy, 53, 37).unwrap();
        let folder = read_masks(&fixtures().join("000001"), 53, 37).unwrap();
        assert_eq!(json.masks.len(), 5);
        assert_eq!(
            json, folder,
            "RLE decoding differs from pycocotools' decoded PNGs"
        );
        assert_eq!(json, plain, "compressed and uncompressed RLE differ");
        assert_eq!(json, png);
        for (mask, reference) in json.masks.iter().zip(references()) {
            assert_eq!(mask.area() as u64, reference.area);
            let [x, y, w, h] = mask.bbox(53).unwrap();
            assert_eq!([x as f64, y as f64, w as f64, h as f64], reference.bbox);
        }
    }

    #[test]
    fn masks_of_the_wrong_size_name_the_file_and_mask() {
        let err = read_masks(&fixtures().join("000001.json"), 80, 60)
            .unwrap_err()
            .to_string();
        assert!(err.contains("000001.json: mask 0, field segmentation.size: found [37, 53] (height, width), expected [60, 80]"), "{err}");
        let err = read_masks(&fixtures().join("000001"), 80, 60)
            .unwrap_err()
            .to_string();
        assert!(err.contains("0.png: image size: found 53x37"), "{err}");
    }

    #[test]
    fn a_corrupt_mask_file_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("000001.json");
        std::fs::write(
            &path,
            r#"[{"segmentation": {"size": [37, 53], "counts": "))))"}}]"#,
        )
        .unwrap();
        let err = read_masks(&path, 53, 37).unwrap_err().to_string();
        assert!(
            err.contains("000001.json: mask 0, field segmentation.counts: not a valid COCO RLE"),
            "{err}"
        );
        std::fs::write(&path, "{ not json").unwrap();
        let err = read_masks(&path, 53, 37).unwrap_err().to_string();
        assert!(
            err.contains("000001.json: line 1: expected segment-anything AMG JSON"),
            "{err}"
        );
        std::fs::write(&path, "[]").unwrap();
        let err = read_masks(&path, 53, 37).unwrap_err().to_string();
        assert!(err.contains("no masks; expected at least one"), "{err}");
    }
}
