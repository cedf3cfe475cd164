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

/// The user's cache folders for graspcaps, in the order to try them: `$XDG_CACHE_HOME/graspcaps`,
/// then `~/.cache/graspcaps` (those whose variable is set). The attempt index and the embedded
/// model's copy live there.
pub fn cache_dirs() -> Vec<std::path::PathBuf> {
    use std::path::PathBuf;
    [
        std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from),
        std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")),
    ]
    .into_iter()
    .flatten()
    .map(|d| d.join("graspcaps"))
    .collect()
}
