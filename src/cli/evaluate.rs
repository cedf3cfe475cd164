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
    /// failures in a row) and report grasp success and percent cleared.
    #[arg(long)]
    pub piles: Option<u32>,
    /// How perception splits a pile's frame into segments: in pile mode those the planners
    /// choose from, for --views the pile views' segments (as `replay --segmentation`; `auto`
    /// is `surface` here).
    #[arg(long, value_enum, default_value_t = Segmentation::default())]
    pub segmentation: Segmentation,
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
    } = args;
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
    let objects = objects(None)?;
    let spec = graspcaps::dataset::Spec {
        seed,
        pile_segmentation: segmentation,
        ..Default::default()
    };
    let settings = graspcaps::grasp::Settings {
        permutations,
        segmentation,
        ..Default::default()
    };
    if let Some(rounds) = piles {
        let bar = views_bar(refs.len() + 1);
        let c =
            graspcaps::evaluate::clutter(&refs, &objects, rounds, seed, &settings, &|| bar.inc(1));
        bar.finish_and_clear();
        let c = c?;
        if json {
            return print_json(&c);
        }
        out!("{}", c.text());
        return Ok(());
    }
    let bar = views_bar(views);
    let e = graspcaps::evaluate::evaluate(
        &refs,
        &objects,
        &spec,
        views,
        &settings,
        &Default::default(),
        &|| bar.inc(1),
    );
    bar.finish_and_clear();
    let e = e?;
    if json {
        return print_json(&e);
    }
    out!("{}", e.text());
    Ok(())
}
