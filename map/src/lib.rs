//! Bird's-eye-view COT maps (paper §III-G heuristic merger) and energy-optimal A* planning.

pub mod bench;
pub mod build;
pub mod cells;
pub mod cot_map;
pub mod local_bev;
pub mod map_files;
pub mod planner;
pub mod render;
pub mod true_raster;
