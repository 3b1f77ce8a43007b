//! Self-supervised COT labels (paper §III-C, §III-D): SL (path + non-traversable), SL-SAM (SL
//! extended over segmentation masks: SAM's or the built-in segmenter's, [`masks`]) and UN-SAM
//! (SL-SAM with unknown as non-traversable), written as `labels/<set>/<id>.png` (COT x 1000,
//! 0 unknown) with `stats.json`.
//!
//! # Example
//!
//! The SL labels of a tiny synthetic world: path COT where the robot drove, non-traversable where
//! the cloud rises above the ground:
//! ```
//! use cotnav_data::atomic::Existing;
//! use cotnav_labels::{LabelParams, LabelSet, Labeller, MaskSource};
//! use cotnav_synth::{Preset, SynthConfig, SynthPlan};
//! let dir = tempfile::tempdir().unwrap();
//! let config = SynthConfig::preset(Preset::Tiny, 1);
//! let root = SynthPlan::new(&config, None).unwrap()
//!     .write(&dir.path().join("world"), false, &|| {}).unwrap().path;
//! let dataset = cotnav_data::Dataset::open(&root).unwrap();
//! let labeller = Labeller::new(&dataset, LabelParams::default()).unwrap();
//! let stats = labeller.write_set(LabelSet::Sl, MaskSource::Builtin, false, Existing::Refuse, &|| {}).unwrap();
//! assert_eq!(stats.keyframes, dataset.keyframes.len());
//! assert!(stats.labelled_pct > 0.0 && stats.labelled_pct < 100.0);
//! assert!(root.join("labels/sl/stats.json").is_file());
//! ```

pub mod bench;
pub mod c_sam;
pub mod ceiling;
pub mod error;
pub mod extend;
pub mod masks;
pub mod obstacles;
pub mod occlusion;
pub mod path_cot;
pub mod preview;
pub mod raster;
pub mod ribbon;
pub mod stats;
#[cfg(test)]
mod testing;
pub mod writer;

use crate::masks::felzenszwalb::{segment_keyframe, FelzenszwalbParams};
use crate::masks::sam::{mask_source, read_masks};
use crate::masks::MaskSet;
use cotnav_data::atomic::{Existing, StagedDir};
use cotnav_data::dataset::{files, Dataset};
use cotnav_data::error::DataError;
use cotnav_data::gt::gt_dir;
use cotnav_data::images::Gray16Image;
use cotnav_data::keyframe::Keyframe;
use cotnav_data::names::UnknownName;
use cotnav_data::pose::Pose;
pub use error::{LabelError, Result};
use extend::{extend_with_masks_beside, unknown_as_non_traversable, KeyframeLabels, LabelKind};
use obstacles::{project_obstacles, CloudIndex, ObstacleParams};
use occlusion::{unoccluded, CloudOccluder};
use path_cot::{path_cot, PathCot, PathCotParams};
use raster::ZBuffer;
use rayon::prelude::*;
use ribbon::{path_ribbon, project_ribbon, DepthTolerance, RibbonQuad};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::str::FromStr;

/// The label sets of the paper's ablation (Table II). The spelling of [`LabelSet::name`] is the
/// one of configs, the command line, reports and the `labels/<set>/` folders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LabelSet {
    /// Path and non-traversable labels only.
    Sl,
    /// SL extended over segmentation masks.
    SlSam,
    /// SL-SAM with every unknown pixel non-traversable.
    UnSam,
    /// SL-SAM with the unlabelled masks the autoencoder is not confident about turned
    /// non-traversable (paper §III-E); written by the confidence step, not by [`Labeller`].
    CSam,
}

impl LabelSet {
    /// Every label set, in the order of the paper's Table II.
    pub const ALL: [LabelSet; 4] = [
        LabelSet::Sl,
        LabelSet::SlSam,
        LabelSet::UnSam,
        LabelSet::CSam,
    ];

    /// The name, also the folder under `labels/`.
    pub fn name(self) -> &'static str {
        match self {
            LabelSet::Sl => "sl",
            LabelSet::SlSam => "sl-sam",
            LabelSet::UnSam => "un-sam",
            LabelSet::CSam => "c-sam",
        }
    }

    /// Whether the set needs a trained model (C-SAM's autoencoder) besides geometry and masks.
    pub fn needs_model(self) -> bool {
        self == LabelSet::CSam
    }
}

impl std::fmt::Display for LabelSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for LabelSet {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        LabelSet::ALL
            .into_iter()
            .find(|set| set.name() == s)
            .ok_or_else(|| UnknownName {
                what: "label set",
                given: s.into(),
                expected: "sl, sl-sam, un-sam or c-sam",
            })
    }
}

/// Where the extension's masks come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MaskSource {
    /// segment-anything output in `masks/`.
    Sam,
    /// The built-in Felzenszwalb-Huttenlocher segmenter.
    Builtin,
}

impl FromStr for MaskSource {
    type Err = UnknownName;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "sam" => Ok(MaskSource::Sam),
            "builtin" => Ok(MaskSource::Builtin),
            other => Err(UnknownName {
                what: "mask source",
                given: other.into(),
                expected: "sam or builtin",
            }),
        }
    }
}

/// Every parameter of label generation, with the authors' defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelParams {
    /// Path COT windows and speed filter.
    pub path: PathCotParams,
    /// Length of one ribbon quad.
    pub quad_length_m: f64,
    /// Lift of the ribbon above the ground against z-fighting.
    pub lift_m: f64,
    /// Path drawn behind the keyframe's position.
    pub path_behind_m: f64,
    /// Path drawn ahead of the keyframe's position (default: the labelling range, see
    /// [`LabelParams::far_field_m`]).
    pub path_ahead_m: Option<f64>,
    /// The far field (a cotnav extension beyond the paper, off by default): the range up to
    /// which pixels without a depth return are labelled too, the cloud (fused from every
    /// keyframe, so terrain beyond this keyframe's depth range that the robot saw from nearer)
    /// rendered into the keyframe standing in for their depth. The path, the obstacle box and
    /// the ribbon then reach this far instead of the camera's max depth; the mask extensions
    /// (SL-SAM, UN-SAM) extend the labels of the pixels with depth only and take these far
    /// labels as they are. `None`: labels end where the depth image does, as in the paper.
    pub far_field_m: Option<f64>,
    /// Draw every part of the trajectory in view, not only the stretch around the keyframe.
    pub all_visible_path: bool,
    /// Agreement needed between a rendered label and the depth image.
    pub depth_tolerance: DepthTolerance,
    /// Also drop ribbon pixels hidden behind a point of the cloud.
    pub cloud_occlusion: bool,
    /// The non-traversable box.
    pub obstacles: ObstacleParams,
    /// Share of a mask's pixels a class needs to extend over it.
    pub min_mask_score: f64,
    /// COT of non-traversable labels (the top of the paper's colour scale).
    pub non_traversable_cot: f64,
    /// Built-in segmenter.
    pub felzenszwalb: FelzenszwalbParams,
}

impl Default for LabelParams {
    fn default() -> Self {
        LabelParams {
            path: PathCotParams::default(),
            quad_length_m: 0.1,
            lift_m: 0.01,
            path_behind_m: 1.0,
            path_ahead_m: None,
            far_field_m: None,
            all_visible_path: false,
            depth_tolerance: DepthTolerance {
                base_m: 0.05,
                quadratic_per_m: 0.005,
            },
            cloud_occlusion: false,
            obstacles: ObstacleParams::default(),
            min_mask_score: 0.1,
            non_traversable_cot: 2.0,
            felzenszwalb: FelzenszwalbParams::default(),
        }
    }
}

/// A dataset prepared for labelling: path COT, the ribbon and the indexed cloud.
#[derive(Debug)]
pub struct Labeller<'a> {
    /// The dataset.
    pub dataset: &'a Dataset,
    /// Parameters.
    pub params: LabelParams,
    /// Path COT along the trajectory.
    pub path: PathCot,
    quads: Vec<RibbonQuad>,
    /// Per mode: its obstacle box and the cloud points inside its heights.
    clouds: Vec<(ObstacleParams, CloudIndex)>,
    occluder: Option<CloudOccluder>,
    base_t_camera: Pose,
}

impl<'a> Labeller<'a> {
    /// Computes the path COT and the ribbon and indexes the cloud.
    pub fn new(dataset: &'a Dataset, params: LabelParams) -> Result<Self> {
        let camera = &dataset.spec.camera;
        if let Some(far) = params.far_field_m {
            let farthest = u16::MAX as f64 * camera.depth_scale;
            if !(far > camera.max_depth_m && far <= farthest) {
                return Err(LabelError::Param {
                    field: "far_field_m",
                    given: far,
                    expected: format!(
                        "beyond the camera's max depth ({} m) and at most {farthest:.1} m (the depth encoding's end at depth_scale {})",
                        camera.max_depth_m, camera.depth_scale
                    ),
                });
            }
        }
        let path = path_cot(
            &dataset.trajectory,
            &dataset.power,
            &dataset.spec.robot,
            &params.path,
            &dataset.spec.mode_names(),
            &dataset.root.join(files::POWER),
        )?;
        let quads = path_ribbon(
            &dataset.trajectory,
            &path,
            &dataset.spec.robot,
            params.quad_length_m,
            params.lift_m,
        );
        let points = dataset.read_cloud()?;
        // A mode that climbs higher steps has its obstacle box start higher (`[modes.climb_m]`).
        let climb = &dataset.spec.modes.climb_m;
        let clouds = dataset
            .spec
            .mode_names()
            .iter()
            .map(|mode| {
                let obstacles = ObstacleParams {
                    obstacle_min_height_m: climb
                        .get(mode)
                        .copied()
                        .unwrap_or(params.obstacles.obstacle_min_height_m),
                    ..params.obstacles.clone()
                };
                let cloud = CloudIndex::new(&points, &obstacles);
                (obstacles, cloud)
            })
            .collect();
        let occluder =
            (params.cloud_occlusion || dataset.spec.depth.sparse || params.far_field_m.is_some())
                .then(|| CloudOccluder::new(&points));
        Ok(Labeller {
            dataset,
            occluder,
            base_t_camera: dataset.spec.camera.base_t_camera.pose(),
            params,
            path,
            quads,
            clouds,
        })
    }

    /// The SL labels of a keyframe for the mode of index `mode` (the path driven in that mode,
    /// the obstacles) given its depth image; `buffer` is scratch space.
    pub fn sl(
        &self,
        keyframe: &Keyframe,
        depth: &Gray16Image,
        mode: usize,
        buffer: &mut ZBuffer,
    ) -> KeyframeLabels {
        let camera = &self.dataset.spec.camera;
        let p = &self.params;
        let mut labels = KeyframeLabels::unknown(camera.width as usize, camera.height as usize);
        let world_t_base = keyframe
            .world_t_camera
            .compose(&self.base_t_camera.inverse());
        let range = self.range_m();
        let (obstacles, cloud) = &self.clouds[mode];
        let points = cloud.obstacle_points(&world_t_base, range, obstacles);
        let nt = p.non_traversable_cot as f32;
        for i in project_obstacles(
            camera,
            &keyframe.world_t_camera,
            depth,
            &points,
            obstacles,
            p.depth_tolerance,
            range,
        ) {
            labels.kind[i] = LabelKind::Obstacle;
            labels.cot[i] = nt;
        }
        let ahead = p.path_ahead_m.unwrap_or(range);
        let quads: &[RibbonQuad] = if p.all_visible_path {
            &self.quads
        } else {
            let s = self.path.arc_at(keyframe.timestamp);
            let lo = self
                .quads
                .partition_point(|q| q.arc_m < s - p.path_behind_m);
            let hi = self.quads.partition_point(|q| q.arc_m <= s + ahead);
            &self.quads[lo..hi]
        };
        let max_cot = nt - 1.0 / cotnav_data::images::COT_SCALE as f32;
        let mut ribbon = project_ribbon(
            buffer,
            camera,
            &keyframe.world_t_camera,
            depth,
            quads.iter().filter(|q| q.mode == mode),
            p.depth_tolerance,
            range,
        );
        if let Some(occluder) = self.occluder.as_ref().filter(|_| p.cloud_occlusion) {
            let mut cloud_depth = vec![0.0; buffer.depth.len()];
            occluder.depth_buffer(
                camera,
                &keyframe.world_t_camera,
                p.obstacles.point_radius_m,
                range,
                &mut cloud_depth,
            );
            ribbon = unoccluded(ribbon, &buffer.depth, &cloud_depth, p.depth_tolerance);
        }
        for (i, cot) in ribbon {
            labels.kind[i] = LabelKind::Path;
            labels.cot[i] = cot.min(max_cot);
        }
        labels
    }

    /// How far labels reach: the far field where one is set, else the camera's max depth.
    pub fn range_m(&self) -> f64 {
        self.params
            .far_field_m
            .unwrap_or(self.dataset.spec.camera.max_depth_m)
    }

    /// The depth labels are made with: the keyframe's `depth` as recorded, and where the
    /// dataset's depth is sparse (a projected LiDAR, `[depth] sparse` in dataset.toml) or a far
    /// field is set ([`LabelParams::far_field_m`]) the pixels without a return filled, up to
    /// [`Labeller::range_m`], by the cloud rendered into the keyframe (each point a disc of the
    /// obstacle point radius, the nearest kept).
    pub fn label_depth(&self, keyframe: &Keyframe, mut depth: Gray16Image) -> Gray16Image {
        let camera = &self.dataset.spec.camera;
        let fills = self.dataset.spec.depth.sparse || self.params.far_field_m.is_some();
        let Some(occluder) = self.occluder.as_ref().filter(|_| fills) else {
            return depth;
        };
        let mut cloud_depth = vec![0.0; (camera.width * camera.height) as usize];
        occluder.depth_buffer(
            camera,
            &keyframe.world_t_camera,
            self.params.obstacles.point_radius_m,
            self.range_m(),
            &mut cloud_depth,
        );
        for (raw, &z) in depth.iter_mut().zip(&cloud_depth) {
            if *raw == 0 && z.is_finite() {
                // Not `Camera::depth_raw`: the far field lies beyond the camera's max depth.
                *raw = (z as f64 / camera.depth_scale)
                    .round()
                    .clamp(1.0, u16::MAX as f64) as u16;
            }
        }
        depth
    }

    /// The masks of a keyframe from `source`.
    pub fn masks(
        &self,
        keyframe: &Keyframe,
        source: MaskSource,
        depth: &Gray16Image,
    ) -> Result<MaskSet> {
        let camera = &self.dataset.spec.camera;
        let (w, h) = (camera.width as usize, camera.height as usize);
        match source {
            MaskSource::Sam => {
                let dir = self.dataset.root.join(files::MASKS);
                let stem = keyframe.file_stem();
                let path = mask_source(&dir, &stem).ok_or_else(|| {
                    DataError::format(
                        dir.join(format!("{stem}.json")),
                        "file",
                        "does not exist; expected segment-anything masks for every keyframe (or use the built-in segmenter)",
                    )
                })?;
                Ok(read_masks(&path, w, h)?)
            }
            MaskSource::Builtin => {
                let rgb = self.dataset.read_rgb(keyframe)?;
                Ok(segment_keyframe(
                    &rgb,
                    depth,
                    camera,
                    &self.params.felzenszwalb,
                ))
            }
        }
    }

    /// The labels of `set` for a keyframe, of the dataset's first mode.
    pub fn label(
        &self,
        keyframe: &Keyframe,
        set: LabelSet,
        source: MaskSource,
        buffer: &mut ZBuffer,
    ) -> Result<KeyframeLabels> {
        Ok(self
            .label_modes(keyframe, set, source, 1, buffer)?
            .swap_remove(0))
    }

    /// The labels of `set` for a keyframe, one per mode for the first `modes` of the dataset's
    /// modes: each from the path driven in that mode, extended over the same masks.
    pub fn label_modes(
        &self,
        keyframe: &Keyframe,
        set: LabelSet,
        source: MaskSource,
        modes: usize,
        buffer: &mut ZBuffer,
    ) -> Result<Vec<KeyframeLabels>> {
        if set.needs_model() {
            return Err(LabelError::NeedsModel { set });
        }
        let recorded = self.dataset.read_depth(keyframe)?;
        // The far field of a dense depth camera is not extended over masks (the segmenter has
        // no depth there to part obstacles from ground): the masks extend the labels of the
        // pixels with a depth return, as in the paper, and the far field's own labels are laid
        // over the pixels without one.
        let far_only = self.params.far_field_m.is_some() && !self.dataset.spec.depth.sparse;
        let kept = far_only.then(|| recorded.clone());
        let depth = self.label_depth(keyframe, recorded);
        let sl: Vec<KeyframeLabels> = (0..modes)
            .map(|m| self.sl(keyframe, &depth, m, buffer))
            .collect();
        if set == LabelSet::Sl {
            return Ok(sl);
        }
        let masks = self.masks(keyframe, source, kept.as_ref().unwrap_or(&depth))?;
        let no_return: Vec<usize> = kept
            .iter()
            .flat_map(|d| d.as_raw().iter())
            .enumerate()
            .filter(|(_, &r)| r == 0)
            .map(|(i, _)| i)
            .collect();
        let nt = self.params.non_traversable_cot as f32;
        let score = self.params.min_mask_score;
        Ok(sl
            .iter()
            .map(|sl| {
                let extended = extend_with_masks_beside(sl, &masks, &no_return, score, nt);
                match set {
                    LabelSet::UnSam => unknown_as_non_traversable(&extended, nt),
                    _ => extended,
                }
            })
            .collect())
    }

    /// Labels every keyframe with `set`, writing `labels/<set>/<id>.png`, `stats.json`, and with
    /// `preview` the overlays of `labels/<set>/preview/`, all into a staged folder renamed into
    /// place at the end (an existing set is replaced only under [`Existing::Replace`], and a
    /// failure leaves it intact). `tick` is called per keyframe.
    pub fn write_set(
        &self,
        set: LabelSet,
        source: MaskSource,
        preview: bool,
        existing: Existing,
        tick: &(dyn Fn() + Sync),
    ) -> Result<stats::LabelStats> {
        if set.needs_model() {
            return Err(LabelError::NeedsModel { set });
        }
        let labels = self.dataset.root.join(files::LABELS);
        std::fs::create_dir_all(&labels).map_err(|e| DataError::io(&labels, e))?;
        let staged = StagedDir::create(
            &self.set_dir(set),
            existing,
            &format!("cotnav label --set {set}"),
        )?;
        let dir = staged.path().to_path_buf();
        let preview_dir = dir.join(files::PREVIEW);
        if preview {
            std::fs::create_dir_all(&preview_dir).map_err(|e| DataError::io(&preview_dir, e))?;
        }
        let camera = &self.dataset.spec.camera;
        let (w, h) = (camera.width as usize, camera.height as usize);
        let root = &self.dataset.root;
        let modes = self.dataset.spec.mode_names();
        // Per mode: where its labels go and the folder of its gt, if the dataset has one.
        let folders: Vec<(PathBuf, Option<PathBuf>)> = modes
            .iter()
            .enumerate()
            .map(|(i, mode)| {
                let out = match i {
                    0 => dir.clone(),
                    _ => dir.join(files::LABEL_MODES).join(mode.as_str()),
                };
                let gt = root.join(gt_dir(mode, &modes));
                (out, gt.is_dir().then_some(gt))
            })
            .collect();
        for (out, _) in &folders[1..] {
            std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
        }
        let size = Some(self.dataset.image_size());
        let nt = self.params.non_traversable_cot;
        type Figures = (stats::KeyframeStats, stats::GtAgreement);
        let results: Vec<Vec<Figures>> = self
            .dataset
            .keyframes
            .par_iter()
            .map_init(
                || ZBuffer::new(w, h),
                |buffer, keyframe| {
                    let labels = self.label_modes(keyframe, set, source, modes.len(), buffer)?;
                    let stem = format!("{}.png", keyframe.file_stem());
                    let figures = labels
                        .iter()
                        .zip(&folders)
                        .map(|(labels, (out, gt))| {
                            let gt = gt
                                .as_ref()
                                .map(|g| cotnav_data::images::read_gray16(&g.join(&stem), size))
                                .transpose()?;
                            writer::write_keyframe(
                                out,
                                keyframe,
                                labels,
                                gt.as_ref().map(|g| g.as_raw().as_slice()),
                                nt,
                            )
                        })
                        .collect::<Result<Vec<_>>>()?;
                    if preview {
                        let rgb = self.dataset.read_rgb(keyframe)?;
                        let overlay = preview::overlay(&rgb, &labels[0], nt);
                        cotnav_data::images::write_rgb(&preview_dir.join(&stem), &overlay)?;
                    }
                    tick();
                    Ok(figures)
                },
            )
            .collect::<Result<_>>()?;
        let per_mode: Vec<(Vec<stats::KeyframeStats>, Option<stats::GtSummary>)> = folders
            .iter()
            .enumerate()
            .map(|(m, (_, gt))| {
                let (per_keyframe, agreements): (Vec<_>, Vec<_>) =
                    results.iter().map(|k| k[m].clone()).unzip();
                let summary = gt.is_some().then(|| {
                    agreements
                        .into_iter()
                        .fold(stats::GtAgreement::default(), stats::GtAgreement::merge)
                        .summary()
                });
                (per_keyframe, summary)
            })
            .collect();
        let mode_stats = if modes.len() > 1 {
            modes
                .iter()
                .zip(&per_mode)
                .map(|(mode, (per_keyframe, gt))| {
                    stats::ModeLabelStats::new(mode, per_keyframe, gt)
                })
                .collect()
        } else {
            Vec::new()
        };
        let (per_keyframe, ground_truth) = per_mode.into_iter().next().expect("one mode at least");
        let mut stats = stats::LabelStats::new(
            set,
            (set != LabelSet::Sl).then_some(source),
            per_keyframe,
            self.path.coverage(),
            ground_truth,
            &self.params,
        );
        stats.modes = mode_stats;
        stats.write(&dir.join(files::LABEL_STATS))?;
        staged.commit()?;
        Ok(stats)
    }

    /// The folder of a label set.
    pub fn set_dir(&self, set: LabelSet) -> PathBuf {
        self.dataset.root.join(files::LABELS).join(set.name())
    }
}

#[cfg(test)]
mod tests;
