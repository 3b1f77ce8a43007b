//! Bird's-eye-view COT maps (paper §III-G heuristic merger) and energy-optimal A* planning.
//!
//! # Example
//!
//! On a 10 x 10 map of 0.1 m cells with a costly patch between start and goal, the
//! energy-optimal path goes around it where the shortest path crosses it:
//! ```
//! use cotnav_map::cot_map::CotMap;
//! use cotnav_map::planner::{plan, PlanOptions};
//! let mut cot = vec![0.6f32; 100];
//! for row in 3..7 {
//!     for col in 0..3 {
//!         cot[row * 10 + col] = 1.9;
//!     }
//! }
//! let map = CotMap::from_layers(0.1, (0, 0), 10, 10, cot, vec![1.0; 100]);
//! let options = PlanOptions { max_cot: 2.0, unknown_cost: None };
//! let (energy, shortest) = plan(&map, (0.05, 0.05), (0.05, 0.95), &options).unwrap();
//! assert!(energy.energy_m < shortest.energy_m);
//! assert!(energy.length_m > shortest.length_m);
//! ```

pub mod bench;
pub mod build;
pub mod cells;
pub mod cot_map;
pub mod local_bev;
pub mod map_files;
pub mod multimodal;
pub mod plan_error;
pub mod planner;
pub mod render;
pub mod replan;
pub mod true_raster;
