//! `graspcaps report`: what a day of trials comes to. [`build`] turns logs, their operator labels
//! and one replay per model into a [`Report`] holding every figure (per-class, per-scenario and
//! overall grasp success and classification accuracy with 95% Wilson intervals, confusion
//! matrices, the share of pile objects cleared, the per-attempt table); every rate is computed by
//! [`crate::labels::summary`], the same code the review UI shows. [`render`] writes it as Markdown,
//! CSV, JSON and a self-contained HTML page whose charts [`charts`] draws with `plotters`.
//! Reading logs, journals and replays happens in [`gather`]; everything else is pure.

pub mod charts;
pub mod gather;
pub mod render;

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use crate::{
    geom,
    grasp::ChosenGrasp,
    labels::{
        journal::{JournalError, Label},
        summary::{self as stats, Confusion, Row, Source},
    },
    log::{Attempt, ExecutedGrasp, Outcome, TrialLog},
    model::ModelError,
    replay::{AttemptReplay, Replay},
    stats::Rate,
};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// No log opened: each one's error, a line each.
    #[error("{}", .0.join("\n"))]
    NoLog(Vec<String>),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("drawing a chart: {0}")]
    Chart(String),
    #[error("{0}")]
    Csv(String),
    /// A file or folder that cannot be written: which, and why.
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
}

impl ReportError {
    fn file(path: &Path, problem: String) -> Self {
        ReportError::File {
            path: path.to_path_buf(),
            problem,
        }
    }
}

/// When a replayed grasp counts as the one the robot executed: within this distance of its
/// position and this angle of its orientation (a parallel gripper's turn by 180 degrees about its
/// approach axis is the same grasp).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerance {
    pub position_m: f64,
    pub rotation_deg: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            position_m: 0.02,
            rotation_deg: 30.0,
        }
    }
}

/// One log as the report saw it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogEntry {
    pub path: String,
    pub fingerprint: String,
    pub attempts: usize,
    pub labelled: usize,
    pub warnings: Vec<String>,
}

/// A model compared in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelEntry {
    /// A short name (the file stem), unique within the report.
    pub name: String,
    pub path: String,
    pub sha256: String,
}

/// A rate with where its outcomes came from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Counted {
    #[serde(flatten)]
    pub rate: Rate,
    /// Outcomes taken from operator labels.
    pub from_operator: u32,
    /// Outcomes taken from the log (attempts without a label).
    pub from_recorded: u32,
}

/// Grasp success of the executed grasps (independent of the replayed models).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Success {
    pub overall: Counted,
    pub per_scenario: BTreeMap<String, Counted>,
    pub per_class: BTreeMap<String, Counted>,
    /// Per scenario, then per class.
    pub per_scenario_class: BTreeMap<String, BTreeMap<String, Counted>>,
    /// Attempts with no outcome (unlabelled and not recorded, or skipped by the operator).
    pub without_outcome: u32,
}

/// One model's figures over the same attempts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelFigures {
    pub model: String,
    /// Classification accuracy over attempts with a known true class and a prediction.
    pub accuracy: Rate,
    pub accuracy_per_class: BTreeMap<String, Rate>,
    pub accuracy_per_scenario: BTreeMap<String, Rate>,
    /// Per scenario, then per true class.
    pub accuracy_per_scenario_class: BTreeMap<String, BTreeMap<String, Rate>>,
    pub confusion: Confusion,
    /// Attempts for which the model chose a collision-free grasp, of the attempts replayed.
    pub grasps_found: Rate,
    /// Attempts whose replayed grasp agrees with the executed one ([`Tolerance`]), of those with
    /// both.
    pub agreement: Rate,
    /// Grasp success over the attempts where the model's grasp agrees with the executed grasp:
    /// the outcome a replay can credit to the model.
    pub success_when_agreeing: Rate,
    pub success_when_agreeing_per_class: BTreeMap<String, Rate>,
    pub mean_quality: Option<f64>,
    pub mean_ms: Option<f64>,
}

/// A run of pile attempts on one pile: consecutive pile attempts whose objects are each a subset
/// of the previous attempt's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PileRun {
    pub log: String,
    pub first_attempt: u32,
    pub last_attempt: u32,
    /// Objects in the pile at its first attempt.
    pub objects: u32,
    pub successes: u32,
    /// Objects removed: successes, at most `objects`.
    pub cleared: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Piles {
    pub runs: Vec<PileRun>,
    /// Objects cleared of objects piled, over every run.
    pub cleared: Rate,
    /// Pile attempts whose log names no objects (not counted in `cleared`).
    pub attempts_without_objects: u32,
}

/// One model's view of one attempt.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttemptPrediction {
    pub model: String,
    pub predicted_class: Option<String>,
    pub votes: Vec<(String, u32)>,
    pub grasp: Option<ChosenGrasp>,
    /// Whether the grasp agrees with the executed one; `None` without both.
    pub agrees: Option<bool>,
    pub problem: Option<String>,
    pub ms: Option<f64>,
    /// The classified segment: its points, the points above the table it was cut from, and how
    /// many segments perception found (`None` without a prediction, or from an older cache).
    pub segment: Option<SegmentSize>,
}

/// How big the classified segment was against the scene (see [`AttemptPrediction::segment`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SegmentSize {
    pub points: usize,
    pub scene_points: usize,
    pub segments: usize,
}

/// One row of the per-attempt table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttemptEntry {
    pub log: String,
    pub attempt: u32,
    pub scenario: Option<String>,
    pub true_class: Option<String>,
    pub true_class_source: Option<Source>,
    pub outcome: Option<Outcome>,
    pub outcome_source: Option<Source>,
    pub note: Option<String>,
    pub executed: Option<ExecutedGrasp>,
    pub predictions: Vec<AttemptPrediction>,
}

/// Every figure of a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub generated_by: String,
    pub tolerance: Tolerance,
    pub classes: Vec<String>,
    pub logs: Vec<LogEntry>,
    pub models: Vec<ModelEntry>,
    pub outcome_sources: BTreeMap<String, u32>,
    pub success: Success,
    pub piles: Piles,
    pub per_model: Vec<ModelFigures>,
    /// Each later model's classification paired with the first's on the same attempts.
    pub paired_classification: Vec<PairedClassification>,
    pub attempts: Vec<AttemptEntry>,
    /// Logs that could not be opened: listed, their attempts not counted.
    pub not_opened: Vec<NotOpened>,
}

/// Two models' classes on the attempts both classified that have a true class: how often each was
/// right where the other was not, and the exact McNemar test of those counts (a model against one
/// fine-tuned from it, on held-out logs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedClassification {
    pub a: String,
    pub b: String,
    pub both_right: u32,
    pub only_a: u32,
    pub only_b: u32,
    pub neither: u32,
    pub p_value: f64,
}

/// The classification of every later model paired with the first's ([`PairedClassification`]);
/// `models` names them in the order of each attempt's predictions.
pub fn paired_classification(
    models: &[String],
    attempts: &[AttemptEntry],
) -> Vec<PairedClassification> {
    (1..models.len())
        .map(|j| {
            let mut c = [0u32; 4];
            for a in attempts {
                let Some(truth) = &a.true_class else { continue };
                // Predictions are in the models' order (two may share a name).
                let right = |i: usize| {
                    a.predictions
                        .get(i)
                        .and_then(|p| p.predicted_class.as_ref())
                        .map(|p| p == truth)
                };
                if let (Some(x), Some(y)) = (right(0), right(j)) {
                    c[match (x, y) {
                        (true, true) => 0,
                        (true, false) => 1,
                        (false, true) => 2,
                        (false, false) => 3,
                    }] += 1;
                }
            }
            PairedClassification {
                a: models[0].clone(),
                b: models[j].clone(),
                both_right: c[0],
                only_a: c[1],
                only_b: c[2],
                neither: c[3],
                p_value: crate::stats::mcnemar(c[1], c[2]),
            }
        })
        .collect()
}

/// A log the report could not open, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotOpened {
    pub path: String,
    pub error: String,
}

/// One log with its labels.
pub struct LogInput<'a> {
    pub log: &'a TrialLog,
    pub labels: &'a BTreeMap<u32, Label>,
    /// What was wrong with the label journal (shown beside the log's own warnings).
    pub journal_warnings: &'a [String],
}

/// One model with its replay of each log (in the order of the logs).
pub struct ModelInput<'a> {
    pub entry: ModelEntry,
    pub replays: Vec<&'a Replay>,
}

/// The angle between two orientations (radians), the same up to a turn by 180 degrees about the
/// gripper's approach axis (+z).
pub fn grasp_angle(a: [f64; 4], b: [f64; 4]) -> f64 {
    let q = geom::unit_quaternion;
    let (qa, qb) = (q(a), q(b));
    let flip = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    qa.angle_to(&qb).min(qa.angle_to(&(qb * flip)))
}

/// Whether a replayed grasp agrees with the executed one; `None` when they are in different
/// frames.
pub fn agrees(chosen: &ChosenGrasp, executed: &ExecutedGrasp, tol: &Tolerance) -> Option<bool> {
    if chosen.frame != executed.frame {
        return None;
    }
    let d = (0..3)
        .map(|i| (chosen.position[i] - executed.position[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let angle = grasp_angle(chosen.orientation_xyzw, executed.orientation_xyzw);
    Some(d <= tol.position_m && angle.to_degrees() <= tol.rotation_deg)
}

/// Where an attempt's true class comes from.
fn class_source(label: &Label, a: &Attempt) -> Option<Source> {
    if label.true_class.is_some() {
        Some(Source::Operator)
    } else {
        stats::true_class(label, a).map(|_| Source::Recorded)
    }
}

fn counted(rate: Rate, rows: &[&Row]) -> Counted {
    let n = |s: Source| {
        rows.iter()
            .filter(|r| matches!(r.outcome, Some((_, x)) if x == s))
            .count() as u32
    };
    Counted {
        rate,
        from_operator: n(Source::Operator),
        from_recorded: n(Source::Recorded),
    }
}

fn key(v: &Option<String>) -> &str {
    v.as_deref().unwrap_or("unknown")
}

/// The success figures of `s`, the summary of `rows`, with each rate's outcome sources.
fn success(rows: &[Row], s: &stats::Summary) -> Success {
    let all: Vec<&Row> = rows.iter().collect();
    let by = |f: &dyn Fn(&Row) -> bool| -> Vec<&Row> { rows.iter().filter(|r| f(r)).collect() };
    Success {
        overall: counted(s.overall, &all),
        per_scenario: s
            .per_scenario
            .iter()
            .map(|(k, r)| (k.clone(), counted(*r, &by(&|x| key(&x.scenario) == k))))
            .collect(),
        per_class: s
            .per_class
            .iter()
            .map(|(k, r)| (k.clone(), counted(*r, &by(&|x| key(&x.true_class) == k))))
            .collect(),
        per_scenario_class: s
            .per_scenario_class
            .iter()
            .map(|(sc, m)| {
                let m = m
                    .iter()
                    .map(|(k, r)| {
                        let rows = by(&|x| key(&x.scenario) == sc && key(&x.true_class) == k);
                        (k.clone(), counted(*r, &rows))
                    })
                    .collect();
                (sc.clone(), m)
            })
            .collect(),
        without_outcome: s.without_outcome,
    }
}

/// What pile bookkeeping needs of an attempt.
#[derive(Debug, Clone)]
struct PileStep {
    attempt: u32,
    pile: bool,
    /// Object ids in the scene at the attempt's start, sorted.
    objects: Vec<String>,
    success: bool,
}

impl PileStep {
    fn of(a: &Attempt, outcome: Option<(Outcome, Source)>) -> Self {
        let mut objects: Vec<String> = a.objects.iter().map(|o| o.id.clone()).collect();
        objects.sort();
        PileStep {
            attempt: a.attempt,
            pile: a.scenario.as_deref() == Some("pile"),
            objects,
            success: matches!(outcome, Some((Outcome::Success, _))),
        }
    }
}

/// Splits a log's pile attempts into runs on one pile; also returns how many pile attempts name
/// no objects.
fn pile_runs(path: &str, steps: &[PileStep]) -> (Vec<PileRun>, u32) {
    let mut runs: Vec<PileRun> = Vec::new();
    let mut without = 0;
    let mut previous: Option<&[String]> = None;
    for st in steps {
        if !st.pile || st.objects.is_empty() {
            without += (st.pile) as u32;
            previous = None;
            continue;
        }
        if !previous.is_some_and(|p| is_sub_multiset(&st.objects, p)) {
            runs.push(PileRun {
                log: path.to_string(),
                first_attempt: st.attempt,
                last_attempt: st.attempt,
                objects: st.objects.len() as u32,
                successes: 0,
                cleared: 0,
            });
        }
        let run = runs.last_mut().expect("pushed above");
        run.last_attempt = st.attempt;
        run.successes += st.success as u32;
        run.cleared = run.successes.min(run.objects);
        previous = Some(&st.objects);
    }
    (runs, without)
}

/// Whether sorted `a` is contained in sorted `b`, counting repeats.
fn is_sub_multiset(a: &[String], b: &[String]) -> bool {
    let mut j = 0;
    for x in a {
        while j < b.len() && &b[j] < x {
            j += 1;
        }
        if j == b.len() || &b[j] != x {
            return false;
        }
        j += 1;
    }
    true
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// Builds the report. `classes` orders the confusion matrices.
pub fn build(
    logs: &[LogInput],
    models: &[ModelInput],
    classes: &[String],
    tol: Tolerance,
) -> Report {
    let mut rows = Vec::new();
    let mut attempts = Vec::new();
    let mut runs = Vec::new();
    let mut without_objects = 0;
    let mut log_entries = Vec::new();
    // Per model: the statistics rows (with its predictions) and the replays in attempt order.
    let mut model_rows: Vec<Vec<Row>> = vec![Vec::new(); models.len()];
    let mut model_preds: Vec<Vec<Option<&AttemptReplay>>> = vec![Vec::new(); models.len()];
    for (li, input) in logs.iter().enumerate() {
        let path = input.log.path().display().to_string();
        let mut outcomes = Vec::new();
        for a in &input.log.attempts {
            let label = input.labels.get(&a.attempt).cloned().unwrap_or_default();
            let row = Row {
                true_class: stats::true_class(&label, a),
                predicted_class: None,
                scenario: a.scenario.clone(),
                outcome: stats::outcome(&label, a),
            };
            outcomes.push(PileStep::of(a, row.outcome));
            let mut predictions = Vec::new();
            for (mi, m) in models.iter().enumerate() {
                let p = m
                    .replays
                    .get(li)
                    .and_then(|r| r.attempts.iter().find(|x| x.attempt == a.attempt));
                predictions.push(prediction(&m.entry.name, a, p, &tol));
                model_rows[mi].push(Row {
                    predicted_class: p.and_then(|p| p.predicted_class.clone()),
                    ..row.clone()
                });
                model_preds[mi].push(p);
            }
            attempts.push(AttemptEntry {
                log: path.clone(),
                attempt: a.attempt,
                scenario: a.scenario.clone(),
                true_class: row.true_class.clone(),
                true_class_source: class_source(&label, a),
                outcome: row.outcome.map(|o| o.0),
                outcome_source: row.outcome.map(|o| o.1),
                note: label.note.clone().filter(|n| !n.is_empty()),
                executed: a.executed_grasp.clone(),
                predictions,
            });
            rows.push(row);
        }
        let (r, w) = pile_runs(&path, &outcomes);
        runs.extend(r);
        without_objects += w;
        log_entries.push(LogEntry {
            path,
            fingerprint: input.log.fingerprint.clone(),
            attempts: input.log.attempts.len(),
            labelled: input.labels.len(),
            warnings: input
                .log
                .warnings
                .iter()
                .chain(input.journal_warnings)
                .cloned()
                .collect(),
        });
    }
    let summary = stats::summarise(&rows, classes);
    let per_model: Vec<ModelFigures> = models
        .iter()
        .enumerate()
        .map(|(mi, m)| {
            let entries: Vec<&AttemptPrediction> =
                attempts.iter().map(|a| &a.predictions[mi]).collect();
            let replayed: Vec<&AttemptReplay> = model_preds[mi].iter().flatten().copied().collect();
            model_figures(&m.entry.name, &model_rows[mi], &entries, &replayed, classes)
        })
        .collect();
    let piled: u32 = runs.iter().map(|r| r.objects).sum();
    let cleared: u32 = runs.iter().map(|r| r.cleared).sum();
    Report {
        generated_by: format!("graspcaps {}", env!("CARGO_PKG_VERSION")),
        tolerance: tol,
        classes: summary.confusion.classes.clone(),
        logs: log_entries,
        models: models.iter().map(|m| m.entry.clone()).collect(),
        outcome_sources: summary.outcomes_by_source.clone(),
        success: success(&rows, &summary),
        piles: Piles {
            runs,
            cleared: Rate::of(cleared, piled),
            attempts_without_objects: without_objects,
        },
        paired_classification: paired_classification(
            &per_model
                .iter()
                .map(|m| m.model.clone())
                .collect::<Vec<_>>(),
            &attempts,
        ),
        per_model,
        attempts,
        not_opened: Vec::new(),
    }
}

/// What model `model` said of attempt `a` (its replay `p`, `None` when it was not replayed).
fn prediction(
    model: &str,
    a: &Attempt,
    p: Option<&AttemptReplay>,
    tol: &Tolerance,
) -> AttemptPrediction {
    let grasp = p.and_then(|p| p.grasp.clone());
    AttemptPrediction {
        model: model.to_string(),
        predicted_class: p.and_then(|p| p.predicted_class.clone()),
        votes: p.map(|p| p.votes.clone()).unwrap_or_default(),
        agrees: match (&grasp, &a.executed_grasp) {
            (Some(g), Some(e)) => agrees(g, e, tol),
            _ => None,
        },
        grasp,
        problem: match p {
            Some(p) => p.problem.clone(),
            None => Some("not replayed".into()),
        },
        ms: p.map(|p| p.ms),
        segment: p.filter(|p| p.scene_points > 0).map(|p| SegmentSize {
            points: p.segment_points,
            scene_points: p.scene_points,
            segments: p.segments,
        }),
    }
}

/// One model's figures from its statistics rows `mrows`, its prediction of each attempt
/// (`entries`, in the same order) and the replays it has (`replayed`).
fn model_figures(
    model: &str,
    mrows: &[Row],
    entries: &[&AttemptPrediction],
    replayed: &[&AttemptReplay],
    classes: &[String],
) -> ModelFigures {
    let s = stats::summarise(mrows, classes);
    let mut per_scenario = BTreeMap::new();
    let mut per_scenario_class = BTreeMap::new();
    for sc in s.per_scenario.keys() {
        let subset: Vec<Row> = mrows
            .iter()
            .filter(|r| key(&r.scenario) == sc)
            .cloned()
            .collect();
        let sub = stats::summarise(&subset, classes);
        per_scenario.insert(sc.clone(), sub.confusion.accuracy);
        per_scenario_class.insert(sc.clone(), sub.class_accuracy);
    }
    let found = replayed.iter().filter(|p| p.grasp.is_some()).count() as u32;
    let compared = entries.iter().filter(|e| e.agrees.is_some()).count() as u32;
    let agreeing: Vec<Row> = entries
        .iter()
        .zip(mrows)
        .filter(|(e, _)| e.agrees == Some(true))
        .map(|(_, r)| r.clone())
        .collect();
    let agree_summary = stats::summarise(&agreeing, classes);
    ModelFigures {
        model: model.to_string(),
        accuracy: s.confusion.accuracy,
        accuracy_per_class: s.class_accuracy.clone(),
        accuracy_per_scenario: per_scenario,
        accuracy_per_scenario_class: per_scenario_class,
        confusion: s.confusion.clone(),
        grasps_found: Rate::of(found, replayed.len() as u32),
        agreement: Rate::of(agreeing.len() as u32, compared),
        success_when_agreeing: agree_summary.overall,
        success_when_agreeing_per_class: agree_summary.per_class,
        mean_quality: mean(
            replayed
                .iter()
                .filter_map(|p| p.grasp.as_ref().map(|g| g.quality)),
        ),
        mean_ms: mean(replayed.iter().map(|p| p.ms)),
    }
}

/// Short unique names for model files: their stems, numbered when two share one.
pub fn model_names(paths: &[&Path]) -> Vec<String> {
    let stems: Vec<String> = paths
        .iter()
        .map(|p| {
            p.file_stem()
                .map_or("model".into(), |s| s.to_string_lossy().into_owned())
        })
        .collect();
    stems
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if stems.iter().filter(|t| *t == s).count() > 1 {
                format!("{s}#{}", i + 1)
            } else {
                s.clone()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chosen(pos: [f64; 3], q: [f64; 4]) -> ChosenGrasp {
        ChosenGrasp {
            position: pos,
            orientation_xyzw: q,
            position_camera: [0.0; 3],
            width: 0.04,
            quality: 0.8,
            frame: "base_link".into(),
            fallback_rank: 0,
            predicted_hold: true,
            judged_score: 0.5,
        }
    }

    #[test]
    fn a_half_turn_about_the_approach_is_the_same_grasp() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // Identity against a half turn about z: the same grasp.
        assert!(grasp_angle([0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]) < 1e-9);
        // A quarter turn about z is 90 degrees away either way.
        let a = grasp_angle([0.0, 0.0, 0.0, 1.0], [0.0, 0.0, s, s]).to_degrees();
        assert!((a - 90.0).abs() < 1e-6, "{a}");
        // A half turn about x is not symmetric.
        let b = grasp_angle([0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]).to_degrees();
        assert!((b - 180.0).abs() < 1e-6, "{b}");
    }

    #[test]
    fn agreement_needs_position_orientation_and_frame() {
        let tol = Tolerance::default();
        let e = ExecutedGrasp {
            frame: "base_link".into(),
            position: [0.5, 0.0, 0.1],
            orientation_xyzw: [1.0, 0.0, 0.0, 0.0],
            width: 0.04,
        };
        assert_eq!(
            agrees(&chosen([0.51, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0]), &e, &tol),
            Some(true)
        );
        assert_eq!(
            agrees(&chosen([0.53, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0]), &e, &tol),
            Some(false)
        );
        assert_eq!(
            agrees(&chosen([0.5, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0]), &e, &tol),
            Some(false)
        );
        let mut other = chosen([0.5, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0]);
        other.frame = "world".into();
        assert_eq!(agrees(&other, &e, &tol), None);
    }

    fn step(attempt: u32, objects: &[&str], success: bool) -> PileStep {
        let mut objects: Vec<String> = objects.iter().map(|s| s.to_string()).collect();
        objects.sort();
        PileStep {
            attempt,
            pile: true,
            objects,
            success,
        }
    }

    #[test]
    fn piles_split_where_objects_reappear_and_clearing_is_capped() {
        let steps = vec![
            step(1, &["a", "b", "c"], true),
            step(2, &["b", "c"], false),
            step(3, &["b", "c"], true),
            step(4, &["c"], true),
            // A new pile: "d" was not in the previous scene.
            step(5, &["c", "d"], true),
            // The log names no objects: not counted, and it breaks the run.
            step(6, &[], true),
            // Operator labels can say success more often than there are objects.
            step(7, &["e"], true),
            step(8, &["e"], true),
            PileStep {
                attempt: 9,
                pile: false,
                objects: vec!["f".into()],
                success: true,
            },
        ];
        let (runs, without) = pile_runs("x.mcap", &steps);
        assert_eq!(without, 1);
        let got: Vec<(u32, u32, u32, u32, u32)> = runs
            .iter()
            .map(|r| {
                (
                    r.first_attempt,
                    r.last_attempt,
                    r.objects,
                    r.successes,
                    r.cleared,
                )
            })
            .collect();
        assert_eq!(got, [(1, 4, 3, 3, 3), (5, 5, 2, 1, 1), (7, 8, 1, 2, 1)]);
    }

    #[test]
    fn sub_multisets() {
        let v = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(is_sub_multiset(&v(&["a", "b"]), &v(&["a", "b", "c"])));
        assert!(is_sub_multiset(&v(&["a", "a"]), &v(&["a", "a", "b"])));
        assert!(!is_sub_multiset(&v(&["a", "a"]), &v(&["a", "b"])));
        assert!(!is_sub_multiset(&v(&["d"]), &v(&["a", "b"])));
        assert!(is_sub_multiset(&v(&[]), &v(&["a"])));
    }

    #[test]
    fn duplicate_model_stems_are_numbered() {
        let a = Path::new("a/graspcaps.onnx");
        let b = Path::new("b/graspcaps.onnx");
        let c = Path::new("baseline.onnx");
        assert_eq!(
            model_names(&[a, b, c]),
            ["graspcaps#1", "graspcaps#2", "baseline"]
        );
    }
}
