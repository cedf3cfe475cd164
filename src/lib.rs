//! graspcaps: replay, review and report robot grasping trials recorded as ROS 2 MCAP logs.
//!
//! The modules follow the data flow, and every import points down it (`ARCHITECTURE.md`; the
//! test `architecture::imports_point_down_the_data_flow` checks it):
//!
//! 1. below everything, what every layer may use: [`stats`] (rates with Wilson intervals, the
//!    McNemar test), [`classes`] (the eight shape classes), [`cache`] (the cache folders) and
//!    [`geom`] (the vector and pose vocabulary and its conversions) and [`sets`] (union-find);
//! 2. [`log`]: trial logs (MCAP, ROS 2 CDR or ROS 1) to grasp attempts, and contract logs written;
//! 3. [`perception`]: a depth frame to the objects on the table and the network's input;
//!    [`labels`]: the operator's label journal and what labels come to;
//! 4. [`model`]: the network, run with tract; [`info`]: what a log holds, and the work cell
//!    perception sees in it;
//! 5. [`grasp`]: the network's outputs to one grasp, the gripper, the observed-scene judge, the
//!    planners;
//! 6. [`replay`] (a log's attempts through perception and the network) and [`sim`] (simulated
//!    trials and the execution test);
//! 7. [`review`] (the terminal UI), [`report`] (success reports), [`dataset`] (the training
//!    set), [`real_frames`] (the real-frame benchmark: replays scored against people's masks)
//!    and `rerun_export` (feature `rerun`);
//! 8. [`evaluate`] (simulated success of the models on held-out views), [`training`] (a lab's
//!    labelled trials as a fine-tuning set) and [`sensor_compare`] (rendered depth against the
//!    real frames);
//! 9. [`hostile`] (every parser a file reaches, for the fuzzers); the command line is the binary.

pub mod cache;
pub mod classes;
pub mod geom;
pub mod sets;
pub mod stats;

pub mod log;

pub mod labels;
pub mod perception;

pub mod info;
pub mod model;

pub mod grasp;

pub mod replay;
pub mod sim;

pub mod dataset;
pub mod real_frames;
pub mod report;
#[cfg(feature = "rerun")]
pub mod rerun_export;
pub mod review;
pub mod sensor_compare;

pub mod evaluate;
pub mod training;

pub mod hostile;
