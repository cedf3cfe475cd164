//! Writing a [`Report`]: JSON (every figure), CSV (one row per attempt and model), and Markdown and
//! HTML built from the same sections and tables, so the two always show the same numbers. The
//! HTML page is self-contained: inline CSS and inline SVG charts, no scripts, no links.

use std::{collections::BTreeMap, fmt::Write as _};

use super::{Counted, Report, ReportError, charts};
use crate::{labels::summary::Source, log::Outcome, stats::Rate};

/// Output formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Md,
    Html,
    Csv,
    Json,
}

impl Format {
    pub fn file_name(self) -> &'static str {
        match self {
            Format::Md => "report.md",
            Format::Html => "report.html",
            Format::Csv => "attempts.csv",
            Format::Json => "report.json",
        }
    }
}

/// "3/4 (75.0%, 95% CI 30.1-95.4%)", or "-" without attempts.
pub fn rate(r: &Rate) -> String {
    match (r.rate, r.low, r.high) {
        (Some(p), Some(lo), Some(hi)) => format!(
            "{}/{} ({:.1}%, 95% CI {:.1}-{:.1}%)",
            r.successes,
            r.attempts,
            p * 100.0,
            lo * 100.0,
            hi * 100.0
        ),
        _ => "-".into(),
    }
}

/// Where a rate's outcomes came from: "operator labels", "recorded", or both with counts.
pub fn sources(c: &Counted) -> String {
    match (c.from_operator, c.from_recorded) {
        (0, 0) => "-".into(),
        (_, 0) => "operator labels".into(),
        (0, _) => "recorded in the log".into(),
        (o, r) => format!("{o} operator labels, {r} recorded"),
    }
}

fn source(s: Option<Source>) -> &'static str {
    match s {
        Some(Source::Operator) => "operator",
        Some(Source::Recorded) => "recorded",
        None => "",
    }
}

/// A table: a header row and rows of cells.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

/// A chart of a section (drawn only in HTML).
pub enum Chart {
    /// Per-class grasp success: the executed grasps, and per model the attempts where it agrees.
    Success,
    /// Per-class classification accuracy, one series per model.
    Accuracy,
    /// The confusion matrix of model `i`.
    Confusion(usize),
}

/// A titled part of the report.
pub struct Section {
    pub title: String,
    pub text: Vec<String>,
    pub charts: Vec<Chart>,
    pub tables: Vec<Table>,
}

fn s(v: impl Into<String>) -> String {
    v.into()
}

/// The report's sections, shared by Markdown and HTML.
pub fn sections(r: &Report) -> Vec<Section> {
    let mut out = vec![overview(r), grasp_success(r), piles(r)];
    if !r.per_model.is_empty() {
        out.push(classification(r));
        out.push(replayed_grasps(r));
        out.extend(confusion_matrices(r));
    }
    out.push(attempts(r));
    out
}

/// A table header: `first`, then one column per model.
fn model_header(r: &Report, first: &str) -> Vec<String> {
    std::iter::once(s(first))
        .chain(r.per_model.iter().map(|m| m.model.clone()))
        .collect()
}

/// The logs, where the outcomes come from, the overall figures.
fn overview(r: &Report) -> Section {
    let total: usize = r.logs.iter().map(|l| l.attempts).sum();
    let by = |k: &str| r.outcome_sources.get(k).copied().unwrap_or(0);
    Section {
        title: s("Overview"),
        text: vec![
            format!(
                "{} attempts in {} logs. Outcomes: {} from operator labels, {} recorded in the logs (attempts without a label), {} without an outcome (unlabelled and not recorded, or skipped).",
                total,
                r.logs.len(),
                by("operator"),
                by("recorded"),
                r.success.without_outcome
            ),
            format!("Grasp success overall: {}.", rate(&r.success.overall.rate)),
            match r.not_opened.len() {
                0 => s("Every log given was opened."),
                n => format!(
                    "{n} of the {} logs given could not be opened (listed below as \"not opened\"); their attempts are not counted.",
                    n + r.logs.len()
                ),
            },
            match r.piles.cleared.rate {
                Some(_) => format!(
                    "Pile objects cleared: {} over {} piles.",
                    rate(&r.piles.cleared),
                    r.piles.runs.len()
                ),
                None => s("No pile attempts with recorded objects."),
            },
        ],
        charts: vec![],
        tables: vec![Table {
            header: ["log", "attempts", "labelled", "warnings"].map(s).to_vec(),
            rows: r
                .logs
                .iter()
                .map(|l| {
                    vec![
                        l.path.clone(),
                        l.attempts.to_string(),
                        l.labelled.to_string(),
                        if l.warnings.is_empty() {
                            s("-")
                        } else {
                            l.warnings.join("; ")
                        },
                    ]
                })
                .chain(r.not_opened.iter().map(|n| {
                    vec![
                        n.path.clone(),
                        s("-"),
                        s("-"),
                        format!("not opened: {}", n.error),
                    ]
                }))
                .collect(),
        }],
    }
}

/// Grasp success per scenario and class.
fn grasp_success(r: &Report) -> Section {
    let mut success = Table {
        header: ["scenario", "class", "grasp success", "outcomes from"]
            .map(s)
            .to_vec(),
        rows: vec![],
    };
    for (sc, classes) in &r.success.per_scenario_class {
        for (c, v) in classes {
            success
                .rows
                .push(vec![sc.clone(), c.clone(), rate(&v.rate), sources(v)]);
        }
        let v = &r.success.per_scenario[sc];
        success
            .rows
            .push(vec![sc.clone(), s("all"), rate(&v.rate), sources(v)]);
    }
    for (c, v) in &r.success.per_class {
        success
            .rows
            .push(vec![s("all"), c.clone(), rate(&v.rate), sources(v)]);
    }
    let o = &r.success.overall;
    success
        .rows
        .push(vec![s("all"), s("all"), rate(&o.rate), sources(o)]);
    Section {
        title: s("Grasp success"),
        text: vec![s(
            "Outcomes of the executed grasps: the operator's label where there is one, else the outcome recorded in the log. Intervals are 95% Wilson score intervals.",
        )],
        charts: vec![Chart::Success],
        tables: vec![success],
    }
}

/// The piles and how much of each was cleared.
fn piles(r: &Report) -> Section {
    Section {
        title: s("Piles"),
        text: vec![
            s("A pile is a run of consecutive pile attempts whose objects are each a subset of the previous attempt's; each success removes one object."),
            format!("Cleared: {}.", rate(&r.piles.cleared)),
        ]
        .into_iter()
        .chain((r.piles.attempts_without_objects > 0).then(|| {
            format!(
                "{} pile attempts name no objects in their log and are not counted.",
                r.piles.attempts_without_objects
            )
        }))
        .collect(),
        charts: vec![],
        tables: vec![Table {
            header: ["log", "attempts", "objects", "successes", "cleared"].map(s).to_vec(),
            rows: r
                .piles
                .runs
                .iter()
                .map(|p| {
                    vec![
                        p.log.clone(),
                        format!("{}-{}", p.first_attempt, p.last_attempt),
                        p.objects.to_string(),
                        p.successes.to_string(),
                        p.cleared.to_string(),
                    ]
                })
                .collect(),
        }],
    }
}

/// Each model's classification accuracy per scenario and class.
fn classification(r: &Report) -> Section {
    let header = |first: &str| model_header(r, first);
    let mut classes: Vec<String> = r.classes.clone();
    classes.retain(|c| {
        r.per_model
            .iter()
            .any(|m| m.accuracy_per_class.contains_key(c))
    });
    let cell = |r: Option<&Rate>| r.map_or(s("-"), rate);
    let mut acc = Table {
        header: [s("scenario")]
            .into_iter()
            .chain(header("true class"))
            .collect(),
        rows: vec![],
    };
    let scenarios: std::collections::BTreeSet<&String> = r
        .per_model
        .iter()
        .flat_map(|m| m.accuracy_per_scenario.keys())
        .collect();
    for sc in &scenarios {
        for c in &classes {
            let cells: Vec<String> = r
                .per_model
                .iter()
                .map(|m| {
                    cell(
                        m.accuracy_per_scenario_class
                            .get(*sc)
                            .and_then(|x| x.get(c)),
                    )
                })
                .collect();
            if cells.iter().any(|x| x != "-") {
                acc.rows.push(
                    [(*sc).clone(), c.clone()]
                        .into_iter()
                        .chain(cells)
                        .collect(),
                );
            }
        }
        acc.rows.push(
            [(*sc).clone(), s("all")]
                .into_iter()
                .chain(
                    r.per_model
                        .iter()
                        .map(|m| cell(m.accuracy_per_scenario.get(*sc))),
                )
                .collect(),
        );
    }
    for c in &classes {
        acc.rows.push(
            [s("all"), c.clone()]
                .into_iter()
                .chain(
                    r.per_model
                        .iter()
                        .map(|m| cell(m.accuracy_per_class.get(c))),
                )
                .collect(),
        );
    }
    acc.rows.push(
        [s("all"), s("all")]
            .into_iter()
            .chain(r.per_model.iter().map(|m| rate(&m.accuracy)))
            .collect(),
    );
    let mut tables = vec![acc];
    let mut text = vec![s(
        "Predicted class (majority vote over the permutations) against the true class: the operator's, else the grasped object's class recorded in the log.",
    )];
    if !r.paired_classification.is_empty() {
        text.push(s(
            "Each later model paired with the first on the attempts both classified: right where the other was wrong, and the exact two-sided McNemar test of those counts.",
        ));
        tables.push(Table {
            header: [
                "model A",
                "model B",
                "both right",
                "only A",
                "only B",
                "neither",
                "McNemar p",
            ]
            .map(s)
            .to_vec(),
            rows: r
                .paired_classification
                .iter()
                .map(|p| {
                    vec![
                        p.a.clone(),
                        p.b.clone(),
                        p.both_right.to_string(),
                        p.only_a.to_string(),
                        p.only_b.to_string(),
                        p.neither.to_string(),
                        format!("{:.3}", p.p_value),
                    ]
                })
                .collect(),
        });
    }
    Section {
        title: s("Classification"),
        text,
        charts: vec![Chart::Accuracy],
        tables,
    }
}

/// Each model's grasps against the executed ones.
fn replayed_grasps(r: &Report) -> Section {
    let header = |first: &str| model_header(r, first);
    let mut grasps = Table {
        header: [
            "model",
            "grasp found",
            "agrees with executed",
            "success when agreeing",
            "mean quality",
            "mean time per attempt",
        ]
        .map(s)
        .to_vec(),
        rows: vec![],
    };
    for m in &r.per_model {
        grasps.rows.push(vec![
            m.model.clone(),
            rate(&m.grasps_found),
            rate(&m.agreement),
            rate(&m.success_when_agreeing),
            m.mean_quality.map_or(s("-"), |q| format!("{q:.3}")),
            m.mean_ms.map_or(s("-"), |t| format!("{t:.0} ms")),
        ]);
    }
    let mut per_class = Table {
        header: header("class"),
        rows: vec![],
    };
    let agreeing: std::collections::BTreeSet<&String> = r
        .per_model
        .iter()
        .flat_map(|m| m.success_when_agreeing_per_class.keys())
        .collect();
    for c in agreeing {
        per_class.rows.push(
            std::iter::once(c.clone())
                .chain(r.per_model.iter().map(|m| {
                    m.success_when_agreeing_per_class
                        .get(c)
                        .map_or(s("-"), rate)
                }))
                .collect(),
        );
    }
    Section {
        title: s("Replayed grasps"),
        text: vec![format!(
            "A replay cannot execute a grasp. A model is credited with an attempt's outcome only where its chosen grasp agrees with the executed one: within {:.0} mm and {:.0} degrees (a half turn about the approach axis is the same grasp), in the same frame.",
            r.tolerance.position_m * 1e3,
            r.tolerance.rotation_deg
        )],
        charts: vec![],
        tables: vec![grasps, per_class],
    }
}

/// Each model's confusion matrix.
fn confusion_matrices(r: &Report) -> Vec<Section> {
    r.per_model
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let c = &m.confusion;
            Section {
                title: format!("Confusion matrix: {}", m.model),
                text: vec![format!(
                    "Rows: true class; columns: predicted class. Accuracy {}.",
                    rate(&c.accuracy)
                )],
                charts: vec![Chart::Confusion(i)],
                tables: vec![Table {
                    header: std::iter::once(s("true \\ predicted"))
                        .chain(c.classes.iter().cloned())
                        .collect(),
                    rows: c
                        .classes
                        .iter()
                        .zip(&c.counts)
                        .map(|(t, row)| {
                            std::iter::once(t.clone())
                                .chain(row.iter().map(|k| k.to_string()))
                                .collect()
                        })
                        .collect(),
                }],
            }
        })
        .collect()
}

/// The per-attempt table.
fn attempts(r: &Report) -> Section {
    let mut header: Vec<String> = ["log", "attempt", "scenario", "true class", "outcome"]
        .map(s)
        .to_vec();
    for m in &r.models {
        header.push(format!("{}: predicted", m.name));
        header.push(format!("{}: grasp quality", m.name));
        header.push(format!("{}: agrees", m.name));
        header.push(format!("{}: segment", m.name));
    }
    header.push(s("note"));
    let rows = r
        .attempts
        .iter()
        .map(|a| {
            let mut row = vec![
                a.log.clone(),
                a.attempt.to_string(),
                a.scenario.clone().unwrap_or_else(|| s("-")),
                match &a.true_class {
                    Some(c) => format!("{c} ({})", source(a.true_class_source)),
                    None => s("-"),
                },
                match a.outcome {
                    Some(o) => format!("{o} ({})", source(a.outcome_source)),
                    None => s("-"),
                },
            ];
            for p in &a.predictions {
                row.push(p.predicted_class.clone().unwrap_or_else(|| s("-")));
                row.push(match (&p.grasp, &p.problem) {
                    (Some(g), _) => format!("{:.3}", g.quality),
                    (None, Some(problem)) => format!("none ({problem})"),
                    (None, None) => s("none"),
                });
                row.push(s(match p.agrees {
                    Some(true) => "yes",
                    Some(false) => "no",
                    None => "-",
                }));
                row.push(p.segment.map_or(s("-"), |g| {
                    format!(
                        "{} of {} points, {} segments",
                        g.points, g.scene_points, g.segments
                    )
                }));
            }
            row.push(a.note.clone().unwrap_or_default());
            row
        })
        .collect();
    Section {
        title: s("Attempts"),
        text: vec![s(
            "Sources: operator = the operator's label; recorded = the log's own record.",
        )],
        charts: vec![],
        tables: vec![Table { header, rows }],
    }
}

fn md_cell(v: &str) -> String {
    v.replace('|', "\\|").replace('\n', " ")
}

/// The report as Markdown.
pub fn markdown(r: &Report) -> String {
    let mut out = format!("# Grasp trial report\n\nGenerated by {}.\n", r.generated_by);
    for sec in sections(r) {
        let _ = write!(out, "\n## {}\n\n", sec.title);
        for t in &sec.text {
            let _ = writeln!(out, "{t}\n");
        }
        for t in &sec.tables {
            if t.rows.is_empty() {
                out.push_str("(none)\n\n");
                continue;
            }
            let line = |cells: &[String]| {
                format!(
                    "| {} |\n",
                    cells
                        .iter()
                        .map(|c| md_cell(c))
                        .collect::<Vec<_>>()
                        .join(" | ")
                )
            };
            out.push_str(&line(&t.header));
            out.push_str(&format!("|{}\n", "---|".repeat(t.header.len())));
            for row in &t.rows {
                out.push_str(&line(row));
            }
            out.push('\n');
        }
    }
    out
}

/// The report as JSON (every figure).
pub fn json(r: &Report) -> String {
    serde_json::to_string_pretty(r).expect("the report serialises")
}

/// The CSV columns.
pub const CSV_HEADER: [&str; 31] = [
    "log",
    "attempt",
    "scenario",
    "model",
    "true_class",
    "predicted_class",
    "frame",
    "x",
    "y",
    "z",
    "qx",
    "qy",
    "qz",
    "qw",
    "width",
    "score",
    "label",
    "label_source",
    "label_applies",
    "executed_x",
    "executed_y",
    "executed_z",
    "executed_qx",
    "executed_qy",
    "executed_qz",
    "executed_qw",
    "executed_width",
    "segment_points",
    "scene_points",
    "segments",
    "problem",
];

fn csv_error(e: impl std::fmt::Display) -> ReportError {
    ReportError::Csv(e.to_string())
}

/// One row per attempt and model (one per attempt without models): the model's chosen grasp
/// (`x..qw` in `frame`, metres; `width` in metres; `score` its smoothed quality), `label` the
/// attempt's outcome (1 success, 0 failure, empty without one), `label_applies` whether the
/// chosen grasp agrees with the executed one, the executed grasp, the classified segment's size
/// (its points, the points above the table, the segments found), and `problem` why the model
/// gave no prediction or grasp. A log that could not be opened is one row of its path and
/// `problem` "not opened: ...".
pub fn csv(r: &Report) -> Result<String, ReportError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(CSV_HEADER).map_err(csv_error)?;
    let num = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.6}"));
    for a in &r.attempts {
        let label = match a.outcome {
            Some(Outcome::Success) => "1",
            Some(Outcome::Failure) => "0",
            None => "",
        };
        let executed: Vec<String> = (0..8)
            .map(|i| {
                num(a.executed.as_ref().map(|e| match i {
                    0..3 => e.position[i],
                    3..7 => e.orientation_xyzw[i - 3],
                    _ => e.width,
                }))
            })
            .collect();
        let none = super::AttemptPrediction {
            model: String::new(),
            predicted_class: None,
            votes: vec![],
            grasp: None,
            agrees: None,
            problem: None,
            ms: None,
            segment: None,
        };
        let predictions: Vec<&super::AttemptPrediction> = if a.predictions.is_empty() {
            vec![&none]
        } else {
            a.predictions.iter().collect()
        };
        for p in predictions {
            let g = p.grasp.as_ref();
            let mut row = vec![
                a.log.clone(),
                a.attempt.to_string(),
                a.scenario.clone().unwrap_or_default(),
                p.model.clone(),
                a.true_class.clone().unwrap_or_default(),
                p.predicted_class.clone().unwrap_or_default(),
                g.map(|g| g.frame.clone()).unwrap_or_default(),
            ];
            row.extend((0..3).map(|i| num(g.map(|g| g.position[i]))));
            row.extend((0..4).map(|i| num(g.map(|g| g.orientation_xyzw[i]))));
            row.push(num(g.map(|g| g.width)));
            row.push(num(g.map(|g| g.quality)));
            row.push(label.into());
            row.push(source(a.outcome_source).into());
            row.push(p.agrees.map_or(String::new(), |x| (x as u8).to_string()));
            row.extend(executed.iter().cloned());
            let seg = p.segment.as_ref();
            row.push(seg.map_or(String::new(), |s| s.points.to_string()));
            row.push(seg.map_or(String::new(), |s| s.scene_points.to_string()));
            row.push(seg.map_or(String::new(), |s| s.segments.to_string()));
            row.push(p.problem.clone().unwrap_or_default());
            w.write_record(&row).map_err(csv_error)?;
        }
    }
    for n in &r.not_opened {
        let mut row = vec![String::new(); CSV_HEADER.len()];
        row[0] = n.path.clone();
        row[CSV_HEADER.len() - 1] = format!("not opened: {}", n.error);
        w.write_record(&row).map_err(csv_error)?;
    }
    String::from_utf8(w.into_inner().map_err(csv_error)?).map_err(csv_error)
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1100px;color:#222}\
table{border-collapse:collapse;margin:0.8em 0;font-size:0.9em}\
th,td{border:1px solid #bbb;padding:3px 8px;text-align:left}th{background:#eef}\
figure{margin:1em 0}svg{max-width:100%;height:auto}";

fn esc(v: &str) -> String {
    html_escape::encode_text(v).into_owned()
}

fn chart_svg(r: &Report, c: &Chart) -> Result<String, ReportError> {
    match c {
        Chart::Success => {
            let executed: BTreeMap<String, Rate> = r
                .success
                .per_class
                .iter()
                .map(|(k, v)| (k.clone(), v.rate))
                .collect();
            let mut series = vec![charts::Series {
                name: "executed grasps",
                per_class: &executed,
                overall: r.success.overall.rate,
            }];
            let names: Vec<String> = r
                .per_model
                .iter()
                .map(|m| format!("{} (agreeing)", m.model))
                .collect();
            for (m, name) in r.per_model.iter().zip(&names) {
                series.push(charts::Series {
                    name,
                    per_class: &m.success_when_agreeing_per_class,
                    overall: m.success_when_agreeing,
                });
            }
            charts::rate_bars("Grasp success per class", "success", &r.classes, &series)
        }
        Chart::Accuracy => {
            let series: Vec<charts::Series> = r
                .per_model
                .iter()
                .map(|m| charts::Series {
                    name: &m.model,
                    per_class: &m.accuracy_per_class,
                    overall: m.accuracy,
                })
                .collect();
            charts::rate_bars(
                "Classification accuracy per class",
                "accuracy",
                &r.classes,
                &series,
            )
        }
        Chart::Confusion(i) => {
            let m = &r.per_model[*i];
            charts::confusion(&format!("Confusion matrix: {}", m.model), &m.confusion)
        }
    }
}

/// The report as one self-contained HTML page.
pub fn html(r: &Report) -> Result<String, ReportError> {
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>Grasp trial report</title><style>{STYLE}</style></head><body>\n<h1>Grasp trial report</h1>\n<p>Generated by {}.</p>\n",
        esc(&r.generated_by)
    );
    for sec in sections(r) {
        let _ = writeln!(out, "<h2>{}</h2>", esc(&sec.title));
        for t in &sec.text {
            let _ = writeln!(out, "<p>{}</p>", esc(t));
        }
        for c in &sec.charts {
            let _ = writeln!(out, "<figure>{}</figure>", chart_svg(r, c)?);
        }
        for t in &sec.tables {
            if t.rows.is_empty() {
                out.push_str("<p>(none)</p>\n");
                continue;
            }
            out.push_str("<table><thead><tr>");
            for h in &t.header {
                let _ = write!(out, "<th>{}</th>", esc(h));
            }
            out.push_str("</tr></thead><tbody>\n");
            for row in &t.rows {
                out.push_str("<tr>");
                for c in row {
                    let _ = write!(out, "<td>{}</td>", esc(c));
                }
                out.push_str("</tr>\n");
            }
            out.push_str("</tbody></table>\n");
        }
    }
    out.push_str("</body></html>\n");
    Ok(out)
}
