//! What the operator's labels and the recorded outcomes come to: an attempt's true class and
//! counted outcome ([`true_class`], [`outcome`]), and the per-class, per-scenario and overall
//! grasp success and the confusion matrix of predicted against true class ([`summarise`]). Pure
//! functions over [`Row`]s; the review UI and the reports both use them.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::{
    log::{Attempt, Outcome},
    stats::Rate,
};

use super::journal::Label;

/// Where an attempt's outcome comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The operator's label.
    Operator,
    /// The outcome recorded in the log.
    Recorded,
}

/// An attempt's true class: the operator's, else the grasped object's recorded class, else the
/// only recorded class.
pub fn true_class(label: &Label, a: &Attempt) -> Option<String> {
    if let Some(c) = &label.true_class {
        return Some(c.clone());
    }
    if let Some(id) = &a.object_id
        && let Some(o) = a.objects.iter().find(|o| &o.id == id)
    {
        return Some(o.class.clone());
    }
    (a.classes.len() == 1).then(|| a.classes[0].clone())
}

/// The outcome counted for an attempt: the operator's verdict (a skip counts as none), else the
/// recorded outcome.
pub fn outcome(label: &Label, a: &Attempt) -> Option<(Outcome, Source)> {
    match label.verdict {
        Some(v) => v.outcome().map(|o| (o, Source::Operator)),
        None => a.outcome.map(|o| (o, Source::Recorded)),
    }
}

/// One attempt as statistics see it.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub true_class: Option<String>,
    pub predicted_class: Option<String>,
    pub scenario: Option<String>,
    /// `None`: no outcome (unlabelled and not recorded, or skipped).
    pub outcome: Option<(Outcome, Source)>,
}

/// Success rates by a grouping key.
fn rates_by(rows: &[Row], key: impl Fn(&Row) -> Option<String>) -> BTreeMap<String, Rate> {
    let mut counts: BTreeMap<String, (u32, u32)> = BTreeMap::new();
    for r in rows {
        if let (Some(k), Some((o, _))) = (key(r), r.outcome) {
            let c = counts.entry(k).or_default();
            c.1 += 1;
            c.0 += (o == Outcome::Success) as u32;
        }
    }
    counts
        .into_iter()
        .map(|(k, (s, n))| (k, Rate::of(s, n)))
        .collect()
}

/// The confusion matrix: `counts[t][p]` attempts of true class `classes[t]` predicted as `classes[p]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Confusion {
    pub classes: Vec<String>,
    pub counts: Vec<Vec<u32>>,
    pub correct: u32,
    pub total: u32,
    pub accuracy: Rate,
}

/// Every figure the review and the reports show.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub per_class: BTreeMap<String, Rate>,
    pub per_scenario: BTreeMap<String, Rate>,
    /// Per scenario, then per class.
    pub per_scenario_class: BTreeMap<String, BTreeMap<String, Rate>>,
    pub overall: Rate,
    pub confusion: Confusion,
    /// Classification accuracy per true class.
    pub class_accuracy: BTreeMap<String, Rate>,
    pub outcomes_by_source: BTreeMap<String, u32>,
    pub without_outcome: u32,
}

/// Computes the summary. `classes` orders the confusion matrix; classes seen in the rows but not
/// listed are appended.
pub fn summarise(rows: &[Row], classes: &[String]) -> Summary {
    let per_class = rates_by(rows, |r| {
        Some(r.true_class.clone().unwrap_or_else(|| "unknown".into()))
    });
    let per_scenario = rates_by(rows, |r| {
        Some(r.scenario.clone().unwrap_or_else(|| "unknown".into()))
    });
    let mut per_scenario_class = BTreeMap::new();
    for s in per_scenario.keys() {
        let subset: Vec<Row> = rows
            .iter()
            .filter(|r| r.scenario.as_deref().unwrap_or("unknown") == s)
            .cloned()
            .collect();
        per_scenario_class.insert(
            s.clone(),
            rates_by(&subset, |r| {
                Some(r.true_class.clone().unwrap_or_else(|| "unknown".into()))
            }),
        );
    }
    let (mut ok, mut n) = (0, 0);
    let mut by_source: BTreeMap<String, u32> = BTreeMap::new();
    for r in rows {
        if let Some((o, src)) = r.outcome {
            n += 1;
            ok += (o == Outcome::Success) as u32;
            *by_source
                .entry(format!("{src:?}").to_lowercase())
                .or_default() += 1;
        }
    }
    let mut names: Vec<String> = classes.to_vec();
    for r in rows {
        for c in [&r.true_class, &r.predicted_class].into_iter().flatten() {
            if !names.contains(c) {
                names.push(c.clone());
            }
        }
    }
    let mut counts = vec![vec![0u32; names.len()]; names.len()];
    let (mut correct, mut total) = (0, 0);
    let mut per_true: BTreeMap<String, (u32, u32)> = BTreeMap::new();
    for r in rows {
        if let (Some(t), Some(p)) = (&r.true_class, &r.predicted_class) {
            let ti = names.iter().position(|c| c == t).expect("listed");
            let pi = names.iter().position(|c| c == p).expect("listed");
            counts[ti][pi] += 1;
            total += 1;
            correct += (ti == pi) as u32;
            let e = per_true.entry(t.clone()).or_default();
            e.1 += 1;
            e.0 += (ti == pi) as u32;
        }
    }
    Summary {
        per_class,
        per_scenario,
        per_scenario_class,
        overall: Rate::of(ok, n),
        confusion: Confusion {
            classes: names,
            counts,
            correct,
            total,
            accuracy: Rate::of(correct, total),
        },
        class_accuracy: per_true
            .into_iter()
            .map(|(k, (c, t))| (k, Rate::of(c, t)))
            .collect(),
        outcomes_by_source: by_source,
        without_outcome: rows.iter().filter(|r| r.outcome.is_none()).count() as u32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: &str, p: &str, s: &str, o: Option<Outcome>) -> Row {
        Row {
            true_class: Some(t.into()),
            predicted_class: Some(p.into()),
            scenario: Some(s.into()),
            outcome: o.map(|o| (o, Source::Operator)),
        }
    }

    #[test]
    fn summary_counts_add_up() {
        use Outcome::*;
        let rows = vec![
            row("mug", "mug", "isolated", Some(Success)),
            row("mug", "bowl", "isolated", Some(Failure)),
            row("bowl", "bowl", "pile", Some(Success)),
            row("box", "box", "pile", None),
            Row {
                true_class: Some("box".into()),
                predicted_class: None,
                scenario: Some("pile".into()),
                outcome: Some((Success, Source::Recorded)),
            },
        ];
        let classes: Vec<String> = ["box", "mug", "bowl"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let s = summarise(&rows, &classes);
        assert_eq!(s.overall.attempts, 4);
        assert_eq!(s.overall.successes, 3);
        assert_eq!(s.per_class["mug"].attempts, 2);
        assert_eq!(s.per_class["mug"].rate, Some(0.5));
        assert_eq!(s.per_scenario["pile"].successes, 2);
        assert_eq!(s.per_scenario_class["pile"]["bowl"].successes, 1);
        let sum: u32 = s.confusion.counts.iter().flatten().sum();
        assert_eq!(sum, s.confusion.total);
        assert_eq!(s.confusion.total, 4);
        assert_eq!(s.confusion.correct, 3);
        assert_eq!(s.confusion.counts[1][2], 1, "one mug seen as a bowl");
        // Row sums are the true-class totals.
        assert_eq!(s.confusion.counts[1].iter().sum::<u32>(), 2);
        assert_eq!(s.outcomes_by_source["operator"], 3);
        assert_eq!(s.outcomes_by_source["recorded"], 1);
        assert_eq!(s.without_outcome, 1);
        assert_eq!(s.class_accuracy["mug"].rate, Some(0.5));
    }
}
