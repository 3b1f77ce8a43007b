//! `cotnav plan`: the energy-optimal and the shortest path between two points of a map (paper
//! §III-G, Fig. 2), with `plan.json` and `plan.png`.

use crate::map::point;
use anyhow::{bail, Result};
use cotnav_data::atomic::StagedDir;
use cotnav_data::mode::{parse_modes, Mode};
use cotnav_map::cells::centre_of;
use cotnav_map::cot_map::CotMap;
use cotnav_map::map_files::{read_modes, MapInfo, PLAN_JSON, PLAN_PNG};
use cotnav_map::multimodal::{plan_modes, SwitchCosts};
use cotnav_map::planner::energy_plan;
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
    /// A synthetic world's `world/` folder: also report each path's true energy on its raster
    /// (with --modes, each stretch on its mode's `cot_<mode>.npy`).
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Plan over these locomotion modes of a map of modes, comma-separated (`drive,crawl`); one
    /// mode plans on its layer alone as without modes (default: the map's first layer).
    #[arg(long)]
    modes: Option<String>,
    /// Energy of a switch between two modes, over m g in metres (COT x metres, the unit of a
    /// path's energy); with two or more --modes, default: the map's (its dataset's `[modes]
    /// switch_energy_m`).
    #[arg(long, allow_hyphen_values = true)]
    switch_cost: Option<f64>,
    /// The mode the robot is in at the start (default: whichever is best).
    #[arg(long)]
    start_mode: Option<Mode>,
}

/// Colours of the modes' stretches of a multimodal plan, in the order of --modes.
const MODE_COLOURS: [[u8; 3]; 4] = [[230, 30, 30], [40, 120, 255], [255, 150, 0], [200, 60, 220]];
/// Colour of the switch markers.
const SWITCH: [u8; 3] = [255, 255, 0];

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
    true_energy_of(map, truth, &path.cells)
}

/// The energy over m g of the path through `cells` of `map` on the true raster `truth`; `None`
/// when it leaves the raster.
fn true_energy_of(map: &CotMap, truth: &CotMap, path: &[(usize, usize)]) -> Option<f64> {
    let cells: Option<Vec<(usize, usize)>> = path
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
    let modes = match &args.modes {
        Some(list) => parse_modes(list).map_err(|e| anyhow::anyhow!("--modes: {e}"))?,
        None => Vec::new(),
    };
    if modes.len() > 1 {
        return plan_over_modes(&args, &modes);
    }
    let (layers, info) = read_modes(&args.map)?;
    let map = match modes.first() {
        None => layers.into_iter().next().expect("a layer"),
        Some(mode) => {
            let index = mode_index(&info, mode, &args.map)?;
            layers.into_iter().nth(index).expect("a layer per mode")
        }
    };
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

/// The index of `mode` among the map's layers, or an error naming the map's modes.
fn mode_index(info: &MapInfo, mode: &Mode, dir: &std::path::Path) -> Result<usize> {
    match info.modes.iter().position(|m| m == mode) {
        Some(index) => Ok(index),
        None if info.modes.is_empty() => bail!(
            "{}: a single-mode map has no mode `{mode}`; plan without --modes, or map a dataset with modes",
            dir.display()
        ),
        None => bail!(
            "{}: no mode `{mode}`; the map has {}",
            dir.display(),
            info.modes
                .iter()
                .map(Mode::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `cotnav plan --modes a,b,...`: the energy-optimal path over the modes, each mode's plan alone
/// beside it.
fn plan_over_modes(args: &Args, modes: &[Mode]) -> Result<()> {
    let (layers, info) = read_modes(&args.map)?;
    let Some(switch_cost) = args.switch_cost.or(info.switch_energy_m) else {
        bail!(
            "--modes {} needs --switch-cost E (the energy of a switch, over m g in metres): the map's dataset.toml gives no [modes] switch_energy_m",
            modes.len()
        );
    };
    let indices: Vec<usize> = modes
        .iter()
        .map(|m| mode_index(&info, m, &args.map))
        .collect::<Result<_>>()?;
    let start_mode = match &args.start_mode {
        None => None,
        Some(m) => Some(
            modes
                .iter()
                .position(|x| x == m)
                .ok_or_else(|| anyhow::anyhow!("--start-mode {m} is not one of --modes"))?,
        ),
    };
    let maps: Vec<CotMap> = indices.iter().map(|&i| layers[i].clone()).collect();
    let options = PlanOptions {
        max_cot: args.max_cot.unwrap_or(info.non_traversable_cot as f32),
        unknown_cost: args.unknown_cost,
    };
    let switch = SwitchCosts::uniform(modes.len(), switch_cost)
        .map_err(|e| anyhow::anyhow!("--switch-cost: {e}"))?;
    let (start, goal) = (point(&args.start)?, point(&args.goal)?);
    let (path, grids) = plan_modes(&maps, &switch, start, start_mode, goal, &options)?;
    let map = &maps[0];
    let at = |(c, r): (usize, usize)| {
        let (x, y) = centre_of(map.cell_at(c, r), map.resolution);
        [x, y]
    };
    let segments = path.segments(&grids);
    let switch_points = path.switches();
    let switches: Vec<serde_json::Value> = switch_points
        .iter()
        .map(|&(cell, from, to)| json!({ "at_m": at(cell), "from": modes[from], "to": modes[to] }))
        .collect();
    let mut single = serde_json::Map::new();
    let mut single_paths = Vec::new();
    for (mode, layer) in modes.iter().zip(&maps) {
        let found = energy_plan(layer, start, goal, &options);
        let entry = match &found {
            Ok(p) => describe(layer, p),
            Err(e) => json!({ "error": e.to_string() }),
        };
        single.insert(mode.to_string(), entry);
        single_paths.push(found.ok());
    }
    let mut report = json!({
        "map": args.map.display().to_string(),
        "start_m": [start.0, start.1],
        "goal_m": [goal.0, goal.1],
        "max_cot": options.max_cot,
        "unknown_cost": options.unknown_cost,
        "modes": modes,
        "switch_cost_m": switch_cost,
        "start_mode": args.start_mode,
        "multimodal": {
            "length_m": path.length_m,
            "energy_over_mg_m": path.energy_m,
            "switch_energy_over_mg_m": path.switch_energy_m,
            "segments": segments.iter().map(|s| json!({
                "mode": modes[s.mode],
                "length_m": s.length_m,
                "energy_over_mg_m": s.energy_m,
                "cells": s.cells.len(),
                "points_m": s.cells.iter().map(|&c| at(c)).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "switches": switches,
        },
        "single_mode": single,
    });

    println!(
        "over {}: {:.2} m, energy / m g {:.2} m ({} switches, {:.2} m of it)",
        modes
            .iter()
            .map(Mode::to_string)
            .collect::<Vec<_>>()
            .join(", "),
        path.length_m,
        path.energy_m,
        switches.len(),
        path.switch_energy_m
    );
    for segment in &segments {
        println!(
            "  {}: {:.2} m, energy / m g {:.2} m",
            modes[segment.mode], segment.length_m, segment.energy_m
        );
    }
    for (mode, entry) in &single {
        match entry["energy_over_mg_m"].as_f64() {
            Some(e) => println!("{mode} alone: energy / m g {e:.2} m"),
            None => println!(
                "{mode} alone: {}",
                entry["error"].as_str().unwrap_or_default()
            ),
        }
    }
    if let Some(world) = &args.truth {
        // Each stretch on its own mode's true raster, plus the switches' energy.
        let truths = modes
            .iter()
            .map(|m| cotnav_map::true_raster::read_mode(world, m))
            .collect::<cotnav_data::error::Result<Vec<_>>>()?;
        let multimodal = segments
            .iter()
            .map(|s| true_energy_of(map, &truths[s.mode], &s.cells))
            .sum::<Option<f64>>()
            .map(|e| e + path.switch_energy_m);
        let mut alone = serde_json::Map::new();
        for ((mode, found), truth) in modes.iter().zip(&single_paths).zip(&truths) {
            let e = found.as_ref().and_then(|p| true_energy(map, truth, p));
            alone.insert(mode.to_string(), json!(e));
        }
        if let Some(e) = multimodal {
            println!(
                "on the true rasters: over the modes {e:.2} m (energy / m g, switches included)"
            );
        }
        for (mode, e) in &alone {
            if let Some(e) = e.as_f64() {
                println!("on the true rasters: {mode} alone {e:.2} m");
            }
        }
        report["true_energy_over_mg_m"] = json!({ "multimodal": multimodal, "single_mode": alone });
    }
    let staged = StagedDir::update(&args.map, &[PLAN_JSON, PLAN_PNG])?;
    cotnav_data::atomic::write_file_atomic(
        &staged.path().join(PLAN_JSON),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    let labels: Vec<String> = modes.iter().map(|m| format!("{m} (plan)")).collect();
    let mut strokes = Vec::new();
    for segment in &segments {
        strokes.push(Stroke {
            cells: &segment.cells,
            color: MODE_COLOURS[segment.mode % MODE_COLOURS.len()],
            label: &labels[segment.mode],
        });
    }
    let mut markers: Vec<Marker> = switch_points
        .iter()
        .map(|&(cell, _, _)| Marker {
            cell,
            color: SWITCH,
            label: "mode switch",
        })
        .collect();
    let (first, last) = (path.states[0].0, path.states[path.states.len() - 1].0);
    markers.push(Marker {
        cell: first,
        color: START,
        label: "start",
    });
    markers.push(Marker {
        cell: last,
        color: GOAL,
        label: "goal",
    });
    let picture = map_image(map, &strokes, &markers);
    cotnav_data::images::write_rgb(&staged.path().join(PLAN_PNG), &picture)?;
    staged.commit()?;
    println!(
        "wrote {} and {PLAN_PNG} (over the {} layer)",
        args.map.join(PLAN_JSON).display(),
        modes[0]
    );
    Ok(())
}
