//! `cotnav plan`: the energy-optimal and the shortest path between two points of a map (paper
//! §III-G, Fig. 2), with `plan.json` and `plan.png`.

use crate::map::point;
use anyhow::Result;
use cotnav_data::atomic::StagedDir;
use cotnav_map::cells::centre_of;
use cotnav_map::cot_map::CotMap;
use cotnav_map::map_files::{read, PLAN_JSON, PLAN_PNG};
use cotnav_map::planner::{plan, CostGrid, Path as GridPath, PlanOptions};
use cotnav_map::render::{map_image, Marker, Stroke};
use serde_json::json;
use std::path::PathBuf;

/// Colour of the energy-optimal path (red, as in Fig. 2).
const ENERGY: [u8; 3] = [230, 30, 30];
/// Colour of the shortest path (yellow, as in Fig. 2).
const SHORTEST: [u8; 3] = [255, 210, 0];
/// Colour of the start marker.
const START: [u8; 3] = [40, 200, 60];
/// Colour of the goal marker.
const GOAL: [u8; 3] = [250, 250, 250];

/// Arguments of `cotnav plan`.
#[derive(clap::Args)]
pub struct Args {
    /// Map folder written by `cotnav map`.
    map: PathBuf,
    /// Start, world x,y in metres.
    #[arg(long, allow_hyphen_values = true)]
    start: String,
    /// Goal, world x,y in metres.
    #[arg(long, allow_hyphen_values = true)]
    goal: String,
    /// COT assumed for unobserved cells, a positive number (default: they are blocked).
    #[arg(long, value_parser = positive_cot, allow_hyphen_values = true)]
    unknown_cost: Option<f32>,
    /// Cells at or above this COT are blocked, a positive number (default: the map's
    /// non-traversable COT).
    #[arg(long, value_parser = positive_cot, allow_hyphen_values = true)]
    max_cot: Option<f32>,
    /// A synthetic world's `world/` folder: also report each path's true energy on its raster.
    #[arg(long)]
    truth: Option<PathBuf>,
}

/// A COT given on the command line: finite and above 0.
fn positive_cot(text: &str) -> std::result::Result<f32, String> {
    match text.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{text}`: expected a COT above 0 (e.g. 1.5)")),
    }
}

fn describe(map: &CotMap, path: &GridPath) -> serde_json::Value {
    let points: Vec<[f64; 2]> = path
        .cells
        .iter()
        .map(|&(c, r)| {
            let (x, y) = centre_of(map.cell_at(c, r), map.resolution);
            [x, y]
        })
        .collect();
    json!({
        "length_m": path.length_m,
        "energy_over_mg_m": path.energy_m,
        "aggregate_cot": path.aggregate_cot,
        "cells": path.cells.len(),
        "points_m": points,
    })
}

/// The energy and length of a path (of `map`'s cells) on the true raster.
fn true_energy(map: &CotMap, truth: &CotMap, path: &GridPath) -> Option<f64> {
    let cells: Option<Vec<(usize, usize)>> = path
        .cells
        .iter()
        .map(|&(c, r)| {
            let k = truth.index(map.cell_at(c, r))?;
            Some((k % truth.cols, k / truth.cols))
        })
        .collect();
    let grid = CostGrid::of(
        truth,
        &PlanOptions {
            max_cot: f32::INFINITY,
            unknown_cost: None,
        },
    );
    Some(grid.measure(&cells?).1)
}

/// Runs `cotnav plan`.
pub fn run(args: Args) -> Result<()> {
    if !args.map.join("map.json").is_file() {
        anyhow::bail!(
            "{}: no map.json here; make the map first with `cotnav map DATASET --out {}`",
            args.map.display(),
            args.map.display()
        );
    }
    let (map, info) = read(&args.map)?;
    let options = PlanOptions {
        max_cot: args.max_cot.unwrap_or(info.non_traversable_cot as f32),
        unknown_cost: args.unknown_cost,
    };
    let (start, goal) = (point(&args.start)?, point(&args.goal)?);
    let (energy, shortest) = plan(&map, start, goal, &options)?;
    let mut report = json!({
        "map": args.map.display().to_string(),
        "start_m": [start.0, start.1],
        "goal_m": [goal.0, goal.1],
        "max_cot": options.max_cot,
        "unknown_cost": options.unknown_cost,
        "energy_optimal": describe(&map, &energy),
        "shortest": describe(&map, &shortest),
    });
    let show = |name: &str, p: &GridPath| {
        println!(
            "{name}: {:.2} m, energy / m g {:.2} m, aggregate COT {:.1}",
            p.length_m, p.energy_m, p.aggregate_cot
        )
    };
    show("energy-optimal", &energy);
    show("shortest", &shortest);
    if let Some(world) = &args.truth {
        let truth = cotnav_map::true_raster::read(world)?;
        let (e, s) = (
            true_energy(&map, &truth, &energy),
            true_energy(&map, &truth, &shortest),
        );
        report["true_energy_over_mg_m"] = json!({ "energy_optimal": e, "shortest": s });
        if let (Some(e), Some(s)) = (e, s) {
            println!(
                "on the true raster: energy-optimal {e:.2} m, shortest {s:.2} m (energy / m g)"
            );
        }
    }
    // plan.json and plan.png replace an older plan together: the map folder is staged with
    // its other files linked and committed in one step.
    let staged = StagedDir::update(&args.map, &[PLAN_JSON, PLAN_PNG])?;
    cotnav_data::atomic::write_file_atomic(
        &staged.path().join(PLAN_JSON),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    let ends: Vec<Marker> = [
        (energy.cells.first(), START, "start"),
        (energy.cells.last(), GOAL, "goal"),
    ]
    .into_iter()
    .filter_map(|(cell, color, label)| cell.map(|&cell| Marker { cell, color, label }))
    .collect();
    let picture = map_image(
        &map,
        &[
            Stroke {
                cells: &shortest.cells,
                color: SHORTEST,
                label: "shortest path",
            },
            Stroke {
                cells: &energy.cells,
                color: ENERGY,
                label: "energy-optimal path",
            },
        ],
        &ends,
    );
    cotnav_data::images::write_rgb(&staged.path().join(PLAN_PNG), &picture)?;
    staged.commit()?;
    println!(
        "wrote {} and {PLAN_PNG}",
        args.map.join(PLAN_JSON).display()
    );
    Ok(())
}
