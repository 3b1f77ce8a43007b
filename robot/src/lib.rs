//! The robot side of cotnav (paper Fig. 1): the live pipeline that runs per frame what the
//! batch commands do for a whole recording: the network's COT, the local BEV, the merge into the
//! global map and a plan from where the robot is to the goal (`cotnav run`).
//!
//! # Example
//!
//! An engine that predicts COT 1 everywhere, run over a tiny synthetic world:
//! ```
//! use cotnav_robot::engine::CotEngine;
//! use cotnav_robot::error::RobotError;
//! use cotnav_robot::live::{run_live, LiveOptions};
//! use cotnav_map::planner::PlanOptions;
//! struct Flat;
//! impl CotEngine for Flat {
//!     fn describe(&self) -> String { "flat".into() }
//!     fn predict(
//!         &mut self,
//!         _: &cotnav_data::Keyframe,
//!         s: &cotnav_train::samples::Sample,
//!     ) -> Result<Vec<f32>, RobotError> {
//!         Ok(vec![1.0; s.width * s.height])
//!     }
//! }
//! let dir = tempfile::tempdir().unwrap();
//! let config = cotnav_synth::SynthConfig::preset_with(cotnav_synth::Preset::Tiny, 1, Some(8));
//! let world = cotnav_synth::SynthPlan::new(&config, None).unwrap();
//! let written = world.write(&dir.path().join("w"), false, &|| {}).unwrap();
//! let dataset = cotnav_data::Dataset::open(&written.path).unwrap();
//! let end = dataset.trajectory.last().unwrap().world_t_base.translation();
//! let options = LiveOptions {
//!     goal: (end.x, end.y),
//!     replan_every: 4,
//!     resolution: 0.1,
//!     plan: PlanOptions { max_cot: 2.0, unknown_cost: None },
//!     rate: None,
//! };
//! let run = run_live(&dataset, &mut Flat, &options, &mut |_, _| Ok(())).unwrap();
//! assert_eq!(run.frames.len(), 8);
//! assert!(run.frames.last().unwrap().plan.is_some(), "the last frame replans");
//! ```

pub mod engine;
pub mod error;
pub mod live;
pub mod view;
