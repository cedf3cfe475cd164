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

/// The default model, embedded in the binary so that an installed `graspcaps` works from any
/// folder; its SHA-256 is in `--version`.
static EMBEDDED_MODEL: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/graspcaps.onnx"
));
pub const MODEL_SHA256: &str = env!("GRASPCAPS_MODEL_SHA256");

/// The default model: `models/graspcaps.onnx` under the working folder when there is one (a
/// checkout), else the embedded copy, written once to the cache folder
/// (`$XDG_CACHE_HOME/graspcaps` or `~/.cache/graspcaps`, else the temporary folder) under its
/// SHA-256, so replay caches keyed by the model's path stay valid.
pub fn default_model() -> PathBuf {
    let here = PathBuf::from("models/graspcaps.onnx");
    if here.is_file() {
        return here;
    }
    let name = format!("graspcaps-{}.onnx", &MODEL_SHA256[..16]);
    let mut dirs = graspcaps::cache_dirs();
    dirs.push(std::env::temp_dir().join("graspcaps"));
    for dir in dirs {
        let path = dir.join(&name);
        if std::fs::metadata(&path).is_ok_and(|m| m.len() == EMBEDDED_MODEL.len() as u64) {
            return path;
        }
        // Written under a temporary name and renamed: never half a model.
        let tmp = dir.join(format!("{name}.{}.tmp", std::process::id()));
        let written = std::fs::create_dir_all(&dir)
            .and_then(|_| std::fs::write(&tmp, EMBEDDED_MODEL))
            .and_then(|_| std::fs::rename(&tmp, &path));
        if written.is_ok() {
            return path;
        }
        let _ = std::fs::remove_file(&tmp);
    }
    // Nowhere to write: the error loading this path names it.
    here
}

/// The paper's ablated baseline beside the default model in a checkout (not embedded).
pub fn baseline_model() -> PathBuf {
    let here = PathBuf::from("models/baseline.onnx");
    if here.is_file() {
        here
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/baseline.onnx")
    }
}

pub fn load_topics(topics: Option<PathBuf>) -> Result<TopicMap, String> {
    Ok(topics
        .map(|p| TopicMap::load(&p))
        .transpose()
        .map_err(|e| e.to_string())?
        .unwrap_or_default())
}

/// Prints `value` as pretty JSON on stdout (`--json`).
pub fn print_json(value: &impl serde::Serialize) -> Result<(), String> {
    println!(
        "{}",
        serde_json::to_string_pretty(value).map_err(|e| e.to_string())?
    );
    Ok(())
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
