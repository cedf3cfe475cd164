//! The `graspcaps` command line.

use std::{path::PathBuf, process::ExitCode};

use clap::{Parser, Subcommand};
mod cli;

use cli::finish;

/// mimalloc keeps and reuses the large tensors every forward pass allocates, where the system
/// allocator maps and unmaps them each time (page faults were about a tenth of a paper-size
/// batch-8 pass; `examples/infer_loop.rs` ran it about 17% faster with mimalloc).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `--version`: the crate's version and the embedded default model's SHA-256.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (default model graspcaps.onnx, embedded, sha256 ",
    env!("GRASPCAPS_MODEL_SHA256"),
    ")"
);

#[derive(Parser)]
#[command(
    name = "graspcaps",
    version = VERSION,
    about = "Replay, review and report robot grasping trials recorded as ROS 2 MCAP logs",
    help_expected = true
)]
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
        /// Read the logs afresh instead of from the attempt index kept next to them (which is
        /// then rewritten).
        #[arg(long)]
        no_cache: bool,
    },
    /// Review attempts in a terminal UI: step through them, label outcomes and true classes,
    /// watch per-class statistics. Without arguments: the sample logs in trials/.
    Review {
        /// Trial logs: MCAP files, rosbag2 bag folders, or folders of them (default: the sample
        /// trials in trials/).
        logs: Vec<PathBuf>,
        /// The ONNX model for predictions (default: the bundled models/graspcaps.onnx); given twice
        /// or more, each replays the attempts and `m` switches which one's predictions are shown.
        #[arg(long)]
        model: Vec<PathBuf>,
        /// Review without running the network.
        #[arg(long)]
        no_model: bool,
        /// Topic map (TOML) for logs whose topics, gripper joints or frames differ from the
        /// contract's (docs/trial-log.md; ready maps in topics/).
        #[arg(long, value_name = "FILE.toml")]
        topics: Option<PathBuf>,
        /// Follow the named log files while they are recorded: attempts appear as the recorder
        /// appends them, an attempt not yet ended is shown in progress.
        #[arg(long)]
        follow: bool,
    },
    /// Replay each attempt's depth frame through perception and the network: predicted class with
    /// votes, the chosen grasp and the time taken. Results are cached next to the log.
    Replay {
        /// The trial log: an MCAP file or a rosbag2 bag folder.
        log: PathBuf,
        /// The ONNX model (default: the bundled models/graspcaps.onnx).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Print one JSON object (every attempt) instead of text.
        #[arg(long)]
        json: bool,
        /// Permutations of 1024 points per attempt (majority vote).
        #[arg(long, default_value_t = 8)]
        permutations: usize,
        /// Recompute even when a matching replay cache (and attempt index) exists.
        #[arg(long)]
        no_cache: bool,
        /// How the objects above the table are split: `auto` (by each attempt's scenario:
        /// `surface` for a pile, `voxel` otherwise), `voxel` (voxel connectivity; touching
        /// objects merge), `convex` (locally convex patches: touching objects come apart,
        /// curved ones may split) or `surface` (on the depth image's pixel grid);
        /// docs/perception.md has the measured figures.
        #[arg(long, value_enum, default_value_t = graspcaps::perception::Segmentation::default())]
        segmentation: graspcaps::perception::Segmentation,
        /// Topic map (TOML) for logs whose topics, gripper joints or frames differ from the
        /// contract's (docs/trial-log.md; ready maps in topics/).
        #[arg(long, value_name = "FILE.toml")]
        topics: Option<PathBuf>,
        /// Also write the replay as a Rerun recording (.rrd) to open in the Rerun viewer
        /// (needs the `rerun` cargo feature).
        #[arg(long, value_name = "FILE.rrd")]
        rerun: Option<PathBuf>,
        /// Also stream the replay to a running Rerun viewer, e.g.
        /// rerun+http://127.0.0.1:9876/proxy (needs the `rerun` cargo feature).
        #[arg(long, value_name = "ADDR", conflicts_with = "rerun")]
        rerun_connect: Option<String>,
    },
    /// Write success reports: per-class grasp success and classification accuracy with 95%
    /// Wilson intervals per scenario and overall, confusion matrices, piles cleared, and the
    /// per-attempt table, as Markdown, HTML, CSV and JSON. Outcomes come from operator labels,
    /// else from the log.
    Report {
        /// MCAP trial logs (directories are searched for *.mcap).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Formats to write (comma-separated).
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "md,html,csv,json"
        )]
        format: Vec<graspcaps::report::render::Format>,
        /// Models to replay and compare side by side (repeat the option; default: the bundled
        /// models/graspcaps.onnx).
        #[arg(long)]
        model: Vec<PathBuf>,
        /// Report outcomes only, without replaying any model.
        #[arg(long, conflicts_with = "model")]
        no_model: bool,
        /// Permutations of 1024 points per attempt (majority vote).
        #[arg(long, default_value_t = 8)]
        permutations: usize,
        /// Topic map (TOML) for logs whose topics, gripper joints or frames differ from the
        /// contract's (docs/trial-log.md; ready maps in topics/).
        #[arg(long, value_name = "FILE.toml")]
        topics: Option<PathBuf>,
    },
    /// Run a simulated trial and record it as a trial log.
    Simulate(cli::simulate::SimulateArgs),
    /// Simulated grasp success on held-out views of the dataset, by the execution test: each
    /// model's grasp (the replay's pipeline), the annealing planner's and the oracle's, with 95%
    /// intervals and a paired test of the first two models (docs/model.md).
    Evaluate(cli::evaluate::EvaluateArgs),
    /// Generate the grasp dataset the model is trained on: views of the catalog's objects with
    /// per-point grasp labels from the execution test (docs/dataset.md).
    Dataset(cli::dataset::DatasetArgs),
    /// Export the labelled attempts of trial logs as a fine-tuning set: each attempt's segment cut
    /// and prepared as replay does, its true class, its executed grasp and outcome (the operator's
    /// label, else the log's record); whole logs held out (docs/dataset.md).
    ExportTraining(cli::export_training::ExportTrainingArgs),
    /// Print a shell completion script, e.g. `graspcaps completions bash >
    /// ~/.local/share/bash-completion/completions/graspcaps`.
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff), e.g. `graspcaps man > ~/.local/share/man/man1/graspcaps.1`.
    Man,
}

fn main() -> ExitCode {
    // SAFETY: first thing in main, before any other thread.
    unsafe { graspcaps::model::keep_freed_memory() };
    let cli = Cli::parse();
    match cli.command {
        Command::Review {
            logs,
            model,
            no_model,
            topics,
            follow,
        } => finish(cli::review::run(logs, model, no_model, topics, follow)),
        Command::Replay {
            log,
            model,
            json,
            permutations,
            no_cache,
            segmentation,
            topics,
            rerun,
            rerun_connect,
        } => finish(
            cli::replay::rerun_sink(rerun, rerun_connect).and_then(|sink| {
                cli::replay::run(
                    log,
                    model,
                    json,
                    permutations,
                    segmentation,
                    no_cache,
                    topics,
                    sink,
                )
            }),
        ),
        Command::Report {
            logs,
            out,
            format,
            model,
            no_model,
            permutations,
            topics,
        } => finish(cli::report::run(
            logs,
            out,
            format,
            model,
            no_model,
            permutations,
            topics,
        )),
        Command::Simulate(args) => finish(cli::simulate::run(args)),
        Command::Evaluate(args) => finish(cli::evaluate::run(args)),
        Command::Dataset(args) => finish(cli::dataset::run(args)),
        Command::ExportTraining(args) => finish(cli::export_training::run(args)),
        Command::Info {
            logs,
            topics,
            json,
            fast,
            linear,
            no_cache,
        } => match cli::info::run(logs, topics, json, fast, linear, no_cache) {
            // A log that could not be opened: failure, after the others were listed.
            Ok(opened_all) if !opened_all => ExitCode::FAILURE,
            // Bad arguments (the topic map, the paths): status 2, as before any log is read.
            Err(e) if !cli::reader_gone(&e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
            other => finish(other.map(|_| ())),
        },
        Command::Completions { shell } => {
            // Made whole, then written: clap's generator panics on a failed write.
            let mut cmd = <Cli as clap::CommandFactory>::command();
            let mut script = Vec::new();
            clap_complete::generate(shell, &mut cmd, "graspcaps", &mut script);
            finish(cli::print_bytes(&script))
        }
        Command::Man => {
            let cmd = <Cli as clap::CommandFactory>::command();
            let mut page = Vec::new();
            finish(
                clap_mangen::Man::new(cmd)
                    .render(&mut page)
                    .map_err(|e| anyhow::anyhow!("writing the manual page: {e}"))
                    .and_then(|()| cli::print_bytes(&page)),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    /// The command tree is well formed, and every argument of every command has help text.
    #[test]
    fn every_argument_has_help() {
        fn missing(cmd: &clap::Command, path: &str, out: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                if a.get_help().is_none() && !matches!(a.get_id().as_str(), "help" | "version") {
                    out.push(format!("{path} {}", a.get_id()));
                }
            }
            for sub in cmd.get_subcommands() {
                if sub.get_about().is_none() {
                    out.push(format!("{path} {} (no about)", sub.get_name()));
                }
                missing(sub, &format!("{path} {}", sub.get_name()), out);
            }
        }
        let cmd = <super::Cli as clap::CommandFactory>::command();
        cmd.clone().debug_assert();
        let mut out = Vec::new();
        missing(&cmd, "graspcaps", &mut out);
        assert!(out.is_empty(), "arguments without help: {out:?}");
    }
}
