//! `graspcaps review`: open the logs and run the terminal UI.

use std::path::PathBuf;

use super::*;

pub fn run(
    logs: Vec<PathBuf>,
    models: Vec<PathBuf>,
    no_model: bool,
    topics: Option<PathBuf>,
    follow: bool,
) -> anyhow::Result<()> {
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
            let (f, log) = graspcaps::log::follow::Follower::open(p, &options)?;
            opened.push(log);
            followers.push((i, f));
        }
    }
    // Logs are opened in the background (a log that fails to open is listed with its error; the
    // rest still load), so an archive's list shows at once.
    let loader = if follow {
        None
    } else {
        Some(graspcaps::review::loader::spawn(expand(&logs)?, options))
    };
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        anyhow::bail!("review needs a terminal (stdout is not a TTY)");
    }
    let models = if no_model {
        Vec::new()
    } else if models.is_empty() {
        vec![default_model()]
    } else {
        models
    };
    Ok(graspcaps::review::run(
        opened,
        loader,
        models,
        followers,
        Vec::new(),
    )?)
}
