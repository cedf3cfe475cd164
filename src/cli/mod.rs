//! The body of each command: one file per command, each a `run` taking the command's
//! arguments; `main.rs` holds the command tree. The helpers below are shared by several commands.

pub mod dataset;
pub mod evaluate;
pub mod info;
pub mod replay;
pub mod report;
pub mod review;
pub mod simulate;

use std::{path::PathBuf, process::ExitCode};

use graspcaps::{
    info::Info,
    log::{ReadOptions, TopicMap, TrialLog},
};

/// Expands directories into the `*.mcap` files they hold (sorted).
pub fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    graspcaps::log::bag::expand(paths)
}

pub fn objects(
    catalog: Option<&std::path::Path>,
) -> Result<Vec<std::sync::Arc<graspcaps::sim::objects::ObjectModel>>, String> {
    let mut objects = graspcaps::sim::objects::builtin_catalog();
    if let Some(c) = catalog {
        objects.extend(graspcaps::sim::objects::load_catalog(c)?);
    }
    Ok(objects)
}

/// A progress bar over `n` views, on stderr.
pub fn views_bar(n: usize) -> indicatif::ProgressBar {
    indicatif::ProgressBar::new(n as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} views, {eta} left",
        )
        .expect("template"),
    )
}

/// The bundled model: `models/graspcaps.onnx` under the working directory, else in the source tree.
pub fn default_model() -> PathBuf {
    let here = PathBuf::from("models/graspcaps.onnx");
    if here.exists() {
        here
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/graspcaps.onnx")
    }
}

pub fn load_topics(topics: Option<PathBuf>) -> Result<TopicMap, String> {
    Ok(topics
        .map(|p| TopicMap::load(&p))
        .transpose()
        .map_err(|e| e.to_string())?
        .unwrap_or_default())
}

/// Exit status of a command: failure with its message on stderr.
pub fn finish(result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
