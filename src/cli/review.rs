//! `graspcaps review`: open the logs and run the terminal UI.

use std::path::PathBuf;

use super::*;

pub fn run(
    logs: Vec<PathBuf>,
    model: Option<PathBuf>,
    no_model: bool,
    topics: Option<PathBuf>,
    follow: bool,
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
        index: true,
        ..Default::default()
    };
    let mut opened = Vec::new();
    let mut followers = Vec::new();
    if follow {
        for (i, p) in logs.iter().enumerate() {
            let (f, log) =
                graspcaps::log::follow::Follower::open(p, &options).map_err(|e| e.to_string())?;
            opened.push(log);
            followers.push((i, f));
        }
    }
    // A log that fails to open is listed with its error; the rest still load.
    let mut failed = Vec::new();
    if !follow {
        for p in expand(&logs)? {
            match TrialLog::open(&p, &options) {
                Ok(log) => opened.push(log),
                Err(e) => failed.push(format!("not opened: {e}")),
            }
        }
        if opened.is_empty() {
            return Err(failed.join("\n"));
        }
    }
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err("review needs a terminal (stdout is not a TTY)".into());
    }
    let model = if no_model {
        None
    } else {
        Some(model.unwrap_or_else(default_model))
    };
    graspcaps::review::run(opened, model, followers, failed)
}
