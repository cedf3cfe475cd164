//! What the benchmarks share: whether this run measures (`cargo bench`) or only checks that each
//! bench still runs (`cargo test --benches`, criterion's test mode, which the test command runs),
//! and how much of a bench's own measurement to do either way.

/// `cargo bench` measures; `cargo test --benches` (and `cargo bench -- --test`) runs every bench
/// once, as criterion's test mode does, so a bench that rots fails the test command.
pub fn measuring() -> bool {
    let args: Vec<String> = std::env::args().collect();
    args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--test")
}

/// `full` when measuring, else `quick`: the size of a bench's own first pass or its inputs.
#[allow(dead_code)]
pub fn size<T>(full: T, quick: T) -> T {
    if measuring() { full } else { quick }
}

/// A simulated pile log of `attempts` attempts of the annealing planner (seed `seed`), as
/// `graspcaps simulate --scenario pile` writes it, opened from a temporary folder (kept alive by
/// the returned guard).
#[allow(dead_code)]
pub fn simulated_pile(attempts: u32, seed: u64) -> (tempfile::TempDir, graspcaps::log::TrialLog) {
    use graspcaps::{
        grasp::planner::AnnealingPlanner,
        log::{ReadOptions, TrialLog, rig::writer::WriterOptions},
        sim::{
            objects::builtin_catalog,
            scene::Scenario,
            trial::{self, TrialSpec},
        },
    };
    let spec = TrialSpec {
        grip_n: graspcaps::grasp::gripper::DEFAULT_FORCE_N,
        camera: graspcaps::sim::sensor::CameraChoice::Rig,
        scenario: Scenario::Pile,
        attempts,
        seed,
        objects: builtin_catalog(),
        chunk_size: WriterOptions::default().chunk_size,
        rounds: None,
        segmentation: Default::default(),
    };
    let (log, _) = trial::run(
        std::io::Cursor::new(Vec::new()),
        &spec,
        &mut AnnealingPlanner::default(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pile.mcap");
    std::fs::write(&path, log.into_inner()).unwrap();
    let log = TrialLog::open(&path, &ReadOptions::default()).unwrap();
    (dir, log)
}
