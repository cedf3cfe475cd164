//! Replay with locally convex segmentation (`replay --segmentation convex`, docs/perception.md)
//! on the sample pile: every attempt is still replayed, the targets are smaller in all than voxel
//! connectivity's (in a pile objects touch, and voxel clusters hold several), and the two replays
//! are cached apart.

use std::path::PathBuf;

use graspcaps::{
    grasp::{Segmentation, Settings},
    log::{ReadOptions, TrialLog},
    model::Model,
    replay,
};

#[test]
fn convex_segmentation_takes_smaller_targets_in_a_pile() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pile.mcap");
    std::fs::copy(root.join("trials/pile.mcap"), &path).unwrap();
    let log = TrialLog::open(&path, &ReadOptions::default()).unwrap();
    let model = Model::load(&root.join("models/graspcaps.onnx")).unwrap();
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
