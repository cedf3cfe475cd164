//! Simulated trials round-trip through the project's own reader, and are reproducible.

use std::io::Cursor;

use graspcaps::{
    grasp::planner::AnnealingPlanner,
    log::{Outcome, ReadOptions, SegmentedBy, TrialLog, rig::writer::WriterOptions},
    sim::{
        camera::Camera,
        objects::builtin_catalog,
        scene::Scenario,
        trial::{self, TrialSpec},
    },
};

fn simulate(scenario: Scenario, attempts: u32, seed: u64) -> (Vec<u8>, Vec<trial::AttemptResult>) {
    simulate_rounds(scenario, attempts, None, seed)
}

fn simulate_rounds(
    scenario: Scenario,
    attempts: u32,
    rounds: Option<u32>,
    seed: u64,
) -> (Vec<u8>, Vec<trial::AttemptResult>) {
    simulate_with(
        &spec(scenario, attempts, rounds, seed),
        &mut AnnealingPlanner::default(),
    )
}

/// The tests' trial: the built-in objects through the fixed rig.
fn spec(scenario: Scenario, attempts: u32, rounds: Option<u32>, seed: u64) -> TrialSpec {
    TrialSpec {
        grip_n: graspcaps::grasp::gripper::DEFAULT_FORCE_N,
        camera: graspcaps::sim::sensor::CameraChoice::Rig,
        scenario,
        attempts,
        seed,
        objects: builtin_catalog(),
        chunk_size: WriterOptions::default().chunk_size,
        rounds,
        segmentation: Default::default(),
    }
}

fn simulate_with(
    spec: &TrialSpec,
    planner: &mut dyn graspcaps::grasp::planner::Planner,
) -> (Vec<u8>, Vec<trial::AttemptResult>) {
    let (w, results) = trial::run(Cursor::new(Vec::new()), spec, planner).unwrap();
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

/// A planner that finds nothing and draws no random numbers.
struct Nothing;

impl graspcaps::grasp::planner::Planner for Nothing {
    fn name(&self) -> String {
        "nothing".into()
    }
    fn plan(
        &mut self,
        _: &graspcaps::grasp::planner::Observation,
        _: &mut rand_chacha::ChaCha8Rng,
    ) -> Option<graspcaps::grasp::gripper::Grasp> {
        None
    }
}

/// Alone on the table, every planner meets the same objects in the same depth frames, whatever
/// it drew from the random stream: two planners' attempts pair one to one.
#[test]
fn isolated_attempts_pair_across_planners() {
    let (annealing, planned) = simulate(Scenario::Isolated, 4, 5);
    let (bytes, nothing) = simulate_with(&spec(Scenario::Isolated, 4, None, 5), &mut Nothing);
    assert!(
        planned.iter().any(|a| a.quality.is_some()),
        "the annealing planner plans"
    );
    assert!(nothing.iter().all(|a| a.quality.is_none()));
    let ids =
        |r: &[trial::AttemptResult]| r.iter().map(|a| a.object_id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&planned), ids(&nothing));
    let (a, _fa) = read(&annealing);
    let (b, _fb) = read(&bytes);
    assert_same_frames(&a, &b);
}

/// The bits of attempt `k`'s depth frame in `log`.
fn frame_bits(log: &TrialLog, k: usize) -> Vec<u32> {
    let d = log.depth_image(&log.attempts[k]).unwrap();
    d.depth_m.iter().map(|v| v.to_bits()).collect()
}

/// Attempt by attempt, the two logs' depth frames are the same bits.
fn assert_same_frames(a: &TrialLog, b: &TrialLog) {
    assert_eq!(a.attempts.len(), b.attempts.len());
    for k in 0..a.attempts.len() {
        assert_eq!(
            frame_bits(a, k),
            frame_bits(b, k),
            "attempt {}: the same frame",
            a.attempts[k].attempt
        );
    }
}

/// A planner that finds nothing after drawing from the random stream.
struct Draws;

impl graspcaps::grasp::planner::Planner for Draws {
    fn name(&self) -> String {
        "draws".into()
    }
    fn plan(
        &mut self,
        _: &graspcaps::grasp::planner::Observation,
        rng: &mut rand_chacha::ChaCha8Rng,
    ) -> Option<graspcaps::grasp::gripper::Grasp> {
        for _ in 0..100 {
            let _: u64 = rand::Rng::random(rng);
        }
        None
    }
}

/// In piles, every planner's first attempt of a round sees the same frame, whatever it drew in
/// the rounds before: the one attempt of a round two planners make on the same scene.
#[test]
fn each_pile_rounds_first_attempt_pairs_across_planners() {
    let spec = spec(Scenario::Pile, 3, Some(3), 2);
    let (a, ra) = simulate_with(&spec, &mut Nothing);
    let (b, rb) = simulate_with(&spec, &mut Draws);
    // Neither finds a grasp, so each round is one attempt: attempt k is round k's first.
    for r in [&ra, &rb] {
        let rounds: Vec<u32> = r.iter().map(|x| x.round).collect();
        assert_eq!(rounds, [1, 2, 3]);
    }
    let (a, _fa) = read(&a);
    let (b, _fb) = read(&b);
    assert_same_frames(&a, &b);
    // Rounds differ from each other (the frames are not all alike by accident).
    assert_ne!(frame_bits(&a, 0), frame_bits(&a, 1));
}

#[test]
fn piles_hold_five_objects_and_lose_the_picked_ones() {
    let (bytes, results) = simulate(Scenario::Pile, 4, 2);
    let (log, _file) = read(&bytes);
    assert_eq!(log.attempts[0].objects.len(), 5);
    for (w, r) in log.attempts.windows(2).zip(&results) {
        let (before, after) = (&w[0], &w[1]);
        let expected = match before.outcome {
            _ if r.round_end.is_some() => 5,
            Some(Outcome::Success) => before.objects.len() - 1,
            _ => before.objects.len(),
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

#[test]
fn pile_rounds_end_as_clutter_removal_trials_do() {
    let (bytes, results) = simulate_rounds(Scenario::Pile, 60, Some(2), 2);
    let rounds = trial::rounds(&results);
    assert_eq!(rounds.len(), 2, "stops after two rounds");
    let mut at = 0;
    for r in &rounds {
        let of = &results[at..at + r.attempts as usize];
        at += r.attempts as usize;
        assert!(of.iter().all(|a| a.round == r.round));
        let ended = r.ended.expect("a finished round says why");
        assert!(of[..of.len() - 1].iter().all(|a| a.round_end.is_none()));
        let ok = |a: &trial::AttemptResult| a.outcome == Outcome::Success;
        assert_eq!(r.cleared, of.iter().filter(|a| ok(a)).count() as u32);
        assert_eq!(r.first_held, ok(&of[0]));
        match ended {
            "cleared" => assert_eq!(r.cleared, 5),
            "no grasp found" => assert!(of.last().unwrap().quality.is_none()),
            "two failures in a row" => {
                assert!(of.len() >= 2 && !ok(&of[of.len() - 1]) && !ok(&of[of.len() - 2]))
            }
            other => panic!("unknown end {other}"),
        }
        // No two failures in a row before the end.
        assert!(
            of[..of.len() - 1]
                .windows(2)
                .all(|w| ok(&w[0]) || ok(&w[1]))
        );
    }
    assert_eq!(at, results.len());
    let (success, cleared) = trial::clutter_summary(&rounds);
    let total_cleared: u32 = rounds.iter().map(|r| r.cleared).sum();
    assert_eq!(
        (success.successes, success.attempts),
        (total_cleared, at as u32)
    );
    assert_eq!((cleared.successes, cleared.attempts), (total_cleared, 10));
    // Each round starts from its own pile: the same first pile whatever came before.
    let (_, one) = simulate_rounds(Scenario::Pile, 60, Some(1), 2);
    assert_eq!(one[0].object_id, results[0].object_id);
    // The log's attempts start each round with five objects.
    let (log, _file) = read(&bytes);
    let second = rounds[0].attempts as usize;
    assert_eq!(log.attempts[second].objects.len(), 5);
}

#[test]
fn simulated_logs_carry_an_instance_image_per_depth_frame() {
    use graspcaps::log::{rig::writer::INSTANCES_TOPIC, ros};
    let (bytes, results) = simulate(Scenario::Pile, 2, 5);
    let (log, _file) = read(&bytes);
    let mut frames = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != INSTANCES_TOPIC {
            continue;
        }
        let img: ros::Image = ros::cdr::decode(&m.data).unwrap();
        assert_eq!(
            (img.width, img.height, img.encoding.as_str()),
            (640, 480, "16UC1")
        );
        let a = &log.attempts[frames];
        let depth = log.depth_image(a).unwrap();
        assert_eq!(depth.stamp_ns, img.header.stamp.as_ns() as u64);
        let ids: Vec<u16> = img
            .data
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        // Ids name the attempt's objects (1-based), and the camera sees most of the pile.
        let n = a.objects.len() as u16;
        assert!(ids.iter().all(|i| *i <= n), "ids up to {n}");
        let seen: std::collections::HashSet<u16> = ids.iter().copied().filter(|i| *i > 0).collect();
        assert!(seen.len() >= 3, "{} objects seen", seen.len());
        frames += 1;
    }
    assert_eq!(frames, results.len());
}

/// A closed box mesh (OBJ, millimetres) and a catalogue naming it, in `dir`.
fn box_catalog(dir: &std::path::Path, entries: &str) -> std::path::PathBuf {
    let (x, y, z) = (60.0f32, 40.0, 90.0);
    let mut obj = String::new();
    for i in 0..8 {
        let sx = if i & 1 == 0 { -x / 2.0 } else { x / 2.0 };
        let sy = if i & 2 == 0 { -y / 2.0 } else { y / 2.0 };
        let sz = if i & 4 == 0 { 0.0 } else { z };
        obj.push_str(&format!("v {sx} {sy} {sz}\n"));
    }
    // Two triangles per face, wound outwards.
    for [a, b, c, d] in [
        [1, 3, 4, 2],
        [5, 6, 8, 7],
        [1, 2, 6, 5],
        [3, 7, 8, 4],
        [1, 5, 7, 3],
        [2, 4, 8, 6],
    ] {
        obj.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
    }
    std::fs::write(dir.join("tea.obj"), obj).unwrap();
    let cat = dir.join("catalog.toml");
    std::fs::write(&cat, entries).unwrap();
    cat
}

#[test]
fn simulate_only_catalog_draws_only_the_users_objects() {
    use crate::common::{bin, json};
    let dir = tempfile::tempdir().unwrap();
    let cat = box_catalog(
        dir.path(),
        "[[object]]\nid = \"tea-box\"\nclass = \"box\"\nmesh = \"tea.obj\"\nscale = 0.001\n",
    );
    let run = |only: bool| {
        let mut cmd = bin();
        cmd.args([
            "simulate",
            "--scenario",
            "pile",
            "--attempts",
            "3",
            "--json",
            "--out",
        ])
        .arg(dir.path().join("t.mcap"))
        .arg("--catalog")
        .arg(&cat);
        if only {
            cmd.arg("--only-catalog");
        }
        json(&mut cmd)
    };
    let ids = |v: &serde_json::Value| -> Vec<String> {
        v["attempts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a["object_id"].as_str().unwrap().to_string())
            .collect()
    };
    let only = ids(&run(true));
    assert!(!only.is_empty());
    assert!(only.iter().all(|id| id == "tea-box"), "{only:?}");
    // Without the flag the catalogue is added to the built-in objects.
    let mixed = ids(&run(false));
    assert!(mixed.iter().any(|id| id != "tea-box"), "{mixed:?}");

    // An empty catalogue has nothing to draw; the flag needs a catalogue.
    let empty = dir.path().join("empty.toml");
    std::fs::write(&empty, "").unwrap();
    let only = |catalog: Option<&std::path::Path>| {
        let mut cmd = bin();
        cmd.args([
            "simulate",
            "--scenario",
            "isolated",
            "--only-catalog",
            "--out",
        ])
        .arg(dir.path().join("e.mcap"));
        if let Some(c) = catalog {
            cmd.arg("--catalog").arg(c);
        }
        cmd.output().unwrap()
    };
    let out = only(Some(&empty));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("empty.toml") && err.contains("no objects"),
        "{err}"
    );
    let out = only(None);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--catalog"));
}

#[test]
fn simulate_records_the_chosen_sensor_and_refuses_a_camera_no_rig_has() {
    use crate::common::{bin, json};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("d435.mcap");
    let run = json(
        bin()
            .args([
                "simulate",
                "--scenario",
                "isolated",
                "--attempts",
                "2",
                "--camera",
                "d435-640",
                "--objects",
                "held-out",
                "--json",
                "--out",
            ])
            .arg(&log),
    );
    let ids: Vec<&str> = run["attempts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["object_id"].as_str().unwrap())
        .collect();
    assert!(
        ids.iter().all(|id| graspcaps::sim::families::HELD_OUT
            .iter()
            .any(|f| id.starts_with(f))),
        "{ids:?}"
    );
    // The log records the sensor's own pinhole and a camera pose from the rig distribution.
    let opened = graspcaps::log::TrialLog::open(&log, &Default::default()).unwrap();
    let a = &opened.attempts[0];
    let k = a.intrinsics.as_ref().unwrap();
    assert_eq!((k.width, k.height, k.fx), (640, 480, 384.2));
    let pose = a.camera_pose.unwrap();
    let height = pose.translation.vector.z;
    assert!((0.1..=1.11).contains(&height), "{height}");
    // Every attempt of a trial sees through the same camera.
    assert!(
        opened
            .attempts
            .iter()
            .all(|b| b.camera_pose == a.camera_pose)
    );

    let bad = dir.path().join("rig.toml");
    std::fs::write(
        &bad,
        "[sensor]\nlike = \"d415-640\"\n[pose]\neye = [0.0, 0.0, 0.6]\nlook_at = [0.5, 0.0, 1.0]\n",
    )
    .unwrap();
    let out = bin()
        .args(["simulate", "--scenario", "isolated", "--camera"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("x.mcap"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("rig.toml") && err.contains("looks away from the table"),
        "{err}"
    );
}

/// The stand-in lab's catalogue (models/training/lab, the fine-tuning measurement's objects)
/// loads: eight closed meshes, one per class, each a graspable size.
#[test]
fn the_lab_catalogue_loads_one_object_per_class() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/training/lab/lab.toml");
    let objects = graspcaps::sim::objects::load_catalog(&path).unwrap();
    assert_eq!(objects.len(), 8);
    let classes: std::collections::BTreeSet<String> =
        objects.iter().map(|o| o.class.to_string()).collect();
    assert_eq!(classes.len(), 8, "{classes:?}");
    for o in &objects {
        assert_eq!(o.mesh.open_edges(), 0, "{}", o.id);
        let (lo, hi) = o.mesh.bounds();
        assert!((hi - lo).max_element() < 0.45, "{}: {:?}", o.id, hi - lo);
    }
}

#[test]
fn the_annealing_planner_pinches_a_flared_bowl_wall_square_to_it() {
    use graspcaps::{
        dataset,
        grasp::{
            candidates,
            gripper::Grasp,
            planner::{AnnealingPlanner, PITCHES},
        },
        sim::execution,
    };
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    // A built-in bowl whose flared wall no level pinch holds (docs/simulation.md, "Pinching a
    // wall square to it"), seen alone.
    let objects = builtin_catalog();
    let bowl = objects.iter().find(|o| o.id == "bowl_09").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let v = dataset::first_view(bowl, &dataset::Spec::default().camera, &mut rng).unwrap();
    let observed = dataset::observed(&v);
    let plan = |pitches: Vec<f32>| {
        let planner = AnnealingPlanner {
            candidates: candidates::Spec {
                pitches,
                ..candidates::Spec::default()
            },
            ..AnnealingPlanner::default()
        };
        let p = planner
            .plan_on(&v.points, &observed, &mut ChaCha8Rng::seed_from_u64(2))
            .expect("a grasp");
        let grasp = Grasp {
            point: p.point,
            position: p.judged.pose.translation,
            rotation: p.rotation,
            width: p.judged.width,
            quality: 0.0,
        };
        let e = execution::execute(&observed.gripper, &v.scene, v.target, &grasp);
        (e.outcome, grasp.closing().z)
    };
    let (pitched, rise) = plan(PITCHES.to_vec());
    assert_eq!(pitched, Outcome::Success, "closing axis rising {rise}");
    assert!(rise.abs() > 0.2, "pinched square to the wall: {rise}");
    let (level, rise) = plan(vec![0.0]);
    assert_eq!(level, Outcome::Failure, "closing axis rising {rise}");
}
