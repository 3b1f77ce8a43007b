//! What can go wrong on the robot side: each error names the file, the stage or the point.

use cotnav_data::DataError;
use cotnav_map::planner::PlanError;
use cotnav_train::error::TrainError;

/// An error of cotnav-robot.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// A recording's file could not be read, or an output written.
    #[error(transparent)]
    Data(#[from] DataError),
    /// The run or its network could not be loaded.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The goal or the robot's position is not plannable on the map at the first plan.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The network could not be run on a frame.
    #[error("inference: {0}")]
    Engine(String),
    /// An option is out of range (the message names it).
    #[error("{0}")]
    Option(String),
}
