//! `graspcaps review`: open the logs and run the terminal UI.

use std::path::PathBuf;

use super::*;

pub fn run(
    logs: Vec<PathBuf>,
    model: Option<PathBuf>,
    no_model: bool,
    topics: Option<PathBuf>,
) -> Result<(), String> {
    let logs = if logs.is_empty() {
        let here = PathBuf::from("trials");
        vec![if here.is_dir() {
            here
        } else {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("trials")
        }]
    } else {
        logs
    };
    let options = ReadOptions {
        topics: load_topics(topics)?,
        ..Default::default()
    };
    let opened = expand(&logs)?
        .iter()
        .map(|p| TrialLog::open(p, &options).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err("review needs a terminal (stdout is not a TTY)".into());
    }
    let model = if no_model {
        None
    } else {
        Some(model.unwrap_or_else(default_model))
    };
    graspcaps::review::run(opened, model)
}
