//! The body of each command: one file per command, each a `run` taking the command's
//! arguments; `main.rs` holds the command tree. The helpers below are shared by several commands.
//!
//! Errors are `anyhow` here and only here: each library layer has its own error type, and a
//! command reports whichever one ended it ([`finish`]). Output goes through [`out!`] and
//! [`outln!`], which hand a failed write back to the command: a reader that stopped early
//! (`graspcaps replay LOG --json | head -c 100`) ends the command quietly, with status 0.

/// `print!` that returns a failed write (a closed pipe) from the calling function.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)?
    }};
}

/// `println!` that returns a failed write (a closed pipe) from the calling function.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?
    }};
}

pub mod dataset;
pub mod evaluate;
pub mod export_training;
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
pub fn expand(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    Ok(graspcaps::log::file::bag::expand(paths)?)
}

/// The objects of `set` (`--objects`) with a user catalogue's added.
pub fn objects(
    set: graspcaps::sim::families::ObjectSet,
    catalog: Option<&std::path::Path>,
) -> anyhow::Result<Vec<std::sync::Arc<graspcaps::sim::objects::ObjectModel>>> {
    let mut objects = set.objects();
    if let Some(c) = catalog {
        objects.extend(graspcaps::sim::objects::load_catalog(c)?);
    }
    Ok(objects)
}

/// The objects of a user catalogue alone (`simulate --only-catalog`): a lab's own objects.
pub fn catalog_only(
    catalog: &std::path::Path,
) -> anyhow::Result<Vec<std::sync::Arc<graspcaps::sim::objects::ObjectModel>>> {
    let objects = graspcaps::sim::objects::load_catalog(catalog)?;
    if objects.is_empty() {
        anyhow::bail!(
            "{}: --only-catalog: the catalog has no objects to draw",
            catalog.display()
        );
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

/// A counter of replayed attempts whose total is not known beforehand, on stderr.
pub fn attempts_counter() -> indicatif::ProgressBar {
    indicatif::ProgressBar::new_spinner().with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} {spinner} {pos} attempts replayed",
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
    let mut dirs = graspcaps::cache::dirs();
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

pub fn load_topics(topics: Option<PathBuf>) -> anyhow::Result<TopicMap> {
    Ok(topics
        .map(|p| TopicMap::load(&p))
        .transpose()?
        .unwrap_or_default())
}

/// Prints `value` as pretty JSON on stdout (`--json`).
pub fn print_json(value: &impl serde::Serialize) -> anyhow::Result<()> {
    outln!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// Writes `bytes` to stdout (a text made whole first, such as a completion script).
pub fn print_bytes(bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(bytes)?;
    stdout.flush()?;
    Ok(())
}

/// Whether `e` is a write to a reader that has gone (a closed pipe).
pub fn reader_gone(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Exit status of a command: failure with its message on stderr; success, silent, when what
/// ended it was a reader that stopped early.
pub fn finish(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if reader_gone(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
