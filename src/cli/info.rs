//! `graspcaps info`: what each log holds.

use std::path::PathBuf;

use super::*;

pub fn run(
    logs: Vec<PathBuf>,
    topics: Option<PathBuf>,
    json: bool,
    fast: bool,
    linear: bool,
    no_cache: bool,
) -> ExitCode {
    let topics = match topics.map(|p| TopicMap::load(&p)).transpose() {
        Ok(t) => t.unwrap_or_default(),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let files = match expand(&logs) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let options = ReadOptions {
        topics,
        validate_all: !fast,
        force_linear: linear,
        index: !no_cache,
        ..Default::default()
    };
    let mut failed = false;
    for f in files {
        match TrialLog::open(&f, &options) {
            Ok(log) => {
                let info = Info::of(&log);
                if json {
                    println!("{}", info.to_json());
                } else {
                    print!("{}", info.to_text());
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
