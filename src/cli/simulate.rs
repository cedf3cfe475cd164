//! `graspcaps simulate`: simulated trials written as trial logs.

use std::path::PathBuf;

use graspcaps::perception::Segmentation;

use super::*;

// The simulate command's arguments (its help is the variant's doc comment).
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// One object on the table at a time, or piles of five.
    #[arg(long, value_enum)]
    pub scenario: graspcaps::sim::scene::Scenario,
    /// Grasp attempts to record.
    #[arg(long, default_value_t = 8)]
    pub attempts: u32,
    /// Seed of the scenes, the camera noise and the planner (the same seed, the same log).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output trial log (MCAP).
    #[arg(long)]
    pub out: PathBuf,
    /// Extra objects (TOML catalog of OBJ/STL meshes) added to the built-in ones.
    #[arg(long)]
    pub catalog: Option<PathBuf>,
    /// The simulator's own objects to draw from: `builtin` (the 90 every log before 2026-12-17
    /// drew), `extended` (with the training families: 162), or `held-out` (the families no
    /// model trains on: 64).
    #[arg(long, value_enum, default_value = "builtin")]
    pub objects: graspcaps::sim::families::ObjectSet,
    /// Draw only the catalog's objects, none of the built-in ones (a lab's own objects).
    #[arg(long, requires = "catalog")]
    pub only_catalog: bool,
    /// Plan grasps with this ONNX model instead of the annealing planner.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Print the attempts and the totals as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Bytes of messages per MCAP chunk (rosbag2 writes 1 MiB).
    #[arg(long, default_value_t = 4 << 20, value_parser = clap::value_parser!(u64).range(1024..))]
    pub chunk_size: u64,
    /// Piles: stop after this many clutter-removal rounds (a round ends when the pile is
    /// cleared, no grasp is found, or two attempts in a row fail); --attempts still caps
    /// the attempts.
    #[arg(long)]
    pub rounds: Option<u32>,
    /// Piles: how perception splits the frame into the segments the planner chooses from
    /// (as `replay --segmentation`; `auto` is `surface` here).
    #[arg(long, value_enum, default_value_t = Segmentation::default())]
    pub segmentation: Segmentation,
    /// The gripper's grip in newtons: the execution test lifts the object's weight (times 1.5
    /// for the lift's acceleration) with at most this squeeze, and the planners judge grasps so
    /// (the Franka Hand's rated continuous force by default).
    #[arg(long, default_value_t = graspcaps::grasp::gripper::DEFAULT_FORCE_N, value_parser = positive_newtons)]
    pub grip_force: f32,
    /// The camera: `xtion-rig` (the fixed Xtion every log before 2026-12-17 had), `any` (a
    /// named sensor drawn from the seed), a sensor's name (primesense, d435-640, d435-1280,
    /// d435-aligned-640, d435-aligned-1280, d415-640, d415-1280, azure-kinect-nfov; its pose
    /// drawn from the seed), or a TOML file with intrinsics and a pose (docs/simulation.md).
    /// One camera for the whole trial, as a rig has.
    #[arg(long, default_value = "xtion-rig", value_parser = camera_choice)]
    pub camera: graspcaps::sim::sensor::CameraChoice,
}

/// `--camera`: a camera choice, or an error naming the file or the unknown name.
pub(crate) fn camera_choice(s: &str) -> Result<graspcaps::sim::sensor::CameraChoice, String> {
    graspcaps::sim::sensor::CameraChoice::parse(s).map_err(|e| e.to_string())
}

/// A grip force: a positive, finite number of newtons.
fn positive_newtons(s: &str) -> Result<f32, String> {
    let v: f32 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!(
            "a grip must be a positive number of newtons, not {s}"
        ))
    }
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    let SimulateArgs {
        scenario,
        attempts,
        seed,
        out,
        catalog,
        objects: object_set,
        only_catalog,
        model,
        json,
        chunk_size,
        rounds,
        segmentation,
        grip_force,
        camera,
    } = args;
    use graspcaps::{
        grasp::planner::{AnnealingPlanner, ModelPlanner, Planner},
        sim::trial,
    };
    let spec = trial::TrialSpec {
        scenario,
        attempts,
        seed,
        objects: match (&catalog, only_catalog) {
            (Some(c), true) => catalog_only(c)?,
            _ => objects(object_set, catalog.as_deref())?,
        },
        chunk_size,
        rounds,
        segmentation,
        grip_n: grip_force,
        camera,
    };
    let model = model
        .map(|m| graspcaps::model::Model::load(&m))
        .transpose()?;
    let mut planner: Box<dyn Planner> = match &model {
        Some(model) => Box::new(ModelPlanner {
            model,
            settings: Default::default(),
        }),
        None => Box::new(AnnealingPlanner::default()),
    };
    let file = std::fs::File::create(&out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", out.display()))?;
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
        let rate = graspcaps::stats::Rate::of(ok as u32, results.len() as u32);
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
        outln!(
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
        outln!(
            "round {:>3}  {} attempts, {} of {} objects cleared, {}",
            r.round,
            r.attempts,
            r.cleared,
            r.objects,
            r.ended.unwrap_or("cut short by --attempts")
        );
    }
    if let (Some(s), Some(c)) = (round_success.rate, cleared.rate) {
        outln!(
            "finished rounds: grasp success {:.0}% of {}, {:.0}% of {} objects cleared",
            100.0 * s,
            round_success.attempts,
            100.0 * c,
            cleared.attempts
        );
    }
    outln!(
        "{}: {} {} attempts with the {} planner, {ok} succeeded ({:.0}%), in {seconds:.1} s",
        out.display(),
        results.len(),
        scenario.name(),
        planner.name(),
        100.0 * ok as f64 / results.len().max(1) as f64,
    );
    Ok(())
}
