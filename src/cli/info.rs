//! `graspcaps info`: what each log holds.

use std::path::PathBuf;

use super::*;

/// Prints what each log holds; `Ok(false)` when a log could not be opened (each named on
/// stderr), an error when the topic map or the paths are wrong.
pub fn run(
    logs: Vec<PathBuf>,
    topics: Option<PathBuf>,
    json: bool,
    fast: bool,
    linear: bool,
    no_cache: bool,
) -> anyhow::Result<bool> {
    let options = ReadOptions {
        topics: load_topics(topics)?,
        validate_all: !fast,
        force_linear: linear,
        index: !no_cache,
        ..Default::default()
    };
    let mut opened_all = true;
    for f in expand(&logs)? {
        match TrialLog::open(&f, &options) {
            Ok(log) => {
                let info = Info::of(&log);
                if json {
                    outln!("{}", info.to_json());
                } else {
                    out!("{}", info.to_text());
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                opened_all = false;
            }
        }
    }
    Ok(opened_all)
}
