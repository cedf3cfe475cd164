//! The integration tests, one module per area, in one binary so that a cold build links
//! tract, rapier and ratatui once. Shared helpers are in `common`.

mod common;

mod architecture;
mod cli_info;
mod evaluate;
mod follow;
mod hostile;
mod index;
mod install;
mod memory;
mod model;
mod pipes;
mod reader;
mod real_frames;
mod real_rigs;
mod report;
#[cfg(feature = "rerun")]
mod rerun_export;
mod review_ui;
mod segmentation;
mod simulate;
mod training;
