//! `graspcaps evaluate`: every model and the planner on held-out simulated views, scored by the
//! execution test.

use std::path::PathBuf;

use graspcaps::perception::Segmentation;

use super::*;

// The evaluate command's arguments (its help is the variant's doc comment).
#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// ONNX models, repeatable (default: the bundled models/graspcaps.onnx and
    /// models/baseline.onnx).
    #[arg(long)]
    pub model: Vec<PathBuf>,
    /// The dataset's seed (the shipped models were trained on seed 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Held-out views, evenly spaced over the test split.
    #[arg(long, default_value_t = 64)]
    pub views: usize,
    /// Permutations of 1024 points per view (majority vote).
    #[arg(long, default_value_t = 8)]
    pub permutations: usize,
    /// Print the evaluation, every view included, as JSON.
    #[arg(long)]
    pub json: bool,
    /// Pile mode: instead of views, run this many simulated clutter-removal rounds per
    /// planner (piles of five held-out objects, until cleared, no grasp found, or two
    /// failures in a row) and report grasp success and percent cleared, and each pair of
    /// planners on the rounds' first attempts (the same piles; exact McNemar).
    #[arg(long)]
    pub piles: Option<u32>,
    /// How perception splits a pile's frame into segments: in pile mode those the planners
    /// choose from, for --views the pile views' segments (as `replay --segmentation`; `auto`
    /// is `surface` here).
    #[arg(long, value_enum, default_value_t = Segmentation::default())]
    pub segmentation: Segmentation,
    /// Real-frame mode: instead of simulated views, replay every log of this folder (one attempt
    /// per marked object, as tests/data/real-frames/ holds them) and score it against the masks
    /// beside the logs (NAME.mask.png): per object the class and whether the segment is the
    /// whole object, per frame the target chosen without a grasp event, the time per attempt.
    #[arg(long, value_name = "DIR", conflicts_with = "piles")]
    pub real: Option<PathBuf>,
    /// Also lift and shake every chosen grasp in rapier (as ACRONYM and VGN judge grasps) and
    /// report how often that and the execution test agree, per class (views mode only).
    #[arg(long, conflicts_with_all = ["piles", "real"])]
    pub physics: bool,
    /// Sensor mode: compare the real frames of every log of this folder with renders of a
    /// stand-in scene by the same camera, legacy and sensor model (holes at objects and on the
    /// table, the table's noise by range, mixed pixels at edges; src/sensor_compare.rs).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["piles", "real", "physics"])]
    pub sensors: Option<PathBuf>,
    /// The camera of the views and piles (as `dataset --camera`): `any` draws a sensor and a
    /// pose per view; `xtion-rig` is the fixed camera of the figures before 2026-12-17.
    #[arg(long, default_value = "any", value_parser = super::simulate::camera_choice)]
    pub camera: graspcaps::sim::sensor::CameraChoice,
    /// The objects of the views and piles: `builtin` (the dataset's held-out split of the 90),
    /// `extended` (its held-out split of the 162), or `held-out` (every object of the families
    /// no model trains on: the figure for a user's own objects).
    #[arg(long, value_enum, default_value = "builtin")]
    pub objects: graspcaps::sim::families::ObjectSet,
}

pub fn run(args: EvaluateArgs) -> anyhow::Result<()> {
    let EvaluateArgs {
        model: models,
        seed,
        views,
        permutations,
        json,
        piles,
        segmentation,
        real,
        physics,
        camera,
        objects: object_set,
        sensors,
    } = args;
    if let Some(dir) = sensors {
        let frames = graspcaps::sensor_compare::compare(&dir, seed)?;
        if json {
            return print_json(&frames);
        }
        out!("{}", graspcaps::sensor_compare::text(&frames));
        return Ok(());
    }
    let paths = if models.is_empty() {
        vec![default_model(), baseline_model()]
    } else {
        models
    };
    let models = paths
        .iter()
        .map(|p| graspcaps::model::Model::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&graspcaps::model::Model> = models.iter().collect();
    let objects = objects(object_set, None)?;
    let spec = graspcaps::dataset::Spec {
        seed,
        pile_segmentation: segmentation,
        camera: camera.clone(),
        // The held-out families are all unseen: every object is in the test split.
        train_share: if object_set == graspcaps::sim::families::ObjectSet::HeldOut {
            0.0
        } else {
            graspcaps::dataset::Spec::default().train_share
        },
        ..Default::default()
    };
    let settings = graspcaps::grasp::Settings {
        permutations,
        segmentation,
        ..Default::default()
    };
    if let Some(dir) = real {
        let names: Vec<String> = paths
            .iter()
            .map(|p| {
                p.file_stem()
                    .map_or_else(|| p.display().to_string(), |s| s.to_string_lossy().into())
            })
            .collect();
        let bar = attempts_counter();
        let r = graspcaps::real_frames::evaluate(&dir, &refs, &names, &settings, 1, &|| bar.inc(1));
        bar.finish_and_clear();
        let r = r?;
        if json {
            return print_json(&r);
        }
        out!("{}", r.text());
        return Ok(());
    }
    if let Some(rounds) = piles {
        let bar = views_bar(refs.len() + 1);
        let c =
            graspcaps::evaluate::clutter(&refs, &objects, rounds, &spec, &settings, &|| bar.inc(1));
        bar.finish_and_clear();
        let c = c?;
        if json {
            return print_json(&c);
        }
        out!("{}", c.text());
        return Ok(());
    }
    let bar = views_bar(views);
    let planner = Default::default();
    let setup = graspcaps::evaluate::Setup {
        models: &refs,
        objects: &objects,
        spec: &spec,
        settings: &settings,
        planner: &planner,
    };
    let e = graspcaps::evaluate::evaluate(&setup, views, physics, &|| bar.inc(1));
    bar.finish_and_clear();
    let e = graspcaps::evaluate::Evaluation {
        objects: object_set.name().into(),
        ..e?
    };
    if json {
        return print_json(&e);
    }
    out!("{}", e.text());
    Ok(())
}
