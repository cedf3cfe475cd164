//! `graspcaps evaluate`: every model and the planner on held-out simulated views, scored by the
//! execution test.

use std::path::PathBuf;

use super::*;

pub fn run(
    models: Vec<PathBuf>,
    seed: u64,
    views: usize,
    permutations: usize,
    json: bool,
    piles: Option<u32>,
    segmentation: graspcaps::grasp::Segmentation,
) -> Result<(), String> {
    let paths = if models.is_empty() {
        vec![default_model(), baseline_model()]
    } else {
        models
    };
    let models = paths
        .iter()
        .map(|p| graspcaps::model::Model::load(p).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&graspcaps::model::Model> = models.iter().collect();
    let objects = objects(None)?;
    let spec = graspcaps::dataset::Spec {
        seed,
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
        print!("{}", c.text());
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
    print!("{}", e.text());
    Ok(())
}
