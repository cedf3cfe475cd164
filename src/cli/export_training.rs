//! `graspcaps export-training`: a lab's labelled trials as a fine-tuning set.

use std::path::PathBuf;

use graspcaps::{grasp::Settings, labels::journal, perception::Segmentation, training};

use super::*;

// The export-training command's arguments (its help is the variant's doc comment).
#[derive(clap::Args)]
pub struct ExportTrainingArgs {
    /// Trial logs (MCAP files, rosbag2 bag folders, or folders of them).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Output file (safetensors, format graspcaps-attempts-1; docs/dataset.md).
    #[arg(long)]
    pub out: PathBuf,
    /// Share of the logs held out (whole logs, never single attempts).
    #[arg(long, default_value_t = 0.3, value_parser = share)]
    pub holdout: f64,
    /// How perception splits a pile's frame into segments (as `replay --segmentation`).
    #[arg(long, value_enum, default_value_t = Segmentation::default())]
    pub segmentation: Segmentation,
    /// Topic map (TOML) for logs whose topics, gripper joints or frames differ from the
    /// contract's (docs/trial-log.md; ready maps in topics/).
    #[arg(long, value_name = "FILE.toml")]
    pub topics: Option<PathBuf>,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A share: a number from 0 to 1.
fn share(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("a share from 0 to 1, not {s}"))
    }
}

/// The seed perception and the point sampling use (replay's).
const SEED: u64 = 1;

pub fn run(args: ExportTrainingArgs) -> anyhow::Result<()> {
    let ExportTrainingArgs {
        logs,
        out,
        holdout,
        segmentation,
        topics,
        json,
    } = args;
    let options = ReadOptions {
        topics: load_topics(topics)?,
        ..Default::default()
    };
    let paths = expand(&logs)?;
    let opened: Vec<TrialLog> = paths
        .iter()
        .map(|p| TrialLog::open(p, &options))
        .collect::<Result<_, _>>()?;
    let settings = Settings {
        segmentation,
        ..Settings::default()
    };
    let fingerprints: Vec<&str> = opened.iter().map(|l| l.fingerprint.as_str()).collect();
    let test = training::holdout(&fingerprints, holdout);
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let (mut views, mut skipped) = (Vec::new(), Vec::new());
    for (i, log) in opened.iter().enumerate() {
        let loaded = journal::load_log(log)?;
        for w in &loaded.warnings {
            eprintln!("{}: {w}", names[i]);
        }
        let (v, s) = training::export_log(log, i, &loaded.labels, test[i], &settings, SEED);
        views.extend(v);
        skipped.extend(s);
    }
    let summary = training::summarise(&views, &skipped, &names, &test);
    if json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary, &out)?;
    }
    training::write(&out, &views, &names, SEED)
        .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    Ok(())
}

fn print_summary(s: &training::Summary, out: &std::path::Path) -> anyhow::Result<()> {
    outln!(
        "{}: {} views ({} training, {} held out), outcomes from {} operator labels and {} records",
        out.display(),
        s.views,
        s.train,
        s.test,
        s.operator,
        s.recorded
    );
    outln!(
        "  held-out logs: {}",
        if s.held_out_logs.is_empty() {
            "none".to_string()
        } else {
            s.held_out_logs.join(", ")
        }
    );
    outln!("  {:<22} {:>9} {:>9}", "class", "successes", "failures");
    for (c, [ok, fail]) in &s.per_class {
        outln!("  {c:<22} {ok:>9} {fail:>9}");
    }
    if !s.skipped.is_empty() {
        outln!("  skipped {} attempts:", s.skipped.len());
        for (reason, n) in &s.skipped_by_reason {
            outln!("    {n:>4}  {reason}");
        }
    }
    Ok(())
}
