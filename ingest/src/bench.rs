//! The figures of `cotnav bench ingest`: MB/s of ingesting a ROS1 bag that
//! `scripts/reference/dataset_to_bag.py` wrote from a dataset (its topics below); and of `cotnav
//! bench camera`: the time of each camera-image conversion (demosaicing, 4:2:2 Y'CbCr,
//! rectification, compressedDepth decoding) on the images its OpenCV twin wrote.

use crate::bag_ingest::{
    ingest_bag, BagOptions, DepthInput, IngestSummary, PoseSource, PowerSource,
};
use crate::colour::{BayerPattern, ColourEncoding};
use crate::compressed_depth::{CompressedDepth, CompressedDepthFormat};
use crate::keyframes::KeyframeRules;
use crate::rectify::{CalibratedCamera, Rectification};
use cotnav_data::error::Result;
use cotnav_data::timing::{repeat, Timing};
use cotnav_data::Dataset;
use std::path::Path;

/// Time and output of one bag ingest.
#[derive(Debug, Clone)]
pub struct IngestTimes {
    /// What was read and written.
    pub summary: IngestSummary,
    /// The ingest, PNG encoding included.
    pub timing: Timing,
}

/// The options that read back a bag written by `dataset_to_bag.py` from `world`: its topic
/// names, the world's mounting, robot and depth range, and every RGB frame a keyframe.
pub fn reference_bag_options(world: &Dataset) -> BagOptions {
    BagOptions {
        rgb: "/camera/color/image_raw".into(),
        depth: DepthInput::Image("/camera/depth/image_rect_raw".into()),
        camera_info: "/camera/color/camera_info".into(),
        poses: PoseSource::Topic("/odom".into()),
        power: PowerSource::Battery("/battery".into()),
        current_sign: 1.0,
        speed: None,
        rules: KeyframeRules {
            distance_m: 0.0,
            angle_deg: 0.0,
            max_gap_s: 0.02,
        },
        base_t_camera: Some(world.spec.camera.base_t_camera),
        base_frame: None,
        robot: world.spec.robot.clone(),
        min_depth_m: world.spec.camera.min_depth_m,
        max_depth_m: world.spec.camera.max_depth_m,
        cloud: None,
        mode: None,
        images: None,
        registered_depth: false,
        image_stamps: Default::default(),
    }
}

/// Ingests `bag` (written from `world`) into a new folder under `out` per run, timed `runs`
/// times after a warm-up run.
pub fn time_ingest(bag: &Path, world: &Dataset, out: &Path, runs: usize) -> Result<IngestTimes> {
    let options = reference_bag_options(world);
    let mut run = 0;
    let (timing, summary) = repeat(1, runs, || {
        run += 1;
        ingest_bag(
            bag,
            &out.join(format!("run{run}")),
            &options,
            false,
            &|_| {},
        )
    })?;
    Ok(IngestTimes { summary, timing })
}

/// The inputs of `cotnav bench camera`, as `scripts/reference/bench_camera.py` writes them.
#[derive(Debug, Clone)]
pub struct CameraImages {
    /// The colour camera, with the lens the raw images were taken through.
    pub camera: CalibratedCamera,
    /// `bayer_rggb8.bin`: the keyframe's colour as a Bayer mosaic.
    pub bayer: Vec<u8>,
    /// `yuv422.bin`: the keyframe's colour as UYVY.
    pub uyvy: Vec<u8>,
    /// `raw.png`: the colour image through the lens.
    pub raw: cotnav_data::images::RgbImage,
    /// `raw-depth.png`: the depth image through the lens.
    pub raw_depth: cotnav_data::images::Gray16Image,
    /// `rvl.bin`: compressedDepth `16UC1; compressedDepth rvl` data.
    pub rvl: Vec<u8>,
    /// `png.bin`: compressedDepth `16UC1; compressedDepth png` data.
    pub png: Vec<u8>,
}

impl CameraImages {
    /// Reads the twin's files in `dir`, for `camera`.
    pub fn read(dir: &Path, camera: CalibratedCamera) -> Result<Self> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).map_err(|e| cotnav_data::error::DataError::io(&path, e))
        };
        let size = Some((camera.width, camera.height));
        Ok(CameraImages {
            bayer: read("bayer_rggb8.bin")?,
            uyvy: read("yuv422.bin")?,
            raw: cotnav_data::images::read_rgb(&dir.join("raw.png"), size)?,
            raw_depth: cotnav_data::images::read_gray16(&dir.join("raw-depth.png"), size)?,
            rvl: read("rvl.bin")?,
            png: read("png.bin")?,
            camera,
        })
    }
}

/// The timing of `f`, over `runs` after a warm-up run.
fn timed<T>(runs: usize, f: impl FnMut() -> Result<T>) -> Result<Timing> {
    Ok(repeat(1, runs, f)?.0)
}

/// Each conversion of `images` by name (the twin's names), timed over `runs` after a warm-up.
pub fn time_camera(images: &CameraImages, runs: usize) -> Result<Vec<(&'static str, Timing)>> {
    let (w, h) = (images.camera.width as usize, images.camera.height as usize);
    let map = Rectification::new(&images.camera);
    let depth = |format: &str, data: &[u8]| {
        let format = CompressedDepthFormat::parse(format)
            .ok()
            .flatten()
            .expect("a compressedDepth format");
        let image = CompressedDepth::new(format, data).and_then(|d| d.decode(|m| m as u16));
        image.map_err(|e| {
            cotnav_data::error::DataError::format("bench", "compressedDepth", e.to_string())
        })
    };
    let bayer = ColourEncoding::Bayer(BayerPattern::Rggb);
    Ok(vec![
        (
            "bayer",
            timed(runs, || Ok(bayer.to_rgb(w, h, &images.bayer, w, false)))?,
        ),
        (
            "yuv422",
            timed(runs, || {
                Ok(ColourEncoding::Uyvy.to_rgb(w, h, &images.uyvy, 2 * w, false))
            })?,
        ),
        (
            "rectify-map",
            timed(runs, || Ok(Rectification::new(&images.camera)))?,
        ),
        ("rectify-rgb", timed(runs, || Ok(map.rgb(&images.raw)))?),
        (
            "rectify-depth",
            timed(runs, || Ok(map.depth(&images.raw_depth)))?,
        ),
        (
            "depth-png",
            timed(runs, || depth("16UC1; compressedDepth png", &images.png))?,
        ),
        (
            "depth-rvl",
            timed(runs, || depth("16UC1; compressedDepth rvl", &images.rvl))?,
        ),
    ])
}
