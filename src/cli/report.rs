//! `graspcaps report`: success reports over logs.

use std::path::PathBuf;

use super::*;

#[allow(clippy::too_many_arguments)]
pub fn run(
    logs: Vec<PathBuf>,
    out: PathBuf,
    formats: Vec<graspcaps::report::render::Format>,
    models: Vec<PathBuf>,
    no_model: bool,
    permutations: usize,
    topics: Option<PathBuf>,
) -> anyhow::Result<()> {
    use graspcaps::{grasp::Settings, report};
    let options = ReadOptions {
        topics: load_topics(topics)?,
        index: true,
        ..Default::default()
    };
    let models = match (no_model, models.is_empty()) {
        (true, _) => vec![],
        (false, true) => vec![default_model()],
        (false, false) => models,
    };
    let settings = Settings {
        permutations,
        ..Settings::default()
    };
    let show = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let g = report::gather::gather(
        &expand(&logs)?,
        &models,
        &options,
        &settings,
        &mut |m, d, n| {
            if show {
                eprint!("\rreplaying with {m}: {d}/{n} attempts");
            }
        },
    )?;
    if show && !models.is_empty() {
        eprintln!();
    }
    let r = g.report(report::Tolerance::default());
    for n in &r.not_opened {
        eprintln!("warning: not opened, listed in the report: {}", n.error);
    }
    for path in report::gather::write(&r, &out, &formats)? {
        outln!("wrote {}", path.display());
    }
    outln!(
        "{} attempts; grasp success {}",
        r.attempts.len(),
        report::render::rate(&r.success.overall.rate)
    );
    for m in &r.per_model {
        outln!(
            "  {}: classification {}",
            m.model,
            report::render::rate(&m.accuracy)
        );
    }
    Ok(())
}
