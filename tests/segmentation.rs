//! Replay with locally convex segmentation (`replay --segmentation convex`, docs/perception.md)
//! on the sample pile: every attempt is still replayed, the targets are smaller in all than voxel
//! connectivity's (in a pile objects touch, and voxel clusters hold several), and the two replays
//! are cached apart.

use std::path::PathBuf;

use graspcaps::{
    grasp::{CANDIDATE_SEGMENTS, Settings},
    log::{ReadOptions, TrialLog},
    model::Model,
    perception::Segmentation,
    replay,
};

/// A copy of a sample log (`trials/NAME.mcap`) in a temporary folder (replay caches are written
/// beside it), opened, and the shipped model.
fn sample(name: &str) -> (tempfile::TempDir, TrialLog, Model) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{name}.mcap"));
    std::fs::copy(root.join(format!("trials/{name}.mcap")), &path).unwrap();
    let log = TrialLog::open(&path, &ReadOptions::default()).unwrap();
    let model = Model::load(&root.join("models/graspcaps.onnx")).unwrap();
    (dir, log, model)
}

/// The default, `auto`, cuts a pile attempt as `surface` does and an isolated one as `voxel`
/// does (the scenario from each attempt's `attempt_start`), and is cached apart from both.
#[test]
fn auto_segmentation_follows_each_attempts_scenario() {
    let with = |segmentation| Settings {
        permutations: 2,
        segmentation,
        ..Settings::default()
    };
    assert_eq!(Settings::default().segmentation, Segmentation::Auto);
    for (name, same_as, other) in [
        ("pile", Segmentation::Surface, Segmentation::Voxel),
        ("isolated", Segmentation::Voxel, Segmentation::Surface),
    ] {
        let (_dir, log, model) = sample(name);
        let mut differs = 0;
        for a in &log.attempts {
            assert_eq!(a.scenario.as_deref(), Some(name), "attempt {}", a.attempt);
            let auto = replay::attempt(&log, a, &model, &with(Segmentation::Auto), 1);
            let same = replay::attempt(&log, a, &model, &with(same_as), 1);
            let o = replay::attempt(&log, a, &model, &with(other), 1);
            assert_eq!(
                (&auto.points, &auto.predicted_class, auto.segments),
                (&same.points, &same.predicted_class, same.segments),
                "{name} attempt {}",
                a.attempt
            );
            differs += (auto.points != o.points) as usize;
        }
        // The two segmentations cut the same frame apart differently somewhere in each log.
        assert!(differs > 0, "{name}: auto is {other:?} as well");
        let auto = with(Segmentation::Auto);
        replay::replay(&log, &model, &auto, 1, true, &mut |_, _| {});
        assert!(replay::cached(&log, &model, &auto, 1).is_some());
        assert!(replay::cached(&log, &model, &with(same_as), 1).is_none());
    }
}

#[test]
fn convex_segmentation_takes_smaller_targets_in_a_pile() {
    let (_dir, log, model) = sample("pile");
    let with = |segmentation| Settings {
        permutations: 2,
        segmentation,
        ..Settings::default()
    };
    let (voxel, convex) = (with(Segmentation::Voxel), with(Segmentation::Convex));
    let mut sizes = (Vec::new(), Vec::new());
    for a in &log.attempts {
        let v = replay::attempt(&log, a, &model, &voxel, 1);
        let c = replay::attempt(&log, a, &model, &convex, 1);
        assert!(
            c.predicted_class.is_some(),
            "attempt {}: {:?}",
            a.attempt,
            c.problem
        );
        sizes.0.push(v.points.len());
        sizes.1.push(c.points.len());
    }
    let (v, c) = sizes;
    assert!(
        c.iter().sum::<usize>() < v.iter().sum::<usize>(),
        "{v:?} {c:?}"
    );

    replay::replay(&log, &model, &convex, 1, true, &mut |_, _| {});
    assert!(replay::cached(&log, &model, &convex, 1).is_some());
    assert!(
        replay::cached(&log, &model, &voxel, 1).is_none(),
        "a convex replay is not taken for a voxel one"
    );
}

/// Without an executed grasp (a log that does not say what the robot went for), replay tries
/// the largest segments and keeps the one whose grasp is predicted to hold with the highest
/// judged score: never worse than the largest segment alone (the old choice), and better in
/// some.
#[test]
fn without_an_executed_grasp_the_best_scoring_segment_is_taken() {
    let (_dir, log, model) = sample("pile");
    // As replay cuts a pile by default (`auto` on a pile attempt).
    let settings = Settings {
        permutations: 2,
        segmentation: Segmentation::Convex,
        ..Settings::default()
    };
    let rank = |g: &Option<graspcaps::grasp::ChosenGrasp>| {
        g.as_ref().map(|g| (g.predicted_hold, g.judged_score))
    };
    let mut several = 0;
    let mut improved = 0;
    for a in log.attempts.iter() {
        let mut blind = a.clone();
        blind.executed_grasp = None;
        let r = replay::attempt(&log, &blind, &model, &settings, 1);
        let depth = log.depth_image(a).unwrap();
        let t = replay::target(
            &depth,
            a.intrinsics.as_ref().unwrap(),
            &a.camera_pose.unwrap(),
            None,
            &replay::cell(&log, a),
            &settings,
            1,
        )
        .unwrap();
        assert!(!t.candidates.is_empty() && t.candidates.len() <= CANDIDATE_SEGMENTS);
        several += (t.candidates.len() > 1) as usize;
        let mut rng =
            <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1 ^ a.attempt as u64);
        // Judged as replay judges: on the scene, with the depth frame's hidden space.
        let view = graspcaps::perception::DepthView::of_frame(
            depth,
            a.intrinsics.as_ref().unwrap(),
            &a.camera_pose.unwrap(),
        );
        let observed = graspcaps::grasp::observed_scene(&t.candidates[0], &t.scene, Some(&t.plane))
            .with_view(view);
        let largest = graspcaps::grasp::infer_on(
            &model,
            &t.candidates[0],
            observed,
            &a.camera_pose.unwrap(),
            &log.topics.frames.base,
            &settings,
            &mut rng,
        )
        .unwrap();
        match (rank(&r.grasp), rank(&largest.grasp)) {
            (Some(x), Some(y)) => {
                assert!((x.0 && !y.0) || (x.0 == y.0 && x.1 >= y.1), "{x:?} {y:?}");
                improved += (x != y) as usize;
            }
            (Some(_), None) => improved += 1,
            (None, Some(_)) => panic!("attempt {}: the largest segment had a grasp", a.attempt),
            _ => {}
        }
    }
    assert!(several > 0, "a pile gives several candidates");
    // On the sample pile another segment beats the largest in some attempts (3 of 10 when
    // this was written).
    assert!(improved > 0, "never better than the largest segment alone");
}
