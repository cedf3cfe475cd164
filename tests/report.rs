//! Reports: every figure equals what the statistics module computes from the labels, the files
//! say the same thing, and the command compares two models and survives bad input.

use crate::common::{bin, root};
use std::collections::BTreeMap;

use graspcaps::{
    classes::CLASSES,
    grasp::ChosenGrasp,
    labels::{
        journal::{Label, Verdict},
        summary::{self as stats, Row, Source},
    },
    log::{Outcome, ReadOptions, TrialLog},
    replay::{AttemptReplay, Replay},
    report::{self, LogInput, ModelEntry, ModelInput, Tolerance, render},
};

fn open(name: &str) -> TrialLog {
    TrialLog::open(&root().join("trials").join(name), &ReadOptions::default()).unwrap()
}

fn label(verdict: Option<Verdict>, class: Option<&str>) -> Label {
    Label {
        verdict,
        true_class: class.map(String::from),
        note: Some("checked".into()),
    }
}

/// A fake replay: `class(attempt)` predicts, grasps at the executed grasp where `agree(attempt)`,
/// 10 cm away otherwise.
fn fake(
    log: &TrialLog,
    class: impl Fn(u32, Option<String>) -> String,
    agree: impl Fn(u32) -> bool,
) -> Replay {
    let attempts = log
        .attempts
        .iter()
        .map(|a| {
            let truth = stats::true_class(&Label::default(), a);
            let grasp = a.executed_grasp.as_ref().map(|e| ChosenGrasp {
                position: [
                    e.position[0] + if agree(a.attempt) { 0.0 } else { 0.1 },
                    e.position[1],
                    e.position[2],
                ],
                orientation_xyzw: e.orientation_xyzw,
                position_camera: [0.0; 3],
                width: e.width,
                quality: 0.5,
                frame: e.frame.clone(),
                fallback_rank: 0,
                predicted_hold: true,
                judged_score: 0.5,
            });
            AttemptReplay {
                attempt: a.attempt,
                predicted_class: Some(class(a.attempt, truth)),
                votes: vec![],
                grasp,
                problem: None,
                ms: 10.0,
                points: vec![],
                fitness: vec![],
                ..Default::default()
            }
        })
        .collect();
    Replay {
        model: "fake".into(),
        model_sha256: "0".into(),
        log_fingerprint: log.fingerprint.clone(),
        settings_key: "k".into(),
        attempts,
    }
}

#[test]
fn every_figure_equals_the_statistics_module() {
    let logs = [open("isolated.mcap"), open("pile.mcap")];
    let labels: [BTreeMap<u32, Label>; 2] = [
        [
            (1, label(Some(Verdict::Success), Some("mug"))),
            (2, label(Some(Verdict::Skip), None)),
            (3, label(Some(Verdict::Failure), None)),
            (4, label(None, Some("bottle"))),
        ]
        .into(),
        [(2, label(Some(Verdict::Success), None))].into(),
    ];
    let a: Vec<Replay> = logs
        .iter()
        .map(|l| {
            fake(
                l,
                |n, t| {
                    if n % 2 == 0 {
                        t.unwrap_or_default()
                    } else {
                        "box".into()
                    }
                },
                |n| n <= 5,
            )
        })
        .collect();
    let b: Vec<Replay> = logs
        .iter()
        .map(|l| fake(l, |_, _| "sphere".into(), |n| n % 3 == 0))
        .collect();
    let none: Vec<String> = vec![];
    let inputs: Vec<LogInput> = logs
        .iter()
        .zip(&labels)
        .map(|(log, labels)| LogInput {
            log,
            labels,
            journal_warnings: &none,
        })
        .collect();
    let entry = |n: &str| ModelEntry {
        name: n.into(),
        path: n.into(),
        sha256: n.into(),
    };
    let models = [
        ModelInput {
            entry: entry("a"),
            replays: a.iter().collect(),
        },
        ModelInput {
            entry: entry("b"),
            replays: b.iter().collect(),
        },
    ];
    let classes: Vec<String> = CLASSES.map(String::from).to_vec();
    let r = report::build(&inputs, &models, &classes, Tolerance::default());

    // The same rows, straight from the statistics module.
    let mut rows = Vec::new();
    let mut attempts = Vec::new();
    for (log, labels) in logs.iter().zip(&labels) {
        for at in &log.attempts {
            let l = labels.get(&at.attempt).cloned().unwrap_or_default();
            rows.push(Row {
                true_class: stats::true_class(&l, at),
                predicted_class: None,
                scenario: at.scenario.clone(),
                outcome: stats::outcome(&l, at),
            });
            attempts.push(at.clone());
        }
    }
    let s = stats::summarise(&rows, &classes);
    assert_eq!(r.success.overall.rate, s.overall);
    assert_eq!(r.success.without_outcome, s.without_outcome);
    assert_eq!(r.outcome_sources, s.outcomes_by_source);
    assert_eq!(r.success.per_class.len(), s.per_class.len());
    for (c, v) in &s.per_class {
        assert_eq!(r.success.per_class[c].rate, *v, "class {c}");
    }
    for (sc, v) in &s.per_scenario {
        assert_eq!(r.success.per_scenario[sc].rate, *v, "scenario {sc}");
        for (c, w) in &s.per_scenario_class[sc] {
            assert_eq!(r.success.per_scenario_class[sc][c].rate, *w, "{sc} {c}");
        }
    }
    // Three operator verdicts count (the skip does not); every other outcome is the log's.
    assert_eq!(r.success.overall.from_operator, 3);
    let recorded = rows
        .iter()
        .filter(|x| matches!(x.outcome, Some((_, Source::Recorded))))
        .count();
    assert_eq!(r.success.overall.from_recorded as usize, recorded);
    assert_eq!(r.attempts.len(), 20);
    assert_eq!(r.attempts[1].outcome, None, "the skip");
    assert_eq!(r.attempts[0].outcome_source, Some(Source::Operator));
    assert_eq!(r.attempts[3].true_class.as_deref(), Some("bottle"));
    assert_eq!(r.attempts[3].true_class_source, Some(Source::Operator));

    // Per model: the confusion matrix and accuracies from its predictions.
    for (mi, reps) in [&a, &b].into_iter().enumerate() {
        let preds: Vec<&AttemptReplay> = reps.iter().flat_map(|x| &x.attempts).collect();
        let mrows: Vec<Row> = rows
            .iter()
            .zip(&preds)
            .map(|(row, p)| Row {
                predicted_class: p.predicted_class.clone(),
                ..row.clone()
            })
            .collect();
        let ms = stats::summarise(&mrows, &classes);
        let m = &r.per_model[mi];
        assert_eq!(m.confusion, ms.confusion);
        assert_eq!(m.accuracy, ms.confusion.accuracy);
        assert_eq!(m.accuracy_per_class, ms.class_accuracy);
        for (sc, per_class) in &m.accuracy_per_scenario_class {
            let subset: Vec<Row> = mrows
                .iter()
                .filter(|x| x.scenario.as_deref() == Some(sc))
                .cloned()
                .collect();
            let sub = stats::summarise(&subset, &classes);
            assert_eq!(*per_class, sub.class_accuracy, "{sc}");
            assert_eq!(m.accuracy_per_scenario[sc], sub.confusion.accuracy, "{sc}");
        }
        assert_eq!(m.accuracy_per_scenario_class.len(), 2);
        // Agreement: exactly the attempts faked at the executed grasp.
        let agree = |n: u32| if mi == 0 { n <= 5 } else { n.is_multiple_of(3) };
        let with_grasp: Vec<usize> = (0..attempts.len())
            .filter(|i| attempts[*i].executed_grasp.is_some())
            .collect();
        let agreeing: Vec<usize> = with_grasp
            .iter()
            .copied()
            .filter(|i| agree(attempts[*i].attempt))
            .collect();
        assert_eq!(m.agreement.attempts as usize, with_grasp.len());
        assert_eq!(m.agreement.successes as usize, agreeing.len());
        let ok = agreeing
            .iter()
            .filter(|i| matches!(rows[**i].outcome, Some((Outcome::Success, _))))
            .count();
        let counted = agreeing
            .iter()
            .filter(|i| rows[**i].outcome.is_some())
            .count();
        assert_eq!(
            m.success_when_agreeing,
            graspcaps::stats::Rate::of(ok as u32, counted as u32)
        );
    }
    // Model a gets the even attempts right wherever the true class is known and not relabelled.
    assert!(r.per_model[0].accuracy.successes > 0);
    assert_eq!(
        r.per_model[1].accuracy.successes,
        rows.iter()
            .filter(|x| x.true_class.as_deref() == Some("sphere"))
            .count() as u32
    );

    // Piles: a clearing count can be checked against the log's own object lists.
    let pile_attempts = logs[1].attempts.len() as u32;
    let run_attempts: u32 = r
        .piles
        .runs
        .iter()
        .map(|p| p.last_attempt - p.first_attempt + 1)
        .sum();
    assert_eq!(
        run_attempts + r.piles.attempts_without_objects,
        pile_attempts
    );
    assert_eq!(
        r.piles.cleared.attempts,
        r.piles.runs.iter().map(|p| p.objects).sum::<u32>()
    );
    assert_eq!(
        r.piles.cleared.successes,
        r.piles.runs.iter().map(|p| p.cleared).sum::<u32>()
    );
    let pile_successes = rows[10..]
        .iter()
        .filter(|x| matches!(x.outcome, Some((Outcome::Success, _))))
        .count() as u32;
    assert_eq!(
        r.piles.runs.iter().map(|p| p.successes).sum::<u32>(),
        pile_successes
    );

    // The files carry the same figures.
    let md = render::markdown(&r);
    assert!(md.contains(&render::rate(&s.overall)), "{md}");
    assert!(md.contains(&render::rate(&r.per_model[0].accuracy)));
    let json: serde_json::Value = serde_json::from_str(&render::json(&r)).unwrap();
    assert_eq!(json["success"]["overall"]["successes"], s.overall.successes);
    assert_eq!(json["success"]["overall"]["attempts"], s.overall.attempts);
    assert_eq!(
        json["per_model"][1]["confusion"]["correct"],
        r.per_model[1].confusion.correct
    );
    let csv = render::csv(&r).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    assert_eq!(
        reader.headers().unwrap().iter().collect::<Vec<_>>(),
        render::CSV_HEADER
    );
    let records: Vec<csv::StringRecord> = reader.records().map(|x| x.unwrap()).collect();
    assert_eq!(records.len(), 40, "one row per attempt and model");
    let ones = records
        .iter()
        .filter(|x| &x[3] == "a" && &x[16] == "1")
        .count();
    assert_eq!(ones as u32, s.overall.successes);
    let html = render::html(&r).unwrap();
    assert_eq!(
        html.matches("<svg").count(),
        4,
        "success, accuracy and two confusion charts"
    );
    assert!(html.contains(&html_escape::encode_text(&render::rate(&s.overall)).into_owned()));
    assert!(!html.contains("<script") && !html.contains("src=\"http"));
}

#[test]
fn the_command_compares_two_models_and_keeps_a_torn_journal_s_labels() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("isolated.mcap");
    std::fs::copy(root().join("trials/isolated.mcap"), &log).unwrap();
    let fp = TrialLog::open(&log, &ReadOptions::default())
        .unwrap()
        .fingerprint
        .clone();
    // One complete label, then a line cut off mid-write.
    let line = serde_json::json!({"log": fp, "attempt": 1, "label": {"verdict": "failure", "true_class": null, "note": null}, "time_ms": 1});
    std::fs::write(
        dir.path().join("isolated.mcap.labels.jsonl"),
        format!("{line}\n{{\"log\":\"{fp}\",\"attempt\":2,\"lab"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let run = bin()
        .arg("report")
        .arg(dir.path())
        .args([
            "--model",
            "models/graspcaps.onnx",
            "--model",
            "models/baseline.onnx",
            "--out",
        ])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    for f in ["report.md", "report.html", "attempts.csv", "report.json"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let names: Vec<&str> = json["per_model"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["model"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["graspcaps", "baseline"]);
    // The two models' classes paired on the same attempts, counted from the attempts' own
    // predictions, with the McNemar test of the discordant counts; shown in the Markdown too.
    let mut counts = [0u64; 4];
    for a in json["attempts"].as_array().unwrap() {
        let Some(truth) = a["true_class"].as_str() else {
            continue;
        };
        let right = |i: usize| {
            a["predictions"][i]["predicted_class"]
                .as_str()
                .map(|p| p == truth)
        };
        if let (Some(x), Some(y)) = (right(0), right(1)) {
            counts[match (x, y) {
                (true, true) => 0,
                (true, false) => 1,
                (false, true) => 2,
                (false, false) => 3,
            }] += 1;
        }
    }
    let paired = &json["paired_classification"][0];
    assert_eq!(
        [
            &paired["both_right"],
            &paired["only_a"],
            &paired["only_b"],
            &paired["neither"]
        ]
        .map(|v| v.as_u64().unwrap()),
        counts
    );
    assert!(counts.iter().sum::<u64>() > 0);
    let p = graspcaps::stats::mcnemar(counts[1] as u32, counts[2] as u32);
    assert!((paired["p_value"].as_f64().unwrap() - p).abs() < 1e-12);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("McNemar p") && md.contains(&format!("{p:.3}")),
        "{md}"
    );
    assert_eq!(json["outcome_sources"]["operator"], 1);
    assert_eq!(json["attempts"][0]["outcome"], "failure");
    let warnings = json["logs"][0]["warnings"].to_string();
    assert!(warnings.contains("cut off mid-write"), "{warnings}");
    // Both replays are cached side by side.
    let cache: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("isolated.mcap.graspcaps-cache.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(cache["replays"].as_array().unwrap().len(), 2);
    // What the command prints is the report's own figure.
    let stdout = String::from_utf8_lossy(&run.stdout);
    let overall = &json["success"]["overall"];
    assert!(
        stdout.contains(&format!("{}/{}", overall["successes"], overall["attempts"])),
        "{stdout}"
    );
}

#[test]
fn bad_input_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, b"not an mcap file at all").unwrap();
    let run = bin()
        .arg("report")
        .arg(&bad)
        .arg("--no-model")
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("bad.mcap"));
    let model = dir.path().join("broken.onnx");
    std::fs::write(&model, b"\x08\x07garbage").unwrap();
    let run = bin()
        .arg("report")
        .arg(root().join("trials/isolated.mcap"))
        .arg("--model")
        .arg(&model)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("broken.onnx"));
}

/// An archive with a log that cannot be opened: the report is still written, from the others,
/// and every format lists the broken log with its error.
#[test]
fn a_log_that_fails_to_open_is_listed_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        root().join("trials/isolated.mcap"),
        dir.path().join("good.mcap"),
    )
    .unwrap();
    std::fs::write(dir.path().join("broken.mcap"), b"not an mcap file at all").unwrap();
    let out = dir.path().join("out");
    let run = bin()
        .arg("report")
        .arg(dir.path())
        .arg("--no-model")
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("not opened") && stderr.contains("broken.mcap"),
        "{stderr}"
    );
    let good = TrialLog::open(&dir.path().join("good.mcap"), &ReadOptions::default()).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["logs"].as_array().unwrap().len(), 1);
    assert_eq!(
        json["attempts"].as_array().unwrap().len(),
        good.attempts.len()
    );
    let not_opened = json["not_opened"].as_array().unwrap();
    assert_eq!(not_opened.len(), 1);
    assert!(
        not_opened[0]["path"]
            .as_str()
            .unwrap()
            .ends_with("broken.mcap")
    );
    assert!(
        not_opened[0]["error"]
            .as_str()
            .unwrap()
            .contains("not an MCAP file"),
        "{}",
        not_opened[0]
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("1 of the 2 logs given could not be opened"),
        "{md}"
    );
    assert!(md.contains("not opened: ") && md.contains("broken.mcap"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("not opened: ") && html.contains("broken.mcap"));
    let csv = std::fs::read_to_string(out.join("attempts.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), good.attempts.len() + 1);
    let last = rows.last().unwrap();
    assert!(last[0].ends_with("broken.mcap"));
    assert!(last[render::CSV_HEADER.len() - 1].starts_with("not opened: "));
    // Only when no log opens is it an error.
    let run = bin()
        .arg("report")
        .arg(dir.path().join("broken.mcap"))
        .arg("--no-model")
        .arg("--out")
        .arg(dir.path().join("out2"))
        .output()
        .unwrap();
    assert!(!run.status.success());
}
