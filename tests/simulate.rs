//! Simulated trials round-trip through the project's own reader, and are reproducible.

use std::io::Cursor;

use graspcaps::{
    log::writer::WriterOptions,
    log::{Outcome, ReadOptions, SegmentedBy, TrialLog},
    sim::{
        camera::Camera,
        objects::builtin_catalog,
        scene::Scenario,
        trial::{self, AnnealingPlanner, TrialSpec},
    },
};

fn simulate(scenario: Scenario, attempts: u32, seed: u64) -> (Vec<u8>, Vec<trial::AttemptResult>) {
    let spec = TrialSpec {
        scenario,
        attempts,
        seed,
        objects: builtin_catalog(),
        chunk_size: WriterOptions::default().chunk_size,
    };
    let (w, results) = trial::run(
        Cursor::new(Vec::new()),
        &spec,
        &mut AnnealingPlanner::default(),
    )
    .unwrap();
    (w.into_inner(), results)
}

/// The log and the temporary file it maps (kept alive alongside).
fn read(bytes: &[u8]) -> (TrialLog, tempfile::NamedTempFile) {
    let mut f = tempfile::Builder::new().suffix(".mcap").tempfile().unwrap();
    std::io::Write::write_all(&mut f, bytes).unwrap();
    let log = TrialLog::open(
        f.path(),
        &ReadOptions {
            validate_all: true,
            ..Default::default()
        },
    )
    .unwrap();
    (log, f)
}

#[test]
fn isolated_trial_round_trips_through_the_reader() {
    let (bytes, results) = simulate(Scenario::Isolated, 3, 11);
    let (log, _file) = read(&bytes);
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
    assert_eq!(log.segmented_by, Some(SegmentedBy::Events));
    assert_eq!(log.attempts.len(), 3);
    let cam = Camera::rig();
    for (a, r) in log.attempts.iter().zip(&results) {
        assert_eq!(a.scenario.as_deref(), Some("isolated"));
        assert_eq!(a.classes, vec![r.class.clone()]);
        assert_eq!(a.outcome, Some(r.outcome));
        assert_eq!(a.object_id.as_deref(), Some(r.object_id.as_str()));
        let k = a.intrinsics.as_ref().unwrap();
        assert_eq!((k.width, k.height), (640, 480));
        let pose = a.camera_pose.unwrap();
        assert!((pose.translation.z - cam.pose.translation.z as f64).abs() < 1e-6);
        let depth = log.depth_image(a).unwrap();
        assert!(depth.valid_fraction() > 0.8, "{}", depth.valid_fraction());
        // The gripper trace closes after the grasp and opens again at the end.
        let widths: Vec<f64> = a.gripper_trace.iter().map(|(_, w)| *w).collect();
        assert!(widths.iter().cloned().fold(1.0, f64::min) < widths[0] - 0.005);
        assert!((widths.last().unwrap() - 0.08).abs() < 1e-6);
        if r.quality.is_some() {
            assert!(a.executed_grasp.is_some() && a.tool_pose.is_some());
        }
    }
}

#[test]
fn same_seed_same_log_other_seed_other_log() {
    let (a, _) = simulate(Scenario::Pile, 2, 3);
    let (b, _) = simulate(Scenario::Pile, 2, 3);
    let (c, _) = simulate(Scenario::Pile, 2, 4);
    assert!(a == b, "same seed, same bytes");
    assert!(a != c);
}

#[test]
fn piles_hold_five_objects_and_lose_the_picked_ones() {
    let (bytes, results) = simulate(Scenario::Pile, 4, 2);
    let (log, _file) = read(&bytes);
    assert_eq!(log.attempts[0].objects.len(), 5);
    for w in log.attempts.windows(2) {
        let (before, after) = (&w[0], &w[1]);
        let expected = match before.outcome {
            Some(Outcome::Success) if before.objects.len() > 1 => before.objects.len() - 1,
            Some(Outcome::Success) => 5,
            _ => after.objects.len(),
        };
        assert_eq!(after.objects.len(), expected, "{:?}", before.outcome);
        if before.outcome == Some(Outcome::Success) && before.objects.len() > 1 {
            let picked = before.object_id.as_ref().unwrap();
            assert!(
                after.objects.iter().all(|o| &o.id != picked),
                "picked object removed"
            );
        }
    }
    assert_eq!(results.len(), 4);
}
