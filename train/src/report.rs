//! `report.md` of a run: the metrics table and a grid like the paper's Fig. 4 (RGB, depth,
//! label, ground truth, prediction for a few test keyframes, COT on the 0.5-2.0 scale), headed by
//! the column names and footed by the COT ramp with its numbers.

use crate::batch::Batch;
use crate::config::TrainConfig;
use crate::error::Result;
use crate::network::Network;
use crate::samples::fit;
use crate::samples::load_sample;
use crate::samples::Sample;
use crate::sources::RunSource;
use crate::summary::{DatasetFigures, TrainSummary};
use crate::terrain_error::TerrainRow;
use burn::module::Module;
use cotnav_data::colormap::cot_color;
use cotnav_data::figure::{self, ROW};
use cotnav_model::CotNetwork;
use image::RgbImage;
use std::path::Path;

fn cot_tile(values: &[f32], w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let v = values[(y * w + x) as usize];
        image::Rgb(if v > 0.0 {
            cot_color(v as f64, 0.5, 2.0)
        } else {
            [0, 0, 0]
        })
    })
}

/// Height of the grid's header (column names), pixels.
pub const HEADER: u32 = ROW + 2;
/// Height of the grid's footer (the COT ramp, numbered; black is unknown), pixels.
pub const FOOTER: u32 = 4 + figure::GLYPH + 2 + ROW + 2;
/// The grid's column names.
const COLUMNS: [&str; 5] = ["RGB", "depth", "label", "gt", "prediction"];

/// The Fig. 4-style grid of `picks` (recording, keyframe): one row each, columns RGB, depth,
/// label, gt, prediction, below a header of the column names and above the COT ramp.
pub fn grid(
    model: &Network,
    sources: &[RunSource],
    picks: &[(usize, usize)],
    config: &TrainConfig,
) -> Result<RgbImage> {
    let model = model.valid();
    let device = config.device()?;
    let (w, h) = (config.width as u32, config.height as u32);
    let mut out = RgbImage::from_pixel(
        5 * w,
        HEADER + picks.len() as u32 * h + FOOTER,
        figure::PAPER,
    );
    for (col, name) in COLUMNS.iter().enumerate() {
        figure::draw_text(&mut out, (col as u32 * w + 2) as i64, 1, name, figure::INK);
    }
    let ramp_top = (HEADER + picks.len() as u32 * h + 4) as i64;
    let ramp = (5 * w / 2).min(240);
    figure::cot_ramp(&mut out, (2, ramp_top), ramp, (0.5, 2.0));
    figure::draw_text(
        &mut out,
        (ramp + 8) as i64,
        ramp_top,
        "COT (black: unknown)",
        figure::INK,
    );
    let max_depth = sources[0].dataset.spec.camera.max_depth_m as f32;
    for (row, &(i, k)) in picks.iter().enumerate() {
        // The picture shows the first mode's labels, truth and prediction.
        let (dataset, labels) = (&sources[i].dataset, &sources[i].labels[..1]);
        let gt_dir = dataset.root.join(cotnav_data::dataset::files::GT);
        let keyframe = &dataset.keyframes[k];
        let sample: Sample = fit(
            &load_sample(dataset, keyframe, labels)?,
            config.height,
            config.width,
            None,
        );
        let gt = if gt_dir.is_dir() {
            fit(
                &load_sample(dataset, keyframe, std::slice::from_ref(&gt_dir))?,
                config.height,
                config.width,
                None,
            )
            .label
        } else {
            vec![0.0; sample.label.len()]
        };
        let batch = Batch::from_samples(
            std::slice::from_ref(&sample),
            max_depth,
            config.model.light,
            &device,
        );
        let prediction: Vec<f32> = model
            .cot(batch.rgb, batch.depth)
            .into_data()
            .try_to_vec::<f32>()?;
        let rgb = RgbImage::from_fn(w, h, |x, y| {
            let i = ((y * w + x) * 3) as usize;
            image::Rgb([0, 1, 2].map(|c| (sample.rgb[i + c] * 255.0).round() as u8))
        });
        let depth = RgbImage::from_fn(w, h, |x, y| {
            let d = sample.depth[(y * w + x) as usize];
            let v = (255.0 * (1.0 - (d / max_depth).min(1.0))) as u8;
            image::Rgb(if d > 0.0 { [v, v, v] } else { [0, 0, 0] })
        });
        let tiles = [
            rgb,
            depth,
            cot_tile(&sample.label, w, h),
            cot_tile(&gt, w, h),
            cot_tile(&prediction, w, h),
        ];
        for (col, tile) in tiles.iter().enumerate() {
            image::imageops::replace(
                &mut out,
                tile,
                (col as u32 * w) as i64,
                (HEADER + row as u32 * h) as i64,
            );
        }
    }
    Ok(out)
}

/// The per-terrain MAE table of a report (empty without `gt/class/`).
pub fn terrain_table(rows: &[TerrainRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let mut text = String::from(
        "| surface (test split) | true COT | MAE vs ground truth | in sun | in shadow | pixels | in shadow | in sun where the shadows are | shadow / sun there | the shadows unshadowed | shadow / unshadowed | predicted in sun | predicted in shadow | predicted there unshadowed |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    for row in rows {
        let cot = row
            .true_cot
            .map_or("obstacle".to_string(), |c| format!("{c:.2}"));
        text += &format!(
            "| {} | {} | {:.4} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            row.surface,
            cot,
            row.mae,
            show(row.mae_sun),
            show(row.mae_shadow),
            row.pixels,
            row.shadow_pixels,
            show(row.mae_sun_matched),
            row.mae_sun_matched.zip(row.mae_shadow_matched).map_or(
                "-".to_string(),
                |(sun, shadow)| format!("{:.2}", shadow / sun)
            ),
            show(row.mae_shadow_unshadowed),
            row.mae_shadow_unshadowed.zip(row.mae_shadow).map_or(
                "-".to_string(),
                |(twin, shadow)| format!("{:.2}", shadow / twin)
            ),
            show(row.predicted_sun),
            show(row.predicted_shadow),
            show(row.predicted_shadow_unshadowed),
        );
    }
    text + "\n"
}

/// The per-mode figures of a multimodal run (nothing for one mode).
fn mode_table(modes: &[crate::summary::ModeFigures]) -> String {
    if modes.is_empty() {
        return String::new();
    }
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let rows: String = modes
        .iter()
        .map(|m| {
            let ratio = match (m.test_mse_gt, m.baseline_mse_gt) {
                (Some(t), Some(b)) if b > 0.0 => format!("{:.3}", t / b),
                _ => "-".into(),
            };
            format!(
                "| {} | {} | {} | {ratio} |\n",
                m.mode,
                show(m.test_mse_gt),
                show(m.baseline_mse_gt)
            )
        })
        .collect();
    format!(
        "\n## Per locomotion mode\n\n| mode | MSE vs its ground truth | its mean-COT baseline | ratio |\n|---|---:|---:|---:|\n{rows}"
    )
}

/// The per-recording table of a report (empty with one recording).
pub fn dataset_table(rows: &[DatasetFigures]) -> String {
    if rows.len() < 2 {
        return String::new();
    }
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let mut text = String::from(
        "\n| recording | test keyframes | MSE vs labels | MSE vs ground truth | baseline | ratio |\n|---|---:|---:|---:|---:|---:|\n",
    );
    for row in rows {
        let ratio = match (row.figures.test_mse_gt, row.figures.baseline_mse_gt) {
            (Some(m), Some(b)) if b > 0.0 => format!("{:.2}", m / b),
            _ => "-".into(),
        };
        text += &format!(
            "| {}{} | {} | {} | {} | {} | {ratio} |\n",
            row.dataset.display(),
            if row.held_out { " (held out)" } else { "" },
            row.test_keyframes,
            show(row.figures.test_mse_labels),
            show(row.figures.test_mse_gt),
            show(row.figures.baseline_mse_gt),
        );
    }
    text
}

/// Writes `report.md` and `report.png` into `run_dir`.
pub fn write_report(
    run_dir: &Path,
    config: &TrainConfig,
    summary: &TrainSummary,
    grid: &RgbImage,
) -> Result<()> {
    cotnav_data::images::write_rgb(&run_dir.join("report.png"), grid)?;
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    let ratio = match (summary.figures.test_mse_gt, summary.figures.baseline_mse_gt) {
        (Some(m), Some(b)) if b > 0.0 => format!("{:.2}", m / b),
        _ => "-".into(),
    };
    let text = format!(
        "# Run `{}`\n\n{} {} on `{}` labels, {}x{} inputs, {} steps (seed {}); test figures of the \
         best validation checkpoint (step {}).\n\n\
         | metric (test split) | value |\n|---|---:|\n\
         | MSE vs labels | {} |\n| MSE vs ground truth | {} |\n\
         | MSE vs ground truth on labelled pixels | {} |\n| MSE vs ground truth on unlabelled pixels | {} |\n\
         | MSE vs ground truth on pixels with a depth return | {} |\n\
         | MSE vs ground truth of the training labels' mean COT | {} |\n| ratio to that baseline | {} |\n\
         | inference, ms/frame (batch 1, {} backend) | {} |\n\n{}\
         ![RGB, depth, label, ground truth, prediction](report.png)\n\n\
         Columns: RGB, depth (near is bright), label, ground truth, prediction; COT from 0.5 (purple) to 2.0 (grey), unknown black.\n",
        config.name,
        config.model.kind,
        config.model.size,
        config.data.label_set,
        config.height,
        config.width,
        summary.steps,
        config.seed,
        summary.evaluated_step,
        show(summary.figures.test_mse_labels),
        show(summary.figures.test_mse_gt),
        show(summary.figures.test_mse_gt_labelled),
        show(summary.figures.test_mse_gt_unlabelled),
        show(summary.figures.test_mse_gt_with_depth),
        show(summary.figures.baseline_mse_gt),
        ratio,
        config.backend,
        summary
            .inference_ms_per_frame
            .map_or("-".to_string(), |v| format!("{v:.1}")),
        terrain_table(&summary.figures.test_mae_per_terrain),
    ) + &mode_table(&summary.figures.per_mode)
        + &dataset_table(&summary.per_dataset);
    cotnav_data::atomic::write_file_atomic(&run_dir.join("report.md"), text.as_bytes())?;
    Ok(())
}
