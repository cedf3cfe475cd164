//! Simulated grasp success on held-out views of the dataset, by the execution test
//! ([`execution::execute`], `docs/simulation.md`), the one meaning of success everywhere.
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
//! Views inside piles (the dataset's `pile_share`) are scored like isolated ones, and every
//! figure is also given for each scenario.
//!
//! [`clutter`] is the pile mode (`evaluate --piles N`): whole simulated clutter-removal rounds
//! ([`trial::run`] with rounds, as VGN's trials: five objects, attempts until the pile is cleared,
//! no grasp is found, or two attempts in a row fail), the same piles for each model and the
//! annealing planner, built from the held-out objects only; it reports grasp success and percent
//! cleared, and pairs the planners on each round's first attempt, the one made on the same pile
//! ([`first_attempts`]).
//!
//! With `physics` (`evaluate --physics`), every chosen grasp that reaches the execution test's
//! wrench stage is also lifted and shaken in rapier ([`lift::lift_and_shake`]), and the two
//! verdicts are compared per class ([`Agreement`]).
//!
//! Rates come with 95% Wilson intervals; the first two models are compared on the same views by
//! an exact McNemar test.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{
    classes::CLASSES,
    dataset::{self, DatasetError, SamplePlan, Spec},
    geom,
    grasp::{
        self, GraspError, candidates,
        gripper::Grasp,
        observed::Observed,
        planner::{AnnealingPlanner, ModelPlanner, Planner},
    },
    log::{Outcome, rig::writer::WriterOptions},
    model::Model,
    sim::{
        SimError, execution,
        lift::{self, Shapes},
        objects::ObjectModel,
        scene::{Scenario, Scene},
        trial,
    },
    stats::{Rate, mcnemar},
};

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    #[error("no views to evaluate (--views 0)")]
    NoViews,
    #[error("the dataset plan has no held-out views")]
    NoHeldOutViews,
    #[error("no pile rounds to run (--piles 0)")]
    NoRounds,
    #[error("the dataset split has no held-out objects")]
    NoHeldOutObjects,
    #[error("sample {sample}: {source}")]
    Sample { sample: usize, source: DatasetError },
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Grasp(#[from] GraspError),
    #[error(transparent)]
    Sim(#[from] SimError),
}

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
    /// A view inside a pile.
    pub pile: bool,
    pub models: Vec<ModelView>,
    /// The annealing planner's grasp held (`None`: it found none).
    pub planner: Option<bool>,
    /// Some candidate of the dataset's generator passes.
    pub oracle: bool,
    /// With `physics`: the chosen grasps that reached the wrench stage, both verdicts.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub physics: Vec<PhysicsCheck>,
}

/// One grasp judged by the execution test and by the lift and shake.
#[derive(Debug, Clone, Serialize)]
pub struct PhysicsCheck {
    /// Whose grasp: a model's path or `annealing planner`.
    pub by: String,
    /// The execution test (quasi-static) held it.
    pub quasi_static: bool,
    /// The lift and shake held it.
    pub dynamic: bool,
    /// How far the object moved in the hand while shaken (metres).
    pub moved_m: f32,
}

/// How often the two tests agree on one class's grasps.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    pub class: String,
    pub grasps: u32,
    pub both_held: u32,
    pub only_quasi_static: u32,
    pub only_dynamic: u32,
    pub neither: u32,
    /// Share of grasps with the same verdict, with its 95% Wilson interval.
    pub agreement: Rate,
}

/// [`Agreement`] per class (classes with no checked grasp left out), then over all of them
/// (class `all`).
pub fn agreement(views: &[ViewResult]) -> Vec<Agreement> {
    let of = |class: Option<&str>| {
        let checks: Vec<&PhysicsCheck> = views
            .iter()
            .filter(|v| class.is_none_or(|c| v.class == c))
            .flat_map(|v| &v.physics)
            .collect();
        let count = |q: bool, d: bool| {
            checks
                .iter()
                .filter(|c| c.quasi_static == q && c.dynamic == d)
                .count() as u32
        };
        let (both, neither) = (count(true, true), count(false, false));
        Agreement {
            class: class.unwrap_or("all").into(),
            grasps: checks.len() as u32,
            both_held: both,
            only_quasi_static: count(true, false),
            only_dynamic: count(false, true),
            neither,
            agreement: Rate::of(both + neither, checks.len() as u32),
        }
    };
    CLASSES
        .iter()
        .map(|c| of(Some(c)))
        .filter(|a| a.grasps > 0)
        .chain(std::iter::once(of(None)))
        .collect()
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

/// The paired comparison of two planners on the same views (or the same piles).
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

impl Comparison {
    /// The comparison of `a` and `b` from whether each held, case by case.
    pub fn of(a: &str, b: &str, pairs: impl IntoIterator<Item = (bool, bool)>) -> Self {
        let (mut both, mut only_a, mut only_b, mut neither) = (0, 0, 0, 0);
        for pair in pairs {
            match pair {
                (true, true) => both += 1,
                (true, false) => only_a += 1,
                (false, true) => only_b += 1,
                (false, false) => neither += 1,
            }
        }
        Comparison {
            a: a.to_string(),
            b: b.to_string(),
            both,
            only_a,
            only_b,
            neither,
            p_value: mcnemar(only_a, only_b),
        }
    }
}

/// The figures of one scenario's views.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioSummary {
    /// `isolated` or `pile`.
    pub scenario: String,
    pub views: usize,
    /// Per model, in the order given: class accuracy and the judged selection's success.
    pub class_accuracy: Vec<f64>,
    pub success: Vec<Rate>,
    pub planner: Rate,
}

/// The evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub seed: u64,
    /// The views' camera (`--camera`) and objects (`--objects`, which the command fills in), as
    /// the command names them.
    pub camera: String,
    pub objects: String,
    pub views: Vec<ViewResult>,
    pub models: Vec<ModelSummary>,
    pub planner: Rate,
    pub planner_per_class: Vec<Rate>,
    pub oracle: Rate,
    pub comparison: Option<Comparison>,
    /// The same figures per scenario (those with views).
    pub scenarios: Vec<ScenarioSummary>,
    /// With `physics`: how often the execution test and the lift and shake agree, per class.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub physics: Vec<Agreement>,
}

/// `count` held-out sample indices of a dataset plan, evenly spaced over its test split.
pub fn held_out(plan: &[SamplePlan], count: usize) -> Vec<usize> {
    let test: Vec<usize> = (0..plan.len()).filter(|i| plan[*i].test).collect();
    let count = count.min(test.len());
    (0..count)
        .map(|i| test[i * test.len() / count.max(1)])
        .collect()
}

/// The grasp of a judged pose.
fn grasp_at(j: &grasp::observed::Judged) -> Grasp {
    Grasp {
        point: j.pose.translation,
        position: j.pose.translation,
        rotation: j.pose.rotation,
        width: j.width,
        quality: 0.0,
    }
}

/// Executes a grasp given by its pose on the true scene: whether it held and, with `shapes` and
/// when it reached the wrench stage ([`execution::Execution::weighed`]), the same grasp lifted
/// and shaken (pushed onto `physics`, named `by`).
fn held(
    observed: &Observed,
    truth: &Scene,
    target: usize,
    j: &grasp::observed::Judged,
    shapes: Option<(&Shapes, &str, &mut Vec<PhysicsCheck>)>,
) -> bool {
    let g = grasp_at(j);
    let e = execution::execute(&observed.gripper, truth, target, &g);
    let held = e.outcome == Outcome::Success;
    if let Some((shapes, by, physics)) = shapes
        && e.weighed()
    {
        let shaken = lift::lift_and_shake(&observed.gripper, truth, target, &g, shapes);
        physics.push(PhysicsCheck {
            by: by.into(),
            quasi_static: held,
            dynamic: shaken.held,
            moved_m: shaken.moved_m,
        });
    }
    held
}

/// Whether any of the dataset's candidates for `view` passes.
fn oracle(spec: &Spec, view: &dataset::View, observed: &Observed, rng: &mut ChaCha8Rng) -> bool {
    let cands = candidates::generate(&observed.gripper, &view.points, &spec.candidates, rng);
    cands.iter().any(|c| {
        dataset::execute_candidate(observed, &view.scene, view.target, &view.points, c)
            .unwrap_or(false)
    })
}

/// What [`evaluate`] scores and how: the models, the catalogue and dataset spec the held-out views
/// come from, the grasp settings, and the annealing planner the models are compared with.
#[derive(Clone, Copy)]
pub struct Setup<'a> {
    pub models: &'a [&'a Model],
    pub objects: &'a [Arc<ObjectModel>],
    pub spec: &'a Spec,
    pub settings: &'a grasp::Settings,
    pub planner: &'a AnnealingPlanner,
}

/// Scores one view (see the module doc).
fn view(
    setup: &Setup,
    sample: usize,
    plan: SamplePlan,
    shapes: Option<&Shapes>,
) -> Result<ViewResult, EvaluateError> {
    let Setup {
        models,
        objects,
        spec,
        settings,
        planner,
    } = *setup;
    let mut rng = dataset::sample_rng(spec, sample);
    let v = dataset::sample_view(objects, spec, sample, plan, &mut rng)
        .map_err(|source| EvaluateError::Sample { sample, source })?;
    let observed = dataset::observed(&v);
    let points = geom::arrays(&v.points);
    // Its own stream per view, the same for every model (the same permutations).
    let stream = |k: u64| {
        ChaCha8Rng::seed_from_u64(spec.seed ^ 0xe7a1 ^ ((sample as u64) << 20) ^ (k << 48))
    };
    let mut results = Vec::new();
    let mut physics = Vec::new();
    for model in models {
        let predicted = grasp::predict(model, &points, None, settings, &mut stream(0))?;
        let judged = grasp::select(&predicted, &observed, settings);
        let by = model.path().display().to_string();
        let judged_held = judged.map(|s| {
            let check = shapes.map(|shapes| (shapes, by.as_str(), &mut physics));
            held(&observed, &v.scene, v.target, &s.judged, check)
        });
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
            held: judged_held,
            predicted_hold: judged.is_some_and(|s| s.judged.pass),
            quality: judged.map(|s| predicted.fitness[s.point]),
            paper_held: paper.map(|s| held(&observed, &v.scene, v.target, &s.judged, None)),
        });
    }
    let planned = planner
        .plan_on(&v.points, &observed, &mut stream(1))
        .map(|p| {
            let check = shapes.map(|shapes| (shapes, "annealing planner", &mut physics));
            held(&observed, &v.scene, v.target, &p.judged, check)
        });
    Ok(ViewResult {
        sample,
        class: v.class().to_string(),
        pile: v.pile,
        models: results,
        planner: planned,
        oracle: oracle(spec, &v, &observed, &mut stream(2)),
        physics,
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
        Comparison::of(
            &names[0],
            &names[1],
            views.iter().map(|v| {
                (
                    v.models[0].held == Some(true),
                    v.models[1].held == Some(true),
                )
            }),
        )
    });
    let scenarios = [("isolated", false), ("pile", true)]
        .into_iter()
        .filter_map(|(scenario, pile)| {
            let of: Vec<&ViewResult> = views.iter().filter(|v| v.pile == pile).collect();
            (!of.is_empty()).then(|| ScenarioSummary {
                scenario: scenario.into(),
                views: of.len(),
                class_accuracy: (0..names.len())
                    .map(|m| {
                        of.iter()
                            .filter(|v| v.models[m].predicted_class == v.class)
                            .count() as f64
                            / of.len() as f64
                    })
                    .collect(),
                success: (0..names.len())
                    .map(|m| rate(of.iter().map(|v| v.models[m].held == Some(true))))
                    .collect(),
                planner: rate(of.iter().map(|v| v.planner == Some(true))),
            })
        })
        .collect();
    Evaluation {
        camera: String::new(),
        objects: String::new(),
        seed,
        scenarios,
        planner: rate(views.iter().map(|v| v.planner == Some(true))),
        planner_per_class: per_class(&views, |v| v.planner == Some(true)),
        oracle: rate(views.iter().map(|v| v.oracle)),
        models,
        comparison,
        physics: if views.iter().any(|v| !v.physics.is_empty()) {
            agreement(&views)
        } else {
            Vec::new()
        },
        views,
    }
}

/// Evaluates the setup's models on `count` held-out views of its spec, one view at a time: the
/// network's passes and the renderer use the cores themselves, and a pass must not run inside
/// another pool's job (tract keeps matrix-product scratch space per thread, and a thread waiting
/// on tract's pool would pick up the next view's pass). `progress` is called after each view.
pub fn evaluate(
    setup: &Setup,
    count: usize,
    physics: bool,
    progress: &dyn Fn(),
) -> Result<Evaluation, EvaluateError> {
    let (models, spec) = (setup.models, setup.spec);
    if count == 0 {
        return Err(EvaluateError::NoViews);
    }
    let plan = dataset::plan(setup.objects, spec)?;
    let samples = held_out(&plan, count);
    if samples.is_empty() {
        return Err(EvaluateError::NoHeldOutViews);
    }
    // Convex decompositions, computed once per object.
    let shapes = physics.then(Shapes::default);
    let views = samples
        .iter()
        .map(|s| {
            let v = view(setup, *s, plan[*s], shapes.as_ref());
            progress();
            v
        })
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<String> = models
        .iter()
        .map(|m| m.path().display().to_string())
        .collect();
    Ok(Evaluation {
        camera: spec.camera.name(),
        ..summarise(spec.seed, views, &names)
    })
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
            "{} held-out views of the dataset (seed {}{}); success = the execution test, 95% Wilson intervals\n",
            self.views.len(),
            self.seed,
            [("camera", &self.camera), ("objects", &self.objects)]
                .iter()
                .filter(|(_, v)| !v.is_empty())
                .map(|(k, v)| format!(", {k} {v}"))
                .collect::<String>()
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
        if self.scenarios.len() > 1 {
            for sc in &self.scenarios {
                s += &format!("  {} views ({}):\n", sc.scenario, sc.views);
                for (m, model) in self.models.iter().enumerate() {
                    s += &row(
                        &format!("  {}", model.model),
                        &sc.success[m],
                        format!("class accuracy {:.1}%", 100.0 * sc.class_accuracy[m]),
                    );
                }
                s += &row("  annealing planner", &sc.planner, String::new());
            }
        }
        if let Some(c) = &self.comparison {
            s += &format!(
                "  McNemar, {} vs {}: both held {}, only the first {}, only the second {}, neither {}; exact p = {:.3}\n",
                c.a, c.b, c.both, c.only_a, c.only_b, c.neither, c.p_value
            );
        }
        if !self.physics.is_empty() {
            s += "  execution test (quasi-static) against lift and shake (rapier), the chosen grasps that reached the wrench stage:\n";
            s += &format!(
                "  {:<20} {:>6} {:>6} {:>10} {:>10} {:>7}  agreement\n",
                "class", "grasps", "both", "only q-s", "only shake", "neither"
            );
            for a in &self.physics {
                s += &format!(
                    "  {:<20} {:>6} {:>6} {:>10} {:>10} {:>7}  {}\n",
                    a.class,
                    a.grasps,
                    a.both_held,
                    a.only_quasi_static,
                    a.only_dynamic,
                    a.neither,
                    pct(&a.agreement)
                );
            }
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
                pile: i >= 6,
                models: vec![
                    mv("box", i < 8),
                    mv(if i < 5 { "box" } else { "mug" }, i < 3),
                ],
                planner: Some(i % 2 == 0),
                oracle: i != 9,
                // Two checked grasps a view: the tests agree on the first always, on the
                // second in the first four views.
                physics: (0..2)
                    .map(|k| PhysicsCheck {
                        by: "a".into(),
                        quasi_static: i % 2 == 0,
                        dynamic: (i % 2 == 0) == (k == 0 || i < 4),
                        moved_m: 0.0,
                    })
                    .collect(),
            })
            .collect();
        let e = summarise(1, views, &["a".into(), "b".into()]);
        let all = e.physics.last().unwrap();
        assert_eq!(e.physics.len(), 2, "box and all");
        assert_eq!((all.class.as_str(), all.grasps), ("all", 20));
        assert_eq!(all.agreement.successes, 14);
        // Views 4-9: the second grasp disagrees; held by the quasi-static test in 4, 6 and 8.
        assert_eq!((all.only_quasi_static, all.only_dynamic), (3, 3));
        assert_eq!(all.both_held + all.neither, 14);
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
        // Per scenario: views 0-5 isolated, 6-9 in piles.
        let (iso, pile) = (&e.scenarios[0], &e.scenarios[1]);
        assert_eq!((iso.scenario.as_str(), iso.views), ("isolated", 6));
        assert_eq!((pile.scenario.as_str(), pile.views), ("pile", 4));
        assert_eq!(iso.success[0].successes, 6);
        assert_eq!(pile.success[0].successes, 2);
        assert_eq!(pile.class_accuracy[1], 0.0);
        assert_eq!(pile.planner.successes, 2);
        assert!(e.text().contains("pile views (4)"));
    }

    #[test]
    fn held_out_views_are_test_samples_spread_over_the_split() {
        let objects = crate::sim::objects::builtin_catalog();
        let spec = Spec::default();
        let plan = dataset::plan(&objects, &spec).unwrap();
        let picked = held_out(&plan, 16);
        assert_eq!(picked.len(), 16);
        assert!(
            picked.iter().all(|i| plan[*i].test),
            "all from the test split"
        );
        let classes: std::collections::HashSet<usize> =
            picked.iter().map(|i| plan[*i].label).collect();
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
        let picked = held_out(&plan, 16);
        let isolated = picked.iter().find(|i| !dataset::is_pile(&spec, **i));
        let pile = picked.iter().find(|i| dataset::is_pile(&spec, **i));
        for sample in [isolated, pile].map(|s| *s.expect("both kinds among 16")) {
            let written = dataset::sample(&objects, plan[sample], &spec, sample).unwrap();
            let mut rng = dataset::sample_rng(&spec, sample);
            let v = dataset::sample_view(&objects, &spec, sample, plan[sample], &mut rng).unwrap();
            assert_eq!(v.pile, written.pile);
            assert_eq!(CLASSES[written.label], v.class(), "labelled as it lies");
            let prep =
                crate::perception::prepare::prepare(&geom::arrays(&v.points), &mut rng).unwrap();
            assert_eq!(prep.points, written.points);
        }
    }
}

/// One planner's clutter-removal rounds ([`clutter`]).
#[derive(Debug, Clone, Serialize)]
pub struct ClutterResult {
    pub planner: String,
    pub rounds: Vec<trial::Round>,
    /// Successful grasps over attempts, finished rounds.
    pub grasp_success: Rate,
    /// Objects removed over objects dropped, finished rounds.
    pub percent_cleared: Rate,
    pub seconds: f64,
}

/// The pile mode's evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Clutter {
    pub seed: u64,
    pub rounds: u32,
    /// Held-out objects the piles were drawn from.
    pub objects: usize,
    pub segmentation: String,
    pub planners: Vec<ClutterResult>,
    /// Each pair of planners on the first attempts of the rounds both made ([`first_attempts`]).
    pub first_attempts: Vec<Comparison>,
}

/// Two planners paired on the first attempt of each round both made: round k starts from the
/// same pile, seen in the same frame, for both ([`trial::run`]), where later attempts see what
/// each one's earlier grasps left.
pub fn first_attempts(a: &ClutterResult, b: &ClutterResult) -> Comparison {
    Comparison::of(
        &a.planner,
        &b.planner,
        a.rounds.iter().filter_map(|ra| {
            b.rounds
                .iter()
                .find(|rb| rb.round == ra.round)
                .map(|rb| (ra.first_held, rb.first_held))
        }),
    )
}

/// A `Write + Seek` that keeps nothing: the rounds' logs are not needed.
#[derive(Default)]
struct Discard {
    pos: u64,
    len: u64,
}

impl std::io::Write for Discard {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.pos += buf.len() as u64;
        self.len = self.len.max(self.pos);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl std::io::Seek for Discard {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        let base = match to {
            std::io::SeekFrom::Start(p) => Some(p),
            std::io::SeekFrom::End(d) => self.len.checked_add_signed(d),
            std::io::SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        self.pos = base.ok_or_else(|| std::io::Error::other("seek before the start"))?;
        Ok(self.pos)
    }
}

/// Runs `rounds` clutter-removal rounds (module doc) with each model and the annealing planner,
/// on piles of the held-out objects of the dataset split `seed`; `progress` after each planner.
pub fn clutter(
    models: &[&Model],
    objects: &[Arc<ObjectModel>],
    rounds: u32,
    spec: &Spec,
    settings: &grasp::Settings,
    progress: &dyn Fn(),
) -> Result<Clutter, EvaluateError> {
    if rounds == 0 {
        return Err(EvaluateError::NoRounds);
    }
    let seed = spec.seed;
    let split = dataset::object_split(objects, spec.train_share, seed);
    let held_out: Vec<Arc<ObjectModel>> = (0..objects.len())
        .filter(|i| split[*i])
        .map(|i| Arc::clone(&objects[i]))
        .collect();
    if held_out.is_empty() {
        return Err(EvaluateError::NoHeldOutObjects);
    }
    let trial_spec = trial::TrialSpec {
        grip_n: crate::grasp::gripper::DEFAULT_FORCE_N,
        scenario: Scenario::Pile,
        // A round takes at most 2 attempts per object and 2 more to end.
        attempts: rounds * (2 * trial::PILE_SIZE as u32 + 2),
        seed,
        objects: held_out.clone(),
        chunk_size: WriterOptions::default().chunk_size,
        rounds: Some(rounds),
        segmentation: settings.segmentation,
        camera: spec.camera.clone(),
    };
    let run = |name: String, planner: &mut dyn Planner| {
        let start = std::time::Instant::now();
        let (_, results) = trial::run(Discard::default(), &trial_spec, planner)?;
        let rounds = trial::rounds(&results);
        let (grasp_success, percent_cleared) = trial::clutter_summary(&rounds);
        progress();
        Ok::<_, EvaluateError>(ClutterResult {
            planner: name,
            rounds,
            grasp_success,
            percent_cleared,
            seconds: start.elapsed().as_secs_f64(),
        })
    };
    let mut planners = Vec::new();
    for model in models {
        let mut p = ModelPlanner {
            model,
            settings: *settings,
        };
        planners.push(run(model.path().display().to_string(), &mut p)?);
    }
    planners.push(run(
        "annealing planner".into(),
        &mut AnnealingPlanner::default(),
    )?);
    let first = (0..planners.len())
        .flat_map(|i| (i + 1..planners.len()).map(move |j| (i, j)))
        .map(|(i, j)| first_attempts(&planners[i], &planners[j]))
        .collect();
    Ok(Clutter {
        seed,
        rounds,
        objects: held_out.len(),
        segmentation: format!("{:?}", trial_spec.cut_with()).to_lowercase(),
        planners,
        first_attempts: first,
    })
}

impl Clutter {
    /// The summary as text.
    pub fn text(&self) -> String {
        let mut s = format!(
            "{} clutter-removal rounds per planner: piles of {} held-out objects (of {}), seed {}, {} segmentation; finished rounds, 95% Wilson intervals\n",
            self.rounds,
            trial::PILE_SIZE,
            self.objects,
            self.seed,
            self.segmentation
        );
        for p in &self.planners {
            s += &format!(
                "  {:<44} grasp success {}  percent cleared {}  ({} attempts, {:.0} s)\n",
                p.planner,
                pct(&p.grasp_success),
                pct(&p.percent_cleared),
                p.grasp_success.attempts,
                p.seconds
            );
        }
        if !self.first_attempts.is_empty() {
            s += "  paired on each round's first attempt (the same pile), exact McNemar:\n";
        }
        for c in &self.first_attempts {
            let n = c.both + c.only_a + c.only_b + c.neither;
            s += &format!(
                "  {} held {} of {}, {} {}; only the first {}, only the second {}; p = {:.3}\n",
                c.a,
                c.both + c.only_a,
                n,
                c.b,
                c.both + c.only_b,
                c.only_a,
                c.only_b,
                c.p_value
            );
        }
        s
    }
}

#[cfg(test)]
mod clutter_tests {
    use std::io::{Seek, SeekFrom, Write};

    use super::*;

    #[test]
    fn discard_keeps_positions_like_a_file() {
        let mut d = Discard::default();
        d.write_all(&[0; 10]).unwrap();
        assert_eq!(d.seek(SeekFrom::Start(4)).unwrap(), 4);
        d.write_all(&[0; 2]).unwrap();
        assert_eq!(d.stream_position().unwrap(), 6);
        assert_eq!(d.seek(SeekFrom::End(-1)).unwrap(), 9);
        assert!(d.seek(SeekFrom::Current(-20)).is_err());
    }

    #[test]
    fn planners_are_paired_on_the_first_attempts_of_the_rounds_both_made() {
        let planner = |name: &str, first: &[(u32, bool)]| ClutterResult {
            planner: name.into(),
            rounds: first
                .iter()
                .map(|&(round, first_held)| trial::Round {
                    round,
                    attempts: 2,
                    cleared: u32::from(first_held),
                    objects: trial::PILE_SIZE as u32,
                    ended: Some("two failures in a row"),
                    first_held,
                })
                .collect(),
            grasp_success: Rate::of(0, 0),
            percent_cleared: Rate::of(0, 0),
            seconds: 0.0,
        };
        // Round 4 only `a` made (the attempt limit cut `b` short): left out.
        let a = planner("a", &[(1, true), (2, true), (3, false), (4, true)]);
        let b = planner("b", &[(1, true), (2, false), (3, true)]);
        let c = first_attempts(&a, &b);
        assert_eq!(
            (c.both, c.only_a, c.only_b, c.neither),
            (1, 1, 1, 0),
            "{c:?}"
        );
        assert_eq!((c.a.as_str(), c.b.as_str()), ("a", "b"));
        assert_eq!(c.p_value, 1.0);
        let all_a = planner("a", &(1..=8).map(|r| (r, true)).collect::<Vec<_>>());
        let none_b = planner("b", &(1..=8).map(|r| (r, false)).collect::<Vec<_>>());
        let c = first_attempts(&all_a, &none_b);
        assert_eq!((c.only_a, c.only_b), (8, 0));
        assert!((c.p_value - mcnemar(8, 0)).abs() < 1e-12 && c.p_value < 0.01);
    }

    #[test]
    fn pile_rounds_for_the_annealing_planner_use_held_out_objects() {
        let objects = crate::sim::objects::builtin_catalog();
        let rig = Spec {
            camera: crate::sim::sensor::CameraChoice::Rig,
            ..Spec::default()
        };
        let c = clutter(&[], &objects, 1, &rig, &Default::default(), &|| {}).unwrap();
        assert_eq!(c.planners.len(), 1);
        let p = &c.planners[0];
        assert_eq!(p.rounds.len(), 1);
        assert!(p.rounds[0].ended.is_some());
        assert_eq!(p.percent_cleared.attempts, trial::PILE_SIZE as u32);
        assert_eq!(p.grasp_success.attempts, p.rounds[0].attempts);
        let split = dataset::object_split(&objects, 0.7, 1);
        assert_eq!(c.objects, split.iter().filter(|t| **t).count());
        assert!(c.text().contains("percent cleared"));
        assert!(c.first_attempts.is_empty(), "one planner: nothing to pair");
        assert!(clutter(&[], &objects, 0, &rig, &Default::default(), &|| {}).is_err());
    }
}
