//! The `graspcaps` command line.

use std::{path::PathBuf, process::ExitCode};

use clap::{Parser, Subcommand};
use graspcaps::{
    info::Info,
    log::{ReadOptions, TopicMap, TrialLog},
};

#[derive(Parser)]
#[command(name = "graspcaps", version, about = "Replay, review and report robot grasping trials recorded as ROS 2 MCAP logs")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List a log's channels, time span and grasp attempts, with warnings about what is wrong.
    Info {
        /// MCAP trial logs (directories are searched for *.mcap).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Topic map (TOML) overriding the contract's default topics, joint and frames.
        #[arg(long)]
        topics: Option<PathBuf>,
        /// Print one JSON object per log instead of text.
        #[arg(long)]
        json: bool,
        /// Skip validating the depth images (only locate them), as replay does.
        #[arg(long)]
        fast: bool,
        /// Ignore the summary section and scan the file linearly.
        #[arg(long)]
        linear: bool,
    },
}

/// Expands directories into the `*.mcap` files they hold (sorted).
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: cannot list directory: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "mcap"))
                .collect();
            if found.is_empty() {
                return Err(format!("{}: no .mcap files in this directory", p.display()));
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Info { logs, topics, json, fast, linear } => {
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
            let options = ReadOptions { topics, validate_all: !fast, force_linear: linear, ..Default::default() };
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
            if failed { ExitCode::FAILURE } else { ExitCode::SUCCESS }
        }
    }
}
