//! `graspcaps replay`: each attempt through perception and the network, optionally to Rerun.

use std::path::PathBuf;

use super::*;

/// Where `replay` sends a Rerun recording, if anywhere.
#[cfg(feature = "rerun")]
pub type RerunSink = graspcaps::rerun_export::Sink;
#[cfg(not(feature = "rerun"))]
pub type RerunSink = ();

pub fn rerun_sink(
    file: Option<PathBuf>,
    connect: Option<String>,
) -> anyhow::Result<Option<RerunSink>> {
    #[cfg(feature = "rerun")]
    {
        use graspcaps::rerun_export::Sink;
        Ok(file.map(Sink::File).or(connect.map(Sink::Connect)))
    }
    #[cfg(not(feature = "rerun"))]
    match (file, connect) {
        (None, None) => Ok(None),
        _ => anyhow::bail!(
            "this graspcaps was built without Rerun support; rebuild with `cargo build --release --features rerun`"
        ),
    }
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    log: PathBuf,
    model: Option<PathBuf>,
    json: bool,
    permutations: usize,
    segmentation: graspcaps::perception::Segmentation,
    no_cache: bool,
    topics: Option<PathBuf>,
    rerun: Option<RerunSink>,
) -> anyhow::Result<()> {
    use graspcaps::{grasp::Settings, model::Model, replay};
    let options = ReadOptions {
        topics: load_topics(topics)?,
        index: !no_cache,
        ..Default::default()
    };
    let log = TrialLog::open(&log, &options)?;
    let model = Model::load(&model.unwrap_or_else(default_model))?;
    let settings = Settings {
        permutations,
        segmentation,
        ..Settings::default()
    };
    let show = !json && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let r = replay::replay(&log, &model, &settings, 1, !no_cache, &mut |done, total| {
        if show {
            eprint!("\rreplaying {done}/{total} attempts");
        }
    });
    if show {
        eprintln!();
    }
    #[cfg(feature = "rerun")]
    if let Some(sink) = &rerun {
        use graspcaps::rerun_export;
        let rec = rerun_export::open(sink)?;
        let done = rerun_export::export(&rec, &log, &r)?;
        rerun_export::finish(&rec, std::time::Duration::from_secs(10))?;
        for p in &done.problems {
            eprintln!("rerun: {p}");
        }
        eprintln!(
            "rerun: {} attempts, {} entities, {} log calls -> {}",
            done.attempts,
            done.entities.len(),
            done.calls,
            match sink {
                rerun_export::Sink::File(p) => p.display().to_string(),
                rerun_export::Sink::Connect(a) => a.clone(),
            }
        );
    }
    #[cfg(not(feature = "rerun"))]
    let _ = rerun;
    if json {
        print_replay_json(&r)
    } else {
        print_replay_text(&log, &model, &r)
    }
}

/// The replay as one JSON object: the model and every attempt's prediction, grasp and time.
fn print_replay_json(r: &graspcaps::replay::Replay) -> anyhow::Result<()> {
    let attempts: Vec<serde_json::Value> = r
        .attempts
        .iter()
        .map(|a| {
            serde_json::json!({
                "attempt": a.attempt,
                "predicted_class": a.predicted_class,
                "votes": a.votes.iter().map(|(c, n)| (c.clone(), serde_json::json!(n))).collect::<serde_json::Map<_, _>>(),
                "grasp": a.grasp,
                "problem": a.problem,
                "ms": a.ms,
            })
        })
        .collect();
    outln!(
        "{}",
        serde_json::json!({"model": r.model, "model_sha256": r.model_sha256, "attempts": attempts})
    );
    Ok(())
}

/// The replay as text: a line per attempt with the true and predicted class, the votes, the
/// grasp and the time.
fn print_replay_text(
    log: &TrialLog,
    model: &graspcaps::model::Model,
    r: &graspcaps::replay::Replay,
) -> anyhow::Result<()> {
    outln!(
        "{} with {} ({} {}, held-out accuracy {})",
        log.path().display(),
        r.model,
        model.meta.arch,
        model.meta.preset,
        model
            .meta
            .test_accuracy
            .map_or("unknown".into(), |a| format!("{:.1}%", a * 100.0))
    );
    for (a, rec) in r.attempts.iter().zip(&log.attempts) {
        // The grasped object's class when the log names it, else every recorded class.
        let grasped = rec
            .object_id
            .as_ref()
            .and_then(|id| rec.objects.iter().find(|o| &o.id == id));
        let truth = match grasped {
            Some(o) => o.class.clone(),
            None if rec.classes.is_empty() => "-".to_string(),
            None => rec.classes.join(","),
        };
        let votes: Vec<String> = a
            .votes
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(c, n)| format!("{c} {n}"))
            .collect();
        out!(
            "  attempt {:>3}  true {truth:<20} predicted {:<20} votes [{}]",
            a.attempt,
            a.predicted_class.as_deref().unwrap_or("-"),
            votes.join(", ")
        );
        match &a.grasp {
            Some(g) => out!(
                "  grasp ({:.3}, {:.3}, {:.3}) m q ({:.3}, {:.3}, {:.3}, {:.3}) width {:.3} m quality {:.2}{}",
                g.position[0],
                g.position[1],
                g.position[2],
                g.orientation_xyzw[0],
                g.orientation_xyzw[1],
                g.orientation_xyzw[2],
                g.orientation_xyzw[3],
                g.width,
                g.quality,
                if g.fallback_rank > 0 {
                    format!(" (rank {})", g.fallback_rank)
                } else {
                    String::new()
                }
            ),
            None => out!("  no grasp"),
        }
        if let Some(p) = &a.problem {
            out!("  ({p})");
        }
        outln!("  {:.0} ms", a.ms);
    }
    Ok(())
}
