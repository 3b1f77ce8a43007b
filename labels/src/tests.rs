//! Unit tests of the labeller on tiny synthetic worlds: every set against gt, SAM and built-in masks.

use super::*;
use cotnav_data::gt::NO_SURFACE;
use cotnav_data::images::{decode_cot, read_gray16, read_gray8, write_gray8};
use cotnav_synth::{Preset, SynthConfig, SynthPlan};

fn tiny(seed: u64, dir: &std::path::Path) -> Dataset {
    let out = dir.join("ds");
    SynthPlan::new(&SynthConfig::preset(Preset::Tiny, seed), None)
        .unwrap()
        .write(&out, false, &|| {})
        .unwrap();
    Dataset::open(&out).unwrap()
}

/// (path pixels' |label - gt| sorted, share of non-traversable labels on gt obstacles), over
/// pixels whose ground truth is known (in the depth range).
fn accuracy(dataset: &Dataset, set: LabelSet) -> (Vec<f64>, f64) {
    let (mut errors, mut walls, mut walls_right) = (Vec::new(), 0usize, 0usize);
    for k in &dataset.keyframes {
        let labels = read_gray16(
            &dataset
                .root
                .join("labels")
                .join(set.name())
                .join(format!("{}.png", k.file_stem())),
            Some(dataset.image_size()),
        )
        .unwrap();
        let gt = dataset.read_gt(k).unwrap();
        for (l, g) in labels.as_raw().iter().zip(gt.as_raw()) {
            match (decode_cot(*l), decode_cot(*g)) {
                (Some(l), Some(g)) if l < 2.0 => errors.push((l - g).abs()),
                (Some(_), Some(g)) => {
                    walls += 1;
                    walls_right += usize::from(g == 2.0);
                }
                _ => {}
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    (errors, walls_right as f64 / walls.max(1) as f64)
}

/// Writes `set` with masks from `source` (replacing an earlier run's), with `preview`.
fn write(
    labeller: &Labeller,
    set: LabelSet,
    source: MaskSource,
    preview: bool,
) -> crate::Result<crate::stats::LabelStats> {
    labeller.write_set(
        set,
        source,
        preview,
        cotnav_data::atomic::Existing::Replace,
        &|| {},
    )
}

#[test]
fn sl_labels_agree_with_ground_truth_and_coverage_grows_with_each_set() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = tiny(21, dir.path());
    let labeller = Labeller::new(&dataset, LabelParams::default()).unwrap();
    let sl = write(&labeller, LabelSet::Sl, MaskSource::Builtin, true).unwrap();
    let sl_sam = write(&labeller, LabelSet::SlSam, MaskSource::Builtin, false).unwrap();
    let un_sam = write(&labeller, LabelSet::UnSam, MaskSource::Builtin, false).unwrap();
    let (errors, walls_right) = accuracy(&dataset, LabelSet::Sl);
    assert!(errors.len() > 2000, "{} path pixels", errors.len());
    let median = errors[errors.len() / 2];
    let within = errors.iter().filter(|e| **e <= 0.25).count() as f64 / errors.len() as f64;
    assert!(median <= 0.10, "median |error| {median}");
    assert!(within >= 0.90, "{:.1}% within 0.25", 100.0 * within);
    assert!(
        walls_right >= 0.95,
        "{:.1}% of non-traversable labels on gt obstacles",
        100.0 * walls_right
    );
    let reported = sl.ground_truth.as_ref().unwrap();
    assert_eq!(
        reported.path_pixels as usize,
        errors.len(),
        "stats.json counts the same pixels"
    );
    assert!((reported.path_median_abs_error.unwrap() - median).abs() < 1.5e-3);
    assert!((reported.path_within_0_25_pct.unwrap() - 100.0 * within).abs() < 0.5);
    assert!(
        sl.labelled_pct > 1.0 && sl.labelled_pct < sl_sam.labelled_pct,
        "{} vs {}",
        sl.labelled_pct,
        sl_sam.labelled_pct
    );
    assert!(sl_sam.labelled_pct < un_sam.labelled_pct);
    assert_eq!(un_sam.labelled_pct, 100.0);
    let stats: serde_json::Value = serde_json::from_slice(
        &std::fs::read(labeller.set_dir(LabelSet::Sl).join("stats.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(stats["keyframes"], 30);
    assert_eq!(stats["per_keyframe"].as_array().unwrap().len(), 30);
    assert_eq!(stats["params"]["path"]["window_ahead_m"], 0.5);
    assert!(labeller
        .set_dir(LabelSet::Sl)
        .join("preview/000001.png")
        .is_file());
    for k in &dataset.keyframes {
        let un = read_gray16(
            &labeller
                .set_dir(LabelSet::UnSam)
                .join(format!("{}.png", k.file_stem())),
            None,
        )
        .unwrap();
        assert!(
            un.as_raw().iter().all(|&v| v > 0),
            "UN-SAM leaves nothing unknown"
        );
    }
}

/// Writes SAM-layout masks (PNG folder) with one mask per surface seen, from `gt/class/`.
fn oracle_masks(dataset: &Dataset) {
    for k in &dataset.keyframes {
        let class = read_gray8(
            &dataset
                .root
                .join("gt/class")
                .join(format!("{}.png", k.file_stem())),
            None,
        )
        .unwrap();
        let folder = dataset.root.join("masks").join(k.file_stem());
        std::fs::create_dir_all(&folder).unwrap();
        let mut metadata = String::from("id,area\n");
        let mut id = 0;
        for surface in 0..=NO_SURFACE {
            let mask = image::GrayImage::from_fn(class.width(), class.height(), |x, y| {
                image::Luma([if class.get_pixel(x, y).0[0] == surface {
                    255
                } else {
                    0
                }])
            });
            let area = mask.as_raw().iter().filter(|&&v| v != 0).count();
            if area > 0 {
                write_gray8(&folder.join(format!("{id}.png")), &mask).unwrap();
                metadata += &format!("{id},{area}\n");
                id += 1;
            }
        }
        std::fs::write(folder.join("metadata.csv"), metadata).unwrap();
    }
}

#[test]
fn sam_masks_extend_labels_and_a_corrupt_one_fails_leaving_other_labels_intact() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = tiny(22, dir.path());
    oracle_masks(&dataset);
    let labeller = Labeller::new(&dataset, LabelParams::default()).unwrap();
    let stats = write(&labeller, LabelSet::SlSam, MaskSource::Sam, false).unwrap();
    let sl_pct = write(&labeller, LabelSet::Sl, MaskSource::Sam, false)
        .unwrap()
        .labelled_pct;
    assert!(
        stats.labelled_pct > 2.0 * sl_pct,
        "{} vs SL {sl_pct}",
        stats.labelled_pct
    );
    let (_, walls_right) = accuracy(&dataset, LabelSet::SlSam);
    assert!(walls_right > 0.95, "{walls_right}");
    let set_dir = labeller.set_dir(LabelSet::SlSam);
    let before: Vec<Vec<u8>> = dataset
        .keyframes
        .iter()
        .map(|k| std::fs::read(set_dir.join(format!("{}.png", k.file_stem()))).unwrap())
        .collect();
    std::fs::write(
        dataset.root.join("masks/000007/0.png"),
        b"\x89PNG\r\n\x1a\nbroken",
    )
    .unwrap();
    let err = write(&labeller, LabelSet::SlSam, MaskSource::Sam, false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("masks/000007/0.png: image data"), "{err}");
    for (k, bytes) in dataset.keyframes.iter().zip(&before) {
        assert_eq!(
            &std::fs::read(set_dir.join(format!("{}.png", k.file_stem()))).unwrap(),
            bytes,
            "labels of {} changed",
            k.id
        );
    }
    std::fs::remove_dir_all(dataset.root.join("masks/000007")).unwrap();
    let err = write(&labeller, LabelSet::SlSam, MaskSource::Sam, false)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("masks/000007.json: file: does not exist"),
        "{err}"
    );
}

#[test]
fn each_mode_is_labelled_from_its_own_drive_and_agrees_with_its_own_gt() {
    use cotnav_synth::locomotion::{Locomotion, ModeSchedule};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    let mut config = SynthConfig::preset(Preset::Tiny, 14);
    config.modes = ModeSchedule {
        modes: vec![Locomotion::Drive, Locomotion::Crawl],
        leg_m: 3.0,
        ..ModeSchedule::default()
    };
    SynthPlan::new(&config, None)
        .unwrap()
        .write(&out, false, &|| {})
        .unwrap();
    let dataset = Dataset::open(&out).unwrap();
    let labeller = Labeller::new(&dataset, LabelParams::default()).unwrap();
    let stats = write(&labeller, LabelSet::SlSam, MaskSource::Builtin, false).unwrap();
    let names: Vec<String> = stats.modes.iter().map(|m| m.mode.to_string()).collect();
    assert_eq!(names, ["drive", "crawl"]);
    assert_eq!(stats.modes[0].ground_truth, stats.ground_truth);
    let set = labeller.set_dir(LabelSet::SlSam);
    let modes = dataset.spec.mode_names();
    let (mut checked, mut path_pixels) = (0, [0usize; 2]);
    for (m, mode) in modes.iter().enumerate() {
        let gt = stats.modes[m].ground_truth.as_ref().unwrap();
        assert!(
            gt.path_median_abs_error.unwrap() <= 0.10 && gt.path_pixels > 1000,
            "{mode}: {gt:?}"
        );
        // Recompute the mode's agreement from the files: labels/<set>[/modes/<mode>] against
        // gt/[modes/<mode>/], and the other mode's gt disagrees where the COTs differ.
        let labels_dir = match m {
            0 => set.clone(),
            _ => set.join("modes").join(mode.as_str()),
        };
        let other = &modes[1 - m];
        let mut errors = Vec::new();
        let mut other_errors = Vec::new();
        for k in &dataset.keyframes {
            let file = format!("{}.png", k.file_stem());
            let read = |d: &std::path::Path| {
                read_gray16(&d.join(&file), Some(dataset.image_size())).unwrap()
            };
            let labels = read(&labels_dir);
            let own = read(&out.join(cotnav_data::gt::gt_dir(mode, &modes)));
            let theirs = read(&out.join(cotnav_data::gt::gt_dir(other, &modes)));
            for ((l, g), o) in labels
                .as_raw()
                .iter()
                .zip(own.as_raw())
                .zip(theirs.as_raw())
            {
                if let (Some(l), Some(g), Some(o)) =
                    (decode_cot(*l), decode_cot(*g), decode_cot(*o))
                {
                    if l < 2.0 && g < 2.0 && (g - o).abs() > 0.2 {
                        errors.push((l - g).abs());
                        other_errors.push((l - o).abs());
                    }
                }
            }
        }
        checked += errors.len();
        path_pixels[m] = errors.len();
        errors.sort_by(f64::total_cmp);
        other_errors.sort_by(f64::total_cmp);
        let median = |e: &[f64]| e[e.len() / 2];
        assert!(
            median(&errors) < 0.1 && median(&other_errors) > 0.2,
            "{mode}: median error {} against its gt, {} against {other}'s",
            median(&errors),
            median(&other_errors)
        );
    }
    assert!(
        checked > 500,
        "{path_pixels:?} pixels where the modes' COT differ"
    );
}

/// The paper's labeller of `dataset`, one with a far field of 3x the camera's max depth, and a
/// z-buffer of the image's size.
fn paper_and_far_field(dataset: &Dataset) -> (Labeller<'_>, Labeller<'_>, ZBuffer) {
    let far = LabelParams {
        far_field_m: Some(3.0 * dataset.spec.camera.max_depth_m),
        ..LabelParams::default()
    };
    let (w, h) = dataset.image_size();
    (
        Labeller::new(dataset, LabelParams::default()).unwrap(),
        Labeller::new(dataset, far).unwrap(),
        ZBuffer::new(w as usize, h as usize),
    )
}

#[test]
fn the_far_field_labels_depthless_terrain_from_the_cloud_and_leaves_the_rest_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = tiny(21, dir.path());
    let max_depth = dataset.spec.camera.max_depth_m;
    let (paper, far, mut buffer) = paper_and_far_field(&dataset);
    let (mut path_errors, mut walls, mut walls_right) = (Vec::new(), 0usize, 0usize);
    let (mut added_with_depth, mut labelled_with_depth, mut far_pixels) = (0usize, 0usize, 0usize);
    for k in &dataset.keyframes {
        let depth = dataset.read_depth(k).unwrap();
        let gt = dataset.read_gt(k).unwrap();
        let near = paper
            .label(k, LabelSet::Sl, MaskSource::Builtin, &mut buffer)
            .unwrap();
        let wide = far
            .label(k, LabelSet::Sl, MaskSource::Builtin, &mut buffer)
            .unwrap();
        for (i, (&raw, &g)) in depth.as_raw().iter().zip(gt.as_raw()).enumerate() {
            if raw != 0 {
                // Where the camera measured depth, the far field only adds labels (obstacle
                // points just beyond the max depth that the depth image confirms).
                let same = (near.kind[i], near.cot[i]) == (wide.kind[i], wide.cot[i]);
                assert!(
                    same || near.kind[i] == LabelKind::Unknown,
                    "keyframe {} pixel {i}: {:?} became {:?}",
                    k.file_stem(),
                    near.kind[i],
                    wide.kind[i]
                );
                added_with_depth += usize::from(!same);
                labelled_with_depth += usize::from(near.kind[i] != LabelKind::Unknown);
                if same {
                    continue;
                }
            } else {
                assert_eq!(near.kind[i], LabelKind::Unknown, "no depth, no paper label");
                far_pixels += 1;
            }
            let Some(g) = decode_cot(g) else { continue };
            match wide.kind[i] {
                LabelKind::Unknown => {}
                LabelKind::Path => {
                    path_errors.push((wide.cot[i] as f64 - g).abs());
                }
                LabelKind::Obstacle => {
                    walls += 1;
                    walls_right += usize::from(g == 2.0);
                }
            }
        }
    }
    path_errors.sort_by(f64::total_cmp);
    assert!(
        path_errors.len() > 200,
        "{} far path pixels",
        path_errors.len()
    );
    let within =
        path_errors.iter().filter(|e| **e <= 0.25).count() as f64 / path_errors.len() as f64;
    assert!(within >= 0.9, "{:.1}% within 0.25", 100.0 * within);
    assert!(
        walls == 0 || walls_right as f64 >= 0.9 * walls as f64,
        "{walls_right} of {walls} far obstacle labels on gt obstacles"
    );
    assert!(
        added_with_depth * 20 < labelled_with_depth && far_pixels > 0,
        "{added_with_depth} labels added where the camera has depth, of {labelled_with_depth}"
    );
    let too_near = LabelParams {
        far_field_m: Some(max_depth),
        ..LabelParams::default()
    };
    let err = Labeller::new(&dataset, too_near).unwrap_err().to_string();
    assert!(
        err.contains("far_field_m") && err.contains("beyond the camera's max depth"),
        "{err}"
    );
}

#[test]
fn the_far_field_is_laid_over_sl_sam_not_extended_over_masks() {
    let dir = tempfile::tempdir().unwrap();
    let dataset = tiny(21, dir.path());
    let (paper, far, mut buffer) = paper_and_far_field(&dataset);
    let (mut far_sl, mut other, mut same) = (0usize, 0usize, 0usize);
    for k in &dataset.keyframes {
        let depth = dataset.read_depth(k).unwrap();
        let mut label =
            |l: &Labeller, set| l.label(k, set, MaskSource::Builtin, &mut buffer).unwrap();
        let (sl, sam) = (label(&far, LabelSet::Sl), label(&far, LabelSet::SlSam));
        let paper_sam = label(&paper, LabelSet::SlSam);
        for (i, _) in depth.as_raw().iter().enumerate().filter(|(_, &r)| r == 0) {
            if sl.kind[i] != LabelKind::Unknown {
                far_sl += 1;
                assert_eq!((sam.kind[i], sam.cot[i]), (sl.kind[i], sl.cot[i]));
            } else {
                other += 1;
                same +=
                    usize::from((sam.kind[i], sam.cot[i]) == (paper_sam.kind[i], paper_sam.cot[i]));
            }
        }
    }
    assert!(far_sl > 200, "{far_sl} far SL labels");
    // Elsewhere beyond the depth the masks extend what they extend without the far field
    // (the few obstacle labels it adds just beyond the max depth can move a mask's score).
    assert!(
        same as f64 >= 0.99 * other as f64,
        "{same} of {other} unchanged"
    );
}
