//! `graspcaps export-training`: a lab's labelled attempts as a fine-tuning set.

use crate::common::{bin, json, root};
use graspcaps::{
    labels::journal::{Label, Opened, Verdict, Writer},
    log::{Outcome, ReadOptions, TrialLog},
};

/// The bundled sample trials, copied (export reads their journals; the copies get their own).
fn sample_trials() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for t in ["isolated.mcap", "pile.mcap"] {
        std::fs::copy(root().join("trials").join(t), dir.path().join(t)).unwrap();
    }
    dir
}

fn export(dir: &std::path::Path, out: &std::path::Path) -> serde_json::Value {
    json(
        bin()
            .args(["export-training", "--json", "--out"])
            .arg(out)
            .arg(dir),
    )
}

/// The tensors and metadata of an exported file.
fn read(path: &std::path::Path) -> (Vec<u8>, std::collections::HashMap<String, String>) {
    let bytes = std::fs::read(path).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().clone().unwrap();
    (bytes, meta)
}

fn i64s(bytes: &[u8], name: &str) -> Vec<i64> {
    let t = safetensors::SafeTensors::deserialize(bytes).unwrap();
    t.tensor(name)
        .unwrap()
        .data()
        .chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn export_training_takes_each_attempt_as_replay_cuts_it_and_the_operators_label_first() {
    let dir = sample_trials();
    let out = dir.path().join("ft.safetensors");
    let s = export(dir.path(), &out);
    // Every attempt of the sample trials has a recorded outcome, class and executed grasp.
    let log = TrialLog::open(&dir.path().join("isolated.mcap"), &ReadOptions::default()).unwrap();
    let pile = TrialLog::open(&dir.path().join("pile.mcap"), &ReadOptions::default()).unwrap();
    let attempts = log.attempts.len() + pile.attempts.len();
    assert_eq!(s["views"], attempts, "{s}");
    assert_eq!(s["recorded"], attempts);
    assert_eq!(s["operator"], 0);
    // Whole logs held out: one of the two.
    assert_eq!(s["held_out_logs"].as_array().unwrap().len(), 1);
    let (bytes, meta) = read(&out);
    assert_eq!(meta["format"], graspcaps::training::FORMAT);
    let split: Vec<u8> = safetensors::SafeTensors::deserialize(&bytes)
        .unwrap()
        .tensor("split")
        .unwrap()
        .data()
        .to_vec();
    let object = i64s(&bytes, "object");
    for (o, t) in object.iter().zip(&split) {
        // Every view of a log on the same side of the split.
        let same: Vec<u8> = object
            .iter()
            .zip(&split)
            .filter(|(p, _)| *p == o)
            .map(|(_, s)| *s)
            .collect();
        assert!(same.iter().all(|x| x == t));
    }
    let recorded_ok = log
        .attempts
        .iter()
        .chain(&pile.attempts)
        .filter(|a| a.outcome == Some(Outcome::Success))
        .count();
    let outcome = i64s(&bytes, "outcome");
    assert_eq!(outcome.iter().filter(|o| **o == 1).count(), recorded_ok);

    // The operator says attempt 1 of the isolated log failed, skips attempt 2: the label wins,
    // and the skip is left out with its reason.
    let first = log.attempts[0].attempt;
    let second = log.attempts[1].attempt;
    let mut warnings = Vec::new();
    let Opened::Writable(mut w) =
        Writer::open(log.path(), &log.fingerprint, &mut warnings).unwrap()
    else {
        panic!("journal locked")
    };
    let flipped = if log.attempts[0].outcome == Some(Outcome::Success) {
        Verdict::Failure
    } else {
        Verdict::Success
    };
    w.append(
        first,
        &Label {
            verdict: Some(flipped),
            true_class: Some("sphere".into()),
            note: None,
        },
    )
    .unwrap();
    w.append(
        second,
        &Label {
            verdict: Some(Verdict::Skip),
            ..Default::default()
        },
    )
    .unwrap();
    drop(w);
    let s = export(dir.path(), &out);
    assert_eq!(s["views"], attempts - 1, "{s}");
    assert_eq!(s["operator"], 1);
    let skipped = s["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0]["attempt"], second);
    assert!(
        skipped[0]["reason"]
            .as_str()
            .unwrap()
            .contains("no outcome")
    );
    let (bytes, _) = read(&out);
    let labelled_by: Vec<u8> = safetensors::SafeTensors::deserialize(&bytes)
        .unwrap()
        .tensor("labelled_by")
        .unwrap()
        .data()
        .to_vec();
    let attempt = i64s(&bytes, "attempt");
    let object = i64s(&bytes, "object");
    let label = i64s(&bytes, "label");
    let outcome = i64s(&bytes, "outcome");
    let names: Vec<String> = serde_json::from_str(&read(&out).1["objects"]).unwrap();
    let iso = names
        .iter()
        .position(|n| n.ends_with("isolated.mcap"))
        .unwrap() as i64;
    let k = (0..attempt.len())
        .find(|k| attempt[*k] == first as i64 && object[*k] == iso)
        .unwrap();
    assert_eq!(labelled_by[k], 1);
    assert_eq!(
        label[k],
        graspcaps::classes::class_index("sphere").unwrap() as i64
    );
    assert_eq!(outcome[k], (flipped == Verdict::Success) as i64);
}

#[test]
fn export_training_with_nothing_to_export_is_an_error_naming_the_file() {
    // A log whose attempts all lack an outcome: every attempt skipped, the run fails.
    let dir = sample_trials();
    let log = TrialLog::open(&dir.path().join("isolated.mcap"), &ReadOptions::default()).unwrap();
    let mut warnings = Vec::new();
    let Opened::Writable(mut w) =
        Writer::open(log.path(), &log.fingerprint, &mut warnings).unwrap()
    else {
        panic!("journal locked")
    };
    for a in &log.attempts {
        w.append(
            a.attempt,
            &Label {
                verdict: Some(Verdict::Skip),
                ..Default::default()
            },
        )
        .unwrap();
    }
    drop(w);
    let out = dir.path().join("none.safetensors");
    let o = bin()
        .args(["export-training", "--out"])
        .arg(&out)
        .arg(dir.path().join("isolated.mcap"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("none.safetensors") && err.contains("no attempt"),
        "{err}"
    );
    assert!(!out.exists());
}
