//! graspcaps: replay, review and report robot grasping trials recorded as ROS 2 MCAP logs.
//!
//! The modules follow the data flow:
//! - [`log`]: trial logs (MCAP, ROS 2 CDR) to grasp attempts;
//! - [`info`]: what a log holds, for `graspcaps info`.

pub mod dataset;
pub mod evaluate;
pub mod grasp;
pub mod hostile;
pub mod info;
pub mod log;
pub mod model;
pub mod perception;
pub mod replay;
pub mod report;
#[cfg(feature = "rerun")]
pub mod rerun_export;
pub mod review;
pub mod sim;
