//! A map built from a synthetic world's ground-truth COT images against the world's true raster.

use cotnav_data::synth::{Preset, SynthConfig, SynthPlan};
use cotnav_data::Dataset;
use cotnav_map::build::{build_map, read_cot_png};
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
    let size = dataset.image_size();
    let map = build_map(
        &dataset,
        0.1,
        &mut |chunk| {
            chunk
                .iter()
                .map(|&k| read_cot_png(&dataset.gt_path(&dataset.keyframes[k]), size))
                .collect()
        },
        &|_| {},
    )
    .unwrap();
    let truth = read(&root.join("world")).unwrap();
    let found = accuracy(&map, &truth);
    println!("{found:?}");
    assert!(found.compared_cells > 1000, "{found:?}");
    assert!(found.mae <= 0.05, "{found:?}");
}
