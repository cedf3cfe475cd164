//! The Rerun export (cargo feature `rerun`): every entity of every attempt is written, to memory,
//! to an .rrd file through the command, and a bad viewer address is a clear error.

use crate::common::root;

use graspcaps::{
    grasp::ChosenGrasp,
    log::{ReadOptions, TrialLog},
    replay::{AttemptReplay, Replay},
    rerun_export::{self, ENTITIES},
};

/// A replay that grasps at each executed grasp, with a small fitness-coloured cloud.
fn replay_of(log: &TrialLog) -> Replay {
    Replay {
        model: "fake".into(),
        model_sha256: "0".into(),
        log_fingerprint: log.fingerprint.clone(),
        settings_key: "k".into(),
        attempts: log
            .attempts
            .iter()
            .map(|a| AttemptReplay {
                attempt: a.attempt,
                predicted_class: Some("box".into()),
                votes: vec![("box".into(), 8)],
                grasp: a.executed_grasp.as_ref().map(|e| ChosenGrasp {
                    position: e.position,
                    orientation_xyzw: e.orientation_xyzw,
                    position_camera: [0.0; 3],
                    width: e.width,
                    quality: 0.7,
                    frame: e.frame.clone(),
                    fallback_rank: 0,
                    predicted_hold: true,
                    judged_score: 0.5,
                }),
                problem: None,
                ms: 1.0,
                points: vec![[0.5, 0.0, 0.05], [0.5, 0.01, 0.05]],
                fitness: vec![0.1, 0.9],
                ..Default::default()
            })
            .collect(),
    }
}

#[test]
fn every_attempt_writes_every_entity() {
    let log = TrialLog::open(&root().join("trials/pile.mcap"), &ReadOptions::default()).unwrap();
    let (rec, storage) = rerun::RecordingStreamBuilder::new("test").memory().unwrap();
    let done = rerun_export::export(&rec, &log, &replay_of(&log)).unwrap();
    rec.flush_blocking().unwrap();
    assert_eq!(done.attempts, log.attempts.len());
    assert!(done.problems.is_empty(), "{:?}", done.problems);
    for e in ENTITIES {
        assert!(
            done.entities.contains(e),
            "{e} not written: {:?}",
            done.entities
        );
    }
    // Per attempt at least: text, camera pose, pinhole, depth, scene, object, two grasps, tool.
    assert!(done.calls >= 9 * log.attempts.len(), "{} calls", done.calls);
    assert!(!storage.take().is_empty());
}

#[test]
fn the_command_writes_an_rrd_file_and_refuses_a_bad_address() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("isolated.mcap");
    std::fs::copy(root().join("trials/isolated.mcap"), &log).unwrap();
    let rrd = dir.path().join("replay.rrd");
    let run = crate::common::bin()
        .arg("replay")
        .arg(&log)
        .arg("--rerun")
        .arg(&rrd)
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("rerun: 10 attempts"), "{stderr}");
    let bytes = std::fs::read(&rrd).unwrap();
    assert_eq!(&bytes[..4], b"RRF2", "not an .rrd stream");
    assert!(
        bytes.len() > 100_000,
        "{} bytes: the depth images are missing",
        bytes.len()
    );

    let run = crate::common::bin()
        .arg("replay")
        .arg(&log)
        .args(["--rerun-connect", "not-an-address"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("not-an-address") && stderr.contains("rerun+http://"),
        "{stderr}"
    );
}
