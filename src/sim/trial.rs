//! Running simulated trials and recording them to the trial-log contract, and the execution
//! test: the one meaning of grasp success in the simulator, the dataset's labels, `evaluate` and
//! the model card.
//!
//! Per attempt: render the scene, plan a grasp from what the camera saw ([`Observation`]: points
//! only; the annealing planner, or the network when a model is given: [`ModelPlanner`]), execute
//! it on the true scene ([`execute`]), and record depth, camera info, the instance-id image
//! ([`crate::log::writer::INSTANCES_TOPIC`]), joint states with the gripper width, TF and the
//! events.
//!
//! The target: alone on the table, the object. In a pile the planner is not told: the frame goes
//! through the replay's perception ([`super::perceive`], the spec's segmentation), the planner
//! plans on each of the [`CANDIDATES`] largest segments with the whole observed scene for
//! collisions, and the grasp of highest quality (the judge's score) is executed; the grasped
//! object is the one under the grasp's surface point (the execution test lifts that object).
//!
//! Piles are cleared in rounds, as VGN's clutter-removal trials: [`PILE_SIZE`] objects dropped,
//! picked objects removed, and the round ends when the pile is cleared, the planner finds no
//! grasp, or two attempts in a row failed; the next round drops a new pile, from a stream of its
//! own (`seed` and round), so every planner starts each round from the same pile.
//!
//! The execution test (`docs/simulation.md`): (1) the approach from 10 cm back along the
//! approach axis to the grasp pose is free of collision with the table and every object; (2)
//! each finger closes from the planned opening until it touches the target (the object is pushed
//! to the centre); a finger that reaches the centre plane touched nothing; (3) both pads touch,
//! and for each pad the object's surface within 3 mm of it has a normal inside a friction cone of
//! mu = 0.5 about the closing axis: then the object is held through the lift and the attempt
//! succeeds.

use std::{
    io::{Seek, Write},
    sync::Arc,
};

use parry3d::{
    math::{Pose, Rotation, Vector},
    query::{Ray, RayCast},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{
    camera::{self, Camera},
    gripper::{Grasp, Gripper},
    objects::ObjectModel,
    scene::{self, Scenario, Scene},
};
use crate::grasp::observed::Observed;
use crate::log::{
    events::{Event, ExecutedGrasp, ObjectTruth, Outcome},
    ros,
    topics::TopicMap,
    writer::{TrialWriter, WriterOptions},
};

/// Friction coefficient of the finger pads for the antipodal test.
pub const FRICTION: f32 = 0.5;
/// Rays of the friction test per finger pad: across its width, along its length.
pub const PAD_RAYS: (usize, usize) = (5, 21);
/// Objects per pile.
pub const PILE_SIZE: usize = 5;
/// Segments of a pile frame a planner plans on (the largest).
pub const CANDIDATES: usize = 3;
/// Failed attempts in a row that end a pile round.
pub const ROUND_FAILURES: u32 = 2;

/// What a planner is shown of an attempt: what the camera saw, points and depth (world frame).
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The target's points.
    pub target: &'a [Vector],
    /// Every point seen on an object (the target's included), for collisions.
    pub scene: &'a [Vector],
    /// The depth image they came from, if the planner may use it.
    pub view: Option<&'a crate::grasp::observed::DepthView>,
}

/// Chooses a grasp for a target from what the camera saw; only [`execute`] sees the true scene.
/// The annealing planner implements it; the model-driven planner does too.
pub trait Planner {
    fn name(&self) -> String;
    fn plan(&mut self, seen: &Observation, rng: &mut ChaCha8Rng) -> Option<Grasp>;
}

/// The known table plane of the simulator (z = 0).
pub fn table_plane() -> crate::perception::cloud::Plane {
    crate::perception::cloud::Plane {
        normal: [0.0, 0.0, 1.0],
        d: 0.0,
    }
}

/// The observed scene of an observation: its points on a 4 mm voxel grid, and the table.
pub fn observed(seen: &Observation) -> Observed {
    let arr = |v: &[Vector]| -> Vec<[f32; 3]> { v.iter().map(|p| [p.x, p.y, p.z]).collect() };
    let o = crate::grasp::observed_scene(&arr(seen.target), &arr(seen.scene), Some(&table_plane()));
    match seen.view {
        Some(v) => o.with_view(v.clone()),
        None => o,
    }
}

/// The annealing planner (works before any model exists): [`crate::grasp::planner`] on the
/// observation.
#[derive(Debug, Clone, Default)]
pub struct AnnealingPlanner {
    pub planner: crate::grasp::planner::Planner,
}

impl Planner for AnnealingPlanner {
    fn name(&self) -> String {
        "annealing".into()
    }
    fn plan(&mut self, seen: &Observation, rng: &mut ChaCha8Rng) -> Option<Grasp> {
        if seen.target.is_empty() {
            return None;
        }
        let p = self.planner.plan(seen.target, &observed(seen), rng)?;
        Some(Grasp {
            point: p.point,
            position: p.judged.pose.translation,
            rotation: p.rotation,
            width: p.judged.width,
            quality: p.judged.score.clamp(0.0, 1.0),
        })
    }
}

/// The network as planner: perception's target cloud through [`crate::grasp::infer_on`] (vote,
/// smoothing, placement and judgement on the observed scene, with its depth view, as the
/// annealing planner judges).
pub struct ModelPlanner<'a> {
    pub model: &'a crate::model::Model,
    pub settings: crate::grasp::Settings,
}

impl Planner for ModelPlanner<'_> {
    fn name(&self) -> String {
        format!(
            "{} model ({})",
            self.model.meta.arch,
            self.model.path().display()
        )
    }
    fn plan(&mut self, seen: &Observation, rng: &mut ChaCha8Rng) -> Option<Grasp> {
        let arr = |v: &[Vector]| -> Vec<[f32; 3]> { v.iter().map(|p| [p.x, p.y, p.z]).collect() };
        let inf = crate::grasp::infer_on(
            self.model,
            &arr(seen.target),
            &observed(seen),
            &nalgebra::Isometry3::identity(),
            "base_link",
            &self.settings,
            rng,
        )
        .ok()?;
        let g = inf.grasp?;
        let q = g.orientation_xyzw;
        let v = |a: [f64; 3]| Vector::new(a[0] as f32, a[1] as f32, a[2] as f32);
        Some(Grasp {
            point: inf
                .grasp_point
                .map_or(v(g.position), |p| Vector::new(p[0], p[1], p[2])),
            position: v(g.position),
            rotation: Rotation::from_xyzw(q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32)
                .normalize(),
            width: g.width as f32,
            // Compared across a pile's segments as the annealing planner's are: the judge's.
            quality: g.judged_score as f32,
        })
    }
}

/// What happened when a grasp was executed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Execution {
    pub outcome: Outcome,
    /// Opening when the fingers stopped (metres).
    pub contact_width: f32,
    pub reason: &'static str,
}

/// Whether the straight approach from 10 cm back along the approach axis to the grasp pose is
/// free of collision with the table and every object.
pub fn approach_clear(g: &Gripper, scene: &Scene, grasp: &Grasp) -> bool {
    let pose = grasp.pose();
    let approach = grasp.approach();
    (0..=10).all(|k| {
        let back = Pose::from_parts(
            pose.translation - approach * (0.1 * k as f32 / 10.0),
            pose.rotation,
        );
        !g.collides(scene, &back, grasp.width, &[])
    })
}

/// Executes a grasp on `target` in `scene` (see the module doc for the test).
pub fn execute(g: &Gripper, scene: &Scene, target: usize, grasp: &Grasp) -> Execution {
    let pose = grasp.pose();
    let fail = |contact_width: f32, reason| Execution {
        outcome: Outcome::Failure,
        contact_width,
        reason,
    };
    if !approach_clear(g, scene, grasp) {
        return fail(grasp.width, "approach collides");
    }
    // Each finger closes until it touches the target (the object is pushed to the centre, or the
    // gripper complies), in 1 mm steps.
    let mut offsets = [0.0f32; 2];
    for (i, side) in [-1.0f32, 1.0].into_iter().enumerate() {
        let mut a = grasp.width / 2.0;
        let touches = |a: f32| {
            let (local, cuboid) = g.finger(side, a);
            Gripper::box_touches(scene, target, &(pose * local), &cuboid)
        };
        while a > 0.0 && !touches(a) {
            a -= 0.001;
        }
        if a <= 0.0 {
            offsets[i] = 0.0;
        } else {
            offsets[i] = (a + 0.001).min(grasp.width / 2.0);
        }
    }
    let contact = offsets[0] + offsets[1];
    if offsets.iter().all(|a| *a <= 0.0) {
        return fail(0.0, "closed on nothing");
    }
    if offsets.iter().any(|a| *a <= 0.0) {
        return fail(contact, "one finger does not touch the object");
    }
    // Friction test: rays along the closing axis from a dense grid over each finger pad (every
    // 2.5 mm along it, 5 across) find the object's surface within 3 mm of the stopped pad; one
    // such contact per pad must have its normal inside the friction cone.
    let o = &scene.objects[target];
    let closing = grasp.closing();
    let x_axis = grasp.rotation * Vector::X;
    let approach = grasp.approach();
    let cos_cone = 1.0 / (1.0 + FRICTION * FRICTION).sqrt();
    let (across, along) = PAD_RAYS;
    for (i, side) in [-1.0f32, 1.0].into_iter().enumerate() {
        let mut inside_cone = false;
        'pad: for u in 0..across {
            for v in 0..along {
                let fu = u as f32 / (across - 1) as f32 - 0.5;
                let fv = v as f32 / (along - 1) as f32 - 0.5;
                let pad = pose.translation
                    + closing * (side * (offsets[i] + 0.002))
                    + x_axis * (fu * 0.9 * g.finger_width)
                    + approach * (fv * 0.96 * g.finger_depth);
                let ray = Ray::new(pad, closing * -side);
                if let Some(hit) = o
                    .solid
                    .shape
                    .cast_ray_and_get_normal(&o.pose, &ray, 0.005, true)
                    && hit.normal.dot(closing).abs() >= cos_cone
                {
                    inside_cone = true;
                    break 'pad;
                }
            }
        }
        if !inside_cone {
            return fail(contact, "contact outside the friction cone");
        }
    }
    Execution {
        outcome: Outcome::Success,
        contact_width: contact,
        reason: "held",
    }
}

/// Trial settings.
pub struct TrialSpec {
    pub scenario: Scenario,
    pub attempts: u32,
    pub seed: u64,
    pub objects: Vec<Arc<ObjectModel>>,
    /// Bytes per MCAP chunk of the log (rosbag2 writes 1 MiB chunks; the default is 4 MiB).
    pub chunk_size: u64,
    /// Piles: stop after this many rounds (`attempts` still caps the attempts).
    pub rounds: Option<u32>,
    /// Piles: how perception cuts the frame into the segments the planner chooses from.
    pub segmentation: crate::grasp::Segmentation,
}

impl TrialSpec {
    /// [`TrialSpec::segmentation`] resolved for the scenario the attempts record, as replay
    /// resolves it ([`crate::grasp::Segmentation::for_scenario`]).
    pub fn cut_with(&self) -> crate::grasp::Segmentation {
        self.segmentation.for_scenario(Some(self.scenario.name()))
    }
}

/// One recorded attempt, for the summary the command prints.
#[derive(Debug, Clone)]
pub struct AttemptResult {
    pub attempt: u32,
    /// The grasped object's class as it lay ([`crate::sim::scene::Placed::class`]: a fallen
    /// vertical cylinder is a horizontal one).
    pub class: String,
    pub object_id: String,
    pub outcome: Outcome,
    pub reason: &'static str,
    pub quality: Option<f32>,
    /// Piles: the clutter-removal round (1-based; 0 alone on the table).
    pub round: u32,
    /// Piles: set on a round's last attempt: why it ended (`cleared`, `no grasp found`,
    /// `two failures in a row`).
    pub round_end: Option<&'static str>,
}

/// One pile round, from its attempts ([`rounds`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Round {
    pub round: u32,
    pub attempts: u32,
    /// Objects removed (successful grasps).
    pub cleared: u32,
    pub objects: u32,
    /// Why it ended; `None` when the attempt limit cut it short.
    pub ended: Option<&'static str>,
}

/// The pile rounds of a trial's results, in order.
pub fn rounds(results: &[AttemptResult]) -> Vec<Round> {
    let mut out: Vec<Round> = Vec::new();
    for r in results.iter().filter(|r| r.round > 0) {
        if out.last().is_none_or(|l| l.round != r.round) {
            out.push(Round {
                round: r.round,
                attempts: 0,
                cleared: 0,
                objects: PILE_SIZE as u32,
                ended: None,
            });
        }
        let l = out.last_mut().expect("pushed");
        l.attempts += 1;
        l.cleared += (r.outcome == Outcome::Success) as u32;
        l.ended = r.round_end;
    }
    out
}

/// Clutter-removal figures over finished rounds ([`rounds`] with an end): grasp success rate
/// (successes over attempts) and percent cleared (objects removed over objects dropped), each
/// with a 95% Wilson interval (percent cleared's counts objects, which a round ties together, so
/// its interval is optimistic). Rounds the attempt limit cut short are left out.
pub fn clutter_summary(
    rounds: &[Round],
) -> (crate::review::stats::Rate, crate::review::stats::Rate) {
    let done: Vec<&Round> = rounds.iter().filter(|r| r.ended.is_some()).collect();
    let sum = |f: &dyn Fn(&Round) -> u32| done.iter().map(|r| f(r)).sum::<u32>();
    (
        crate::review::stats::Rate::of(sum(&|r| r.cleared), sum(&|r| r.attempts)),
        crate::review::stats::Rate::of(sum(&|r| r.cleared), sum(&|r| r.objects)),
    )
}

const MS: u64 = 1_000_000;
/// Log start time (2026-01-01T00:00:00Z), so simulated logs have plausible stamps.
pub const T0: u64 = 1_767_225_600_000_000_000;
/// Length of one attempt in the log.
pub const ATTEMPT_NS: u64 = 3_000 * MS;
const JOINT: f64 = 0.0;

fn tf(parent: &str, child: &str, t: u64, pose: &Pose) -> ros::TransformStamped {
    let (p, q) = (pose.translation, pose.rotation);
    ros::TransformStamped {
        header: ros::Header {
            stamp: ros::Time::from_ns(t),
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: ros::Transform {
            translation: ros::Vector3 {
                x: p.x as f64,
                y: p.y as f64,
                z: p.z as f64,
            },
            rotation: ros::Quaternion {
                x: q.x as f64,
                y: q.y as f64,
                z: q.z as f64,
                w: q.w as f64,
            },
        },
    }
}

fn camera_info(cam: &Camera, frame: &str) -> ros::CameraInfo {
    let k = cam.k;
    let (fx, fy, cx, cy) = (k.fx as f64, k.fy as f64, k.cx as f64, k.cy as f64);
    ros::CameraInfo {
        header: ros::Header {
            stamp: ros::Time::default(),
            frame_id: frame.into(),
        },
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..Default::default()
    }
}

/// The stream pile round `round` drops its pile from.
fn round_rng(seed: u64, round: u32) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x70_11e0 ^ ((round as u64) << 40))
}

/// The pile planner's choice (module doc): the grasp of highest quality over the largest
/// segments, and the object under its surface point. `None` when perception finds no segment
/// or no segment gets a grasp.
fn plan_in_pile(
    frame: &camera::Frame,
    cam: &Camera,
    spec: &TrialSpec,
    planner: &mut dyn Planner,
    view: &crate::grasp::observed::DepthView,
    rng: &mut ChaCha8Rng,
) -> Option<(Grasp, usize)> {
    let seen = super::perceive::perceive(frame, cam, rng.random())?;
    let segments = seen.segments(spec.cut_with());
    let v = |i: &usize| seen.point(*i);
    let scene_points: Vec<Vector> = seen.above.iter().map(v).collect();
    let mut best: Option<(Grasp, &Vec<usize>)> = None;
    for seg in segments.iter().take(CANDIDATES) {
        let target: Vec<Vector> = seg.iter().map(v).collect();
        let planned = planner.plan(
            &Observation {
                target: &target,
                scene: &scene_points,
                view: Some(view),
            },
            rng,
        );
        if let Some(g) = planned
            && best.as_ref().is_none_or(|(b, _)| g.quality > b.quality)
        {
            best = Some((g, seg));
        }
    }
    let (g, seg) = best?;
    // The object under the grasp's surface point (a merged segment holds several).
    let nearest = seg.iter().filter(|i| seen.truth[**i] >= 0).min_by(|a, b| {
        (v(a) - g.point)
            .length()
            .total_cmp(&(v(b) - g.point).length())
    })?;
    Some((g, seen.truth[*nearest] as usize))
}

fn new_scene(spec: &TrialSpec, rng: &mut ChaCha8Rng) -> Result<Scene, String> {
    let pick =
        |rng: &mut ChaCha8Rng| Arc::clone(&spec.objects[rng.random_range(0..spec.objects.len())]);
    match spec.scenario {
        Scenario::Isolated => scene::isolated(pick(rng), rng),
        Scenario::Pile => scene::pile((0..PILE_SIZE).map(|_| pick(rng)).collect(), rng),
    }
}

/// Runs a trial and records it. Returns what happened per attempt.
pub fn run<W: Write + Seek>(
    w: W,
    spec: &TrialSpec,
    planner: &mut dyn Planner,
) -> Result<(W, Vec<AttemptResult>), String> {
    let topics = TopicMap::default();
    let mcap_err = |e: mcap::McapError| format!("writing the log: {e}");
    let options = WriterOptions {
        chunk_size: spec.chunk_size,
        ..Default::default()
    };
    let mut out = TrialWriter::new(w, &topics, options, false).map_err(mcap_err)?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let cam = Camera::rig();
    let gripper = Gripper::default();
    let (base, tool) = (topics.frames.base.clone(), topics.frames.tool.clone());
    let optical = "camera_depth_optical_frame";
    out.tf(
        T0,
        &ros::TfMessage {
            transforms: vec![tf(&base, optical, T0, &cam.pose)],
        },
        true,
    )
    .map_err(mcap_err)?;
    let info = camera_info(&cam, optical);
    let home = Pose::from_parts(
        Vector::new(0.3, 0.0, 0.45),
        Rotation::from_rotation_x(std::f32::consts::PI),
    );
    let pile = spec.scenario == Scenario::Pile;
    let mut round = u32::from(pile);
    let mut scene = if pile {
        new_scene(spec, &mut round_rng(spec.seed, round))?
    } else {
        new_scene(spec, &mut rng)?
    };
    let mut results: Vec<AttemptResult> = Vec::new();
    let mut failures_in_a_row = 0;
    for n in 1..=spec.attempts {
        if pile && results.last().is_some_and(|r| r.round_end.is_some()) {
            if spec.rounds.is_some_and(|k| round >= k) {
                break;
            }
            round += 1;
            scene = new_scene(spec, &mut round_rng(spec.seed, round))?;
            failures_in_a_row = 0;
        }
        let t0 = T0 + (n as u64 - 1) * ATTEMPT_NS;
        let objects: Vec<ObjectTruth> = scene
            .objects
            .iter()
            .map(|o| ObjectTruth {
                id: o.model().id.clone(),
                class: o.class().to_string(),
                extra: Default::default(),
            })
            .collect();
        let start = Event::AttemptStart {
            attempt: n,
            scenario: Some(spec.scenario.name().into()),
            objects,
            extra: Default::default(),
        };
        out.event(t0, &start).map_err(mcap_err)?;
        out.camera_info(t0 + MS, &info).map_err(mcap_err)?;
        let frame = camera::render(&scene, &cam, Some(rng.random()));
        let mm = frame.to_mm();
        let data: Vec<u8> = mm.iter().flat_map(|v| v.to_le_bytes()).collect();
        let t_depth = t0 + 200 * MS;
        let img = ros::Image {
            header: ros::Header {
                stamp: ros::Time::from_ns(t_depth),
                frame_id: optical.into(),
            },
            height: frame.height,
            width: frame.width,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: frame.width * 2,
            data: &data,
        };
        out.depth(t_depth, &img).map_err(mcap_err)?;
        // The instance-id image (`INSTANCES_TOPIC`): little-endian 16UC1, as the depth.
        let ids: Vec<u8> = frame
            .instance_ids()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        out.instances(
            t_depth,
            &ros::Image {
                encoding: "16UC1".into(),
                data: &ids,
                ..img.clone()
            },
        )
        .map_err(mcap_err)?;
        let view = camera::depth_view(&frame, &cam);
        // The object with the most visible points: the target alone on the table, and the
        // record's object in a pile where no grasp was found.
        let most_seen = || {
            (0..scene.objects.len())
                .max_by_key(|k| {
                    frame
                        .hits
                        .iter()
                        .zip(&frame.depth_m)
                        .filter(|(h, d)| h.is_some_and(|h| h.object == *k as i32) && d.is_finite())
                        .count()
                })
                .unwrap_or(0)
        };
        let (planned, target) = if pile {
            match plan_in_pile(&frame, &cam, spec, planner, &view, &mut rng) {
                Some((g, object)) => (Some(g), object),
                None => (None, most_seen()),
            }
        } else {
            let target = most_seen();
            let (points, _) = camera::object_points(&frame, &cam, target);
            let (seen, _) = camera::points_where(&frame, &cam, |object| object >= 0);
            let planned = planner.plan(
                &Observation {
                    target: &points,
                    scene: &seen,
                    view: Some(&view),
                },
                &mut rng,
            );
            (planned, target)
        };
        let execution = planned.map(|g| execute(&gripper, &scene, target, &g));
        let (outcome, reason) = execution.map_or((Outcome::Failure, "no grasp found"), |e| {
            (e.outcome, e.reason)
        });
        // Timeline: 0.6 s to the pre-grasp, 1.0 s at the grasp, close until 1.3 s, lift until 2.0 s, release.
        let t_grasp = t0 + 1_000 * MS;
        let grasp_pose = planned.map(|g| g.pose());
        let open = planned.map_or(gripper.max_opening, |g| g.width) as f64;
        let closed = execution.map_or(0.0, |e| {
            if e.outcome == Outcome::Success {
                e.contact_width as f64
            } else {
                0.0
            }
        });
        for k in 0..=150u64 {
            let t = t0 + 300 * MS + k * 16 * MS;
            let s = (t - t0) as f64 / 1e9;
            let width = if s < 1.0 {
                gripper.max_opening as f64 + (open - gripper.max_opening as f64) * (s / 1.0)
            } else if s < 1.3 {
                open + (closed - open) * ((s - 1.0) / 0.3)
            } else if s < 2.3 {
                closed
            } else {
                gripper.max_opening as f64
            };
            let js = ros::JointState {
                header: ros::Header {
                    stamp: ros::Time::from_ns(t),
                    frame_id: String::new(),
                },
                name: vec![topics.gripper.joint.clone()],
                position: vec![width + JOINT],
                velocity: vec![],
                effort: vec![],
            };
            out.joint_state(t, &js).map_err(mcap_err)?;
            let tool_pose = match grasp_pose {
                Some(gp) => {
                    let pre = Pose::from_parts(
                        gp.translation - gp.rotation * Vector::Z * 0.1,
                        gp.rotation,
                    );
                    let lift = Pose::from_parts(gp.translation + Vector::Z * 0.15, gp.rotation);
                    if s < 0.6 {
                        home.lerp(&pre, (s / 0.6) as f32)
                    } else if s < 1.0 {
                        pre.lerp(&gp, ((s - 0.6) / 0.4) as f32)
                    } else if s < 1.3 {
                        gp
                    } else if s < 2.0 {
                        gp.lerp(&lift, ((s - 1.3) / 0.7) as f32)
                    } else {
                        lift.lerp(&home, ((s - 2.0) / 0.8).min(1.0) as f32)
                    }
                }
                None => home,
            };
            out.tf(
                t,
                &ros::TfMessage {
                    transforms: vec![tf(&base, &tool, t, &tool_pose)],
                },
                false,
            )
            .map_err(mcap_err)?;
        }
        if let Some(g) = planned {
            let q = g.xyzw();
            let grasp = ExecutedGrasp {
                frame: base.clone(),
                position: [
                    g.position.x as f64,
                    g.position.y as f64,
                    g.position.z as f64,
                ],
                orientation_xyzw: [q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64],
                width: g.width as f64,
            };
            out.event(t_grasp, &Event::Grasp { attempt: n, grasp })
                .map_err(mcap_err)?;
        }
        let target_model = Arc::clone(scene.objects[target].model());
        let target_class = scene.objects[target].class().to_string();
        let end = Event::AttemptEnd {
            attempt: n,
            outcome: Some(outcome),
            object_id: Some(target_model.id.clone()),
            extra: Default::default(),
        };
        out.event(t0 + ATTEMPT_NS - MS, &end).map_err(mcap_err)?;
        failures_in_a_row = if outcome == Outcome::Success {
            0
        } else {
            failures_in_a_row + 1
        };
        let mut round_end = None;
        match spec.scenario {
            Scenario::Pile => {
                if outcome == Outcome::Success {
                    scene.objects.remove(target);
                }
                round_end = if scene.objects.is_empty() {
                    Some("cleared")
                } else if planned.is_none() {
                    Some("no grasp found")
                } else if failures_in_a_row >= ROUND_FAILURES {
                    Some("two failures in a row")
                } else {
                    None
                };
            }
            Scenario::Isolated => scene = new_scene(spec, &mut rng)?,
        }
        results.push(AttemptResult {
            attempt: n,
            class: target_class,
            object_id: target_model.id.clone(),
            outcome,
            reason,
            quality: planned.map(|g| g.quality),
            round: if pile { round } else { 0 },
            round_end,
        });
    }
    let w = out.finish().map_err(mcap_err)?;
    Ok((w, results))
}
