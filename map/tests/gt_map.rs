//! A map built from a synthetic world's ground-truth COT images against the world's true raster.

use cotnav_data::Dataset;
use cotnav_map::build::map_from_pngs;
use cotnav_map::true_raster::{accuracy, read};
use cotnav_synth::{Preset, SynthConfig, SynthPlan};

#[test]
fn a_map_from_ground_truth_matches_the_true_raster() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("world");
    SynthPlan::new(&SynthConfig::preset(Preset::Tiny, 1), None)
        .unwrap()
        .write(&root, true, &|| {})
        .unwrap();
    let dataset = Dataset::open(&root).unwrap();
    let map = map_from_pngs(&dataset, &root.join("gt"), 0.1, &|_| {}).unwrap();
    let truth = read(&root.join("world")).unwrap();
    let found = accuracy(&map, &truth);
    println!("{found:?}");
    assert!(found.compared_cells > 1000, "{found:?}");
    assert!(found.mae <= 0.05, "{found:?}");
}

#[test]
fn on_the_true_raster_the_energy_path_costs_no_more_than_the_shortest() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("world");
    SynthPlan::new(&SynthConfig::preset(Preset::Tiny, 3), None)
        .unwrap()
        .write(&root, true, &|| {})
        .unwrap();
    let truth = read(&root.join("world")).unwrap();
    let dataset = Dataset::open(&root).unwrap();
    let options = cotnav_map::planner::PlanOptions {
        max_cot: 2.0,
        unknown_cost: None,
    };
    let at = |f: f64| {
        let t = dataset.keyframes[(f * dataset.keyframes.len() as f64) as usize]
            .world_t_camera
            .translation();
        (t.x, t.y)
    };
    let (energy, shortest) = cotnav_map::planner::plan(&truth, at(0.1), at(0.9), &options).unwrap();
    println!(
        "true raster: energy-optimal {:.2} m long, {:.2} m energy / m g; shortest {:.2} m, {:.2} m",
        energy.length_m, energy.energy_m, shortest.length_m, shortest.energy_m
    );
    assert!(energy.energy_m <= shortest.energy_m + 1e-9);
    assert!(shortest.length_m <= energy.length_m + 1e-9);
}
