//! A map built from a synthetic world's ground-truth COT images against the world's true raster.

use cotnav_data::synth::{Preset, SynthConfig, SynthPlan};
use cotnav_data::Dataset;
use cotnav_map::build::map_from_pngs;
use cotnav_map::true_raster::{accuracy, read};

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
