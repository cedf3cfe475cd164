//! Simulated grasp success on held-out views of the dataset, by the execution test
//! ([`trial::execute`], `docs/simulation.md`), the one meaning of success everywhere.
//!
//! Per view (regenerated from the dataset's seed and sample index, so they are the very views of
//! its test split):
//! - each model: the replay's pipeline ([`grasp::predict`]: permutations, vote, smoothing) and
//!   its selection ([`grasp::select`]) on the observed scene, with the judged selection (the
//!   first point whose grasp is predicted to hold) and the paper's (the first that can be
//!   placed); the chosen grasp executed on the true scene;
//! - the annealing planner ([`grasp::planner`]) on the same observed cloud;
//! - the oracle: whether any of the dataset's candidates for the view passes.
//!
//! Rates come with 95% Wilson intervals; the first two models are compared on the same views by
//! an exact McNemar test.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{
    dataset::{self, Spec},
    grasp::{self, candidates, observed::Observed, planner::Planner},
    log::Outcome,
    model::Model,
    review::stats::{Rate, mcnemar},
    sim::{
        gripper::Grasp,
        objects::{CLASSES, ObjectModel},
        scene::Scene,
        trial,
    },
};

/// One model on one view.
#[derive(Debug, Clone, Serialize)]
pub struct ModelView {
    pub predicted_class: String,
    /// The judged selection's grasp held; `None` when no grasp could be placed.
    pub held: Option<bool>,
    /// Predicted to hold on the observed scene.
    pub predicted_hold: bool,
    /// The network's smoothed quality at the chosen point.
    pub quality: Option<f32>,
    /// The paper's selection (best point that can be placed) held.
    pub paper_held: Option<bool>,
}

/// One held-out view.
#[derive(Debug, Clone, Serialize)]
pub struct ViewResult {
    /// Sample index in the dataset.
    pub sample: usize,
    pub class: String,
    pub models: Vec<ModelView>,
    /// The annealing planner's grasp held (`None`: it found none).
    pub planner: Option<bool>,
    /// Some candidate of the dataset's generator passes.
    pub oracle: bool,
}

/// One model over the views.
#[derive(Debug, Clone, Serialize)]
pub struct ModelSummary {
    pub model: String,
    pub class_accuracy: f64,
    /// The judged selection.
    pub success: Rate,
    /// The paper's selection.
    pub paper_success: Rate,
    /// Mean smoothed quality of the chosen grasps, over the views with one.
    pub mean_quality: f64,
    /// The same over the grasps that held, and over those that did not.
    pub mean_quality_held: Option<f64>,
    pub mean_quality_failed: Option<f64>,
    /// Judged selection's success per class, in [`CLASSES`] order.
    pub per_class: Vec<Rate>,
}

/// The paired comparison of two models on the same views.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub a: String,
    pub b: String,
    pub both: u32,
    pub only_a: u32,
    pub only_b: u32,
    pub neither: u32,
    /// Exact two-sided McNemar p-value.
    pub p_value: f64,
}

/// The evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub seed: u64,
    pub views: Vec<ViewResult>,
    pub models: Vec<ModelSummary>,
    pub planner: Rate,
    pub planner_per_class: Vec<Rate>,
    pub oracle: Rate,
    pub comparison: Option<Comparison>,
}

/// The dataset plan's entry of one sample: (object, label, test).
type Planned = (usize, usize, bool);

/// `count` held-out sample indices of a dataset plan, evenly spaced over its test split.
pub fn held_out(plan: &[Planned], count: usize) -> Vec<usize> {
    let test: Vec<usize> = (0..plan.len()).filter(|i| plan[*i].2).collect();
    let count = count.min(test.len());
    (0..count)
        .map(|i| test[i * test.len() / count.max(1)])
        .collect()
}

/// Executes a grasp given by its pose on the true scene.
fn held(observed: &Observed, truth: &Scene, j: &grasp::observed::Judged) -> bool {
    let g = Grasp {
        point: j.pose.translation,
        position: j.pose.translation,
        rotation: j.pose.rotation,
        width: j.width,
        quality: 0.0,
    };
    trial::execute(&observed.gripper, truth, 0, &g).outcome == Outcome::Success
}

/// Whether any of the dataset's candidates for `view` passes.
fn oracle(spec: &Spec, view: &dataset::View, observed: &Observed, rng: &mut ChaCha8Rng) -> bool {
    let cands = candidates::generate(&observed.gripper, &view.points, &spec.candidates, rng);
    cands.iter().any(|c| {
        dataset::execute_candidate(observed, &view.scene, &view.points, c).unwrap_or(false)
    })
}

/// Scores one view (see the module doc).
fn view(
    models: &[&Model],
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    sample: usize,
    (object, label, _): Planned,
    settings: &grasp::Settings,
    planner: &Planner,
) -> Result<ViewResult, String> {
    let mut rng = dataset::sample_rng(spec, sample);
    let v = dataset::first_view(&objects[object], &mut rng)
        .map_err(|e| format!("sample {sample}: {e}"))?;
    let observed = dataset::observed(&v);
    let points: Vec<[f32; 3]> = v.points.iter().map(|p| [p.x, p.y, p.z]).collect();
    // Its own stream per view, the same for every model (the same permutations).
    let stream = |k: u64| {
        ChaCha8Rng::seed_from_u64(spec.seed ^ 0xe7a1 ^ ((sample as u64) << 20) ^ (k << 48))
    };
    let mut results = Vec::new();
    for model in models {
        let predicted = grasp::predict(model, &points, settings, &mut stream(0))?;
        let judged = grasp::select(&predicted, &observed, settings);
        let paper = grasp::select(
            &predicted,
            &observed,
            &grasp::Settings {
                judge: false,
                ..*settings
            },
        );
        results.push(ModelView {
            predicted_class: model
                .meta
                .classes
                .get(predicted.winner)
                .cloned()
                .unwrap_or_default(),
            held: judged.map(|s| held(&observed, &v.scene, &s.judged)),
            predicted_hold: judged.is_some_and(|s| s.judged.pass),
            quality: judged.map(|s| predicted.fitness[s.point]),
            paper_held: paper.map(|s| held(&observed, &v.scene, &s.judged)),
        });
    }
    let planned = planner.plan(&v.points, &observed, &mut stream(1));
    Ok(ViewResult {
        sample,
        class: CLASSES[label].to_string(),
        models: results,
        planner: planned.map(|p| held(&observed, &v.scene, &p.judged)),
        oracle: oracle(spec, &v, &observed, &mut stream(2)),
    })
}

fn rate(outcomes: impl Iterator<Item = bool>) -> Rate {
    let (k, n) = outcomes.fold((0u32, 0u32), |(k, n), ok| (k + ok as u32, n + 1));
    Rate::of(k, n)
}

fn per_class(views: &[ViewResult], ok: impl Fn(&ViewResult) -> bool) -> Vec<Rate> {
    CLASSES
        .iter()
        .map(|c| rate(views.iter().filter(|v| v.class == *c).map(&ok)))
        .collect()
}

fn mean(v: impl Iterator<Item = f32>) -> Option<f64> {
    let (s, n) = v.fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Summarises per-view results (module doc); `names` are the models' names.
pub fn summarise(seed: u64, views: Vec<ViewResult>, names: &[String]) -> Evaluation {
    let n = views.len().max(1) as f64;
    let models: Vec<ModelSummary> = names
        .iter()
        .enumerate()
        .map(|(m, name)| {
            let mv = |v: &ViewResult| v.models[m].clone();
            let quality = |f: &dyn Fn(&ModelView) -> bool| {
                mean(
                    views
                        .iter()
                        .map(mv)
                        .filter(|x| f(x))
                        .filter_map(|x| x.quality),
                )
            };
            ModelSummary {
                model: name.clone(),
                class_accuracy: views
                    .iter()
                    .filter(|v| v.models[m].predicted_class == v.class)
                    .count() as f64
                    / n,
                success: rate(views.iter().map(|v| v.models[m].held == Some(true))),
                paper_success: rate(views.iter().map(|v| v.models[m].paper_held == Some(true))),
                mean_quality: quality(&|_| true).unwrap_or(0.0),
                mean_quality_held: quality(&|x| x.held == Some(true)),
                mean_quality_failed: quality(&|x| x.held == Some(false)),
                per_class: per_class(&views, |v| v.models[m].held == Some(true)),
            }
        })
        .collect();
    let comparison = (names.len() >= 2).then(|| {
        let (mut both, mut only_a, mut only_b, mut neither) = (0, 0, 0, 0);
        for v in &views {
            match (
                v.models[0].held == Some(true),
                v.models[1].held == Some(true),
            ) {
                (true, true) => both += 1,
                (true, false) => only_a += 1,
                (false, true) => only_b += 1,
                (false, false) => neither += 1,
            }
        }
        Comparison {
            a: names[0].clone(),
            b: names[1].clone(),
            both,
            only_a,
            only_b,
            neither,
            p_value: mcnemar(only_a, only_b),
        }
    });
    Evaluation {
        seed,
        planner: rate(views.iter().map(|v| v.planner == Some(true))),
        planner_per_class: per_class(&views, |v| v.planner == Some(true)),
        oracle: rate(views.iter().map(|v| v.oracle)),
        models,
        comparison,
        views,
    }
}

/// Evaluates `models` on `count` held-out views of `spec`, one view at a time: the network's
/// passes and the renderer use the cores themselves, and a pass must not run inside another
/// pool's job (tract keeps matrix-product scratch space per thread, and a thread waiting on
/// tract's pool would pick up the next view's pass). `progress` is called after each view.
pub fn evaluate(
    models: &[&Model],
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    count: usize,
    settings: &grasp::Settings,
    planner: &Planner,
    progress: &dyn Fn(),
) -> Result<Evaluation, String> {
    if count == 0 {
        return Err("no views to evaluate (--views 0)".into());
    }
    let plan = dataset::plan(objects, spec)?;
    let samples = held_out(&plan, count);
    if samples.is_empty() {
        return Err("the dataset plan has no held-out views".into());
    }
    let views = samples
        .iter()
        .map(|s| {
            let v = view(models, objects, spec, *s, plan[*s], settings, planner);
            progress();
            v
        })
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<String> = models
        .iter()
        .map(|m| m.path().display().to_string())
        .collect();
    Ok(summarise(spec.seed, views, &names))
}

fn pct(r: &Rate) -> String {
    match (r.rate, r.low, r.high) {
        (Some(p), Some(lo), Some(hi)) => format!(
            "{:>5.1}%  [{:>5.1}, {:>5.1}]",
            100.0 * p,
            100.0 * lo,
            100.0 * hi
        ),
        _ => "     -".into(),
    }
}

impl Evaluation {
    /// The summary as text.
    pub fn text(&self) -> String {
        let mut s = format!(
            "{} held-out views of the dataset (seed {}); success = the execution test, 95% Wilson intervals\n",
            self.views.len(),
            self.seed
        );
        let row =
            |name: &str, r: &Rate, extra: String| format!("  {name:<44} {}  {extra}\n", pct(r));
        for m in &self.models {
            s += &row(
                &format!("{} (judged selection)", m.model),
                &m.success,
                format!(
                    "class accuracy {:.1}%, mean quality {:.3} (held {}, failed {})",
                    100.0 * m.class_accuracy,
                    m.mean_quality,
                    m.mean_quality_held
                        .map_or("-".into(), |q| format!("{q:.3}")),
                    m.mean_quality_failed
                        .map_or("-".into(), |q| format!("{q:.3}"))
                ),
            );
            s += &row(
                &format!("{} (paper's selection)", m.model),
                &m.paper_success,
                String::new(),
            );
        }
        s += &row(
            "annealing planner (observed cloud)",
            &self.planner,
            String::new(),
        );
        s += &row(
            "oracle (some candidate passes)",
            &self.oracle,
            String::new(),
        );
        if let Some(c) = &self.comparison {
            s += &format!(
                "  McNemar, {} vs {}: both held {}, only the first {}, only the second {}, neither {}; exact p = {:.3}\n",
                c.a, c.b, c.both, c.only_a, c.only_b, c.neither, c.p_value
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mv(class: &str, held: bool) -> ModelView {
        ModelView {
            predicted_class: class.into(),
            held: Some(held),
            predicted_hold: held,
            quality: Some(if held { 0.8 } else { 0.4 }),
            paper_held: Some(false),
        }
    }

    #[test]
    fn summaries_count_the_executions_and_pair_the_models() {
        let views: Vec<ViewResult> = (0..10)
            .map(|i| ViewResult {
                sample: i,
                class: "box".into(),
                models: vec![
                    mv("box", i < 8),
                    mv(if i < 5 { "box" } else { "mug" }, i < 3),
                ],
                planner: Some(i % 2 == 0),
                oracle: i != 9,
            })
            .collect();
        let e = summarise(1, views, &["a".into(), "b".into()]);
        assert_eq!(e.models[0].success.successes, 8);
        assert_eq!(e.models[1].success.successes, 3);
        assert_eq!(e.models[1].class_accuracy, 0.5);
        assert_eq!(e.models[0].paper_success.successes, 0);
        assert!((e.models[0].mean_quality_held.unwrap() - 0.8).abs() < 1e-6);
        assert_eq!(e.planner.successes, 5);
        assert_eq!(e.oracle.successes, 9);
        let c = e.comparison.clone().unwrap();
        assert_eq!((c.both, c.only_a, c.only_b, c.neither), (3, 5, 0, 2));
        assert!((c.p_value - 0.0625).abs() < 1e-9, "{}", c.p_value);
        assert_eq!(e.models[0].per_class[0].attempts, 10);
        assert!(e.text().contains("McNemar"));
    }

    #[test]
    fn held_out_views_are_test_samples_spread_over_the_split() {
        let objects = crate::sim::objects::builtin_catalog();
        let spec = Spec::default();
        let plan = dataset::plan(&objects, &spec).unwrap();
        let picked = held_out(&plan, 16);
        assert_eq!(picked.len(), 16);
        assert!(picked.iter().all(|i| plan[*i].2), "all from the test split");
        let classes: std::collections::HashSet<usize> = picked.iter().map(|i| plan[*i].1).collect();
        assert_eq!(classes.len(), CLASSES.len(), "every class is represented");
    }

    #[test]
    fn the_regenerated_view_is_the_datasets_view() {
        let objects = crate::sim::objects::builtin_catalog();
        let spec = Spec {
            candidates: candidates::Spec {
                seeds: 2,
                yaws: 2,
                ..candidates::Spec::default()
            },
            ..Spec::default()
        };
        let plan = dataset::plan(&objects, &spec).unwrap();
        let sample = held_out(&plan, 3)[1];
        let (object, label, test) = plan[sample];
        let written = dataset::sample(&objects, object, label, test, &spec, sample).unwrap();
        let mut rng = dataset::sample_rng(&spec, sample);
        let v = dataset::first_view(&objects[object], &mut rng).unwrap();
        let raw: Vec<[f32; 3]> = v.points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let prep = crate::perception::prepare::prepare(&raw, &mut rng).unwrap();
        assert_eq!(prep.points, written.points);
    }
}
