//! `graspcaps simulate`: simulated trials written as trial logs.

use std::path::PathBuf;

use super::*;

#[allow(clippy::too_many_arguments)]
pub fn run(
    scenario: graspcaps::sim::scene::Scenario,
    attempts: u32,
    seed: u64,
    out: PathBuf,
    catalog: Option<PathBuf>,
    model: Option<PathBuf>,
    json: bool,
    chunk_size: u64,
    rounds: Option<u32>,
    segmentation: graspcaps::grasp::Segmentation,
) -> Result<(), String> {
    use graspcaps::sim::trial::{self, AnnealingPlanner, ModelPlanner, Planner};
    let spec = trial::TrialSpec {
        scenario,
        attempts,
        seed,
        objects: objects(catalog.as_deref())?,
        chunk_size,
        rounds,
        segmentation,
    };
    let model = model
        .map(|m| graspcaps::model::Model::load(&m).map_err(|e| e.to_string()))
        .transpose()?;
    let mut planner: Box<dyn Planner> = match &model {
        Some(model) => Box::new(ModelPlanner {
            model,
            settings: Default::default(),
        }),
        None => Box::new(AnnealingPlanner::default()),
    };
    let file = std::fs::File::create(&out)
        .map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let start = std::time::Instant::now();
    let (_, results) = trial::run(std::io::BufWriter::new(file), &spec, planner.as_mut())?;
    let ok = results
        .iter()
        .filter(|r| r.outcome == graspcaps::log::Outcome::Success)
        .count();
    let seconds = start.elapsed().as_secs_f64();
    let rounds = trial::rounds(&results);
    let (round_success, cleared) = trial::clutter_summary(&rounds);
    if json {
        let rate = graspcaps::review::stats::Rate::of(ok as u32, results.len() as u32);
        let attempts: Vec<serde_json::Value> = results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "attempt": r.attempt,
                    "class": r.class,
                    "object_id": r.object_id,
                    "outcome": r.outcome.to_string(),
                    "reason": r.reason,
                    "planned_quality": r.quality,
                    "round": r.round,
                    "round_end": r.round_end,
                })
            })
            .collect();
        let summary = serde_json::json!({
            "log": out.display().to_string(),
            "scenario": scenario.name(),
            "seed": seed,
            "planner": planner.name(),
            "success": rate,
            "seconds": seconds,
            "attempts": attempts,
            "rounds": rounds,
            "finished_rounds": {
                "grasp_success": round_success,
                "percent_cleared": cleared,
            },
        });
        return print_json(&summary);
    }
    for r in &results {
        println!(
            "attempt {:>3}  {:<20} {:<10} {:<8} {}{}",
            r.attempt,
            r.class,
            r.object_id,
            r.outcome.to_string(),
            r.reason,
            r.quality
                .map_or(String::new(), |q| format!(" (planned quality {q:.2})"))
        );
    }
    for r in &rounds {
        println!(
            "round {:>3}  {} attempts, {} of {} objects cleared, {}",
            r.round,
            r.attempts,
            r.cleared,
            r.objects,
            r.ended.unwrap_or("cut short by --attempts")
        );
    }
    if let (Some(s), Some(c)) = (round_success.rate, cleared.rate) {
        println!(
            "finished rounds: grasp success {:.0}% of {}, {:.0}% of {} objects cleared",
            100.0 * s,
            round_success.attempts,
            100.0 * c,
            cleared.attempts
        );
    }
    println!(
        "{}: {} {} attempts with the {} planner, {ok} succeeded ({:.0}%), in {seconds:.1} s",
        out.display(),
        results.len(),
        scenario.name(),
        planner.name(),
        100.0 * ok as f64 / results.len().max(1) as f64,
    );
    Ok(())
}
