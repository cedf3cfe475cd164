//! Running simulated trials and recording them to the trial-log contract.
//!
//! Per attempt: render the scene, plan a grasp from what the camera saw (a
//! [`Planner`] shown an [`Observation`]: points only; the annealing planner, or the network when
//! a model is given), execute it on the true scene ([`execute`], the execution test), and record
//! depth, camera info, the instance-id image ([`crate::log::rig::writer::INSTANCES_TOPIC`]),
//! joint states with the gripper width, TF and the events.
//!
//! The target: alone on the table, the object. In a pile the planner is not told: the frame goes
//! through perception's front end ([`super::perceive`], the spec's segmentation), the planner
//! plans on each of the [`CANDIDATE_SEGMENTS`] largest segments with the whole observed scene for
//! collisions, and the grasp of highest quality (the judge's score) is executed; the grasped
//! object is the one under the grasp's surface point (the execution test lifts that object).
//!
//! Piles are cleared in rounds, as VGN's clutter-removal trials: [`PILE_SIZE`] objects dropped,
//! picked objects removed, and the round ends when the pile is cleared, the planner finds no
//! grasp, or two attempts in a row failed; the next round drops a new pile, from a stream of its
//! own (`seed` and round), so every planner starts each round from the same pile, and the round's
//! attempts draw their depth noise, perception's and the planner's randomness from another
//! (`seed` and round), so every planner's first attempt of a round sees the same frame: the one
//! attempt two planners make on the same scene (`evaluate --piles` pairs them). Alone on the
//! table, each attempt's scene and its depth noise come from a stream of their own (`seed` and
//! attempt), so every planner meets the same objects in the same frames and two planners'
//! attempts pair one to one (a paired test of their success).
//!
//! An attempt's time line ([`ATTEMPT_NS`]): the camera frame at 0.2 s; the tool moves from home
//! to the pre-grasp pose ([`APPROACH_BACK`] behind the grasp) by 0.6 s and to the grasp by 1.0 s;
//! the fingers close from 1.0 s to 1.3 s; the tool lifts 15 cm by 2.0 s and is home again by
//! 2.8 s; the fingers stay closed (on what they hold, else shut) until 2.3 s, then open.

use std::{
    io::{Seek, Write},
    sync::Arc,
};

use parry3d::math::{Pose, Rotation, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{
    SimError,
    camera::{self, Camera, Frame},
    execution::{Execution, execute},
    objects::ObjectModel,
    scene::{self, Scenario, Scene, WORKSPACE_X, WORKSPACE_Y},
    sensor::CameraChoice,
};
use crate::{
    geom,
    grasp::{
        CANDIDATE_SEGMENTS,
        gripper::{APPROACH_BACK, Grasp, Gripper},
        planner::{Observation, Planner},
    },
    log::{
        rig::{
            events::{Event, ExecutedGrasp, ObjectTruth, Outcome},
            topics::TopicMap,
            writer::{TrialWriter, WriterOptions},
        },
        ros,
    },
    perception::{DepthView, Segmentation},
    stats::Rate,
};

/// Objects per pile.
pub const PILE_SIZE: usize = 5;
/// Failed attempts in a row that end a pile round.
pub const ROUND_FAILURES: u32 = 2;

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
    pub segmentation: Segmentation,
    /// The gripper's grip (newtons): what the execution test and the planners' judge hold the
    /// object's weight with ([`Gripper::force_n`]).
    pub grip_n: f32,
    /// The trial's camera (`--camera`): one rig for the whole trial, drawn from the seed when
    /// not fixed ([`Camera::choose`] looking at the workspace's centre).
    pub camera: CameraChoice,
}

impl TrialSpec {
    /// [`TrialSpec::segmentation`] resolved for the scenario the attempts record, as replay
    /// resolves it ([`Segmentation::for_scenario`]).
    pub fn cut_with(&self) -> Segmentation {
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
    /// Whether its first attempt held: round k starts from the same pile for every planner, so
    /// this is the one attempt of a round that two planners make on the same objects.
    pub first_held: bool,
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
                first_held: r.outcome == Outcome::Success,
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
pub fn clutter_summary(rounds: &[Round]) -> (Rate, Rate) {
    let done: Vec<&Round> = rounds.iter().filter(|r| r.ended.is_some()).collect();
    let sum = |f: &dyn Fn(&Round) -> u32| done.iter().map(|r| f(r)).sum::<u32>();
    (
        Rate::of(sum(&|r| r.cleared), sum(&|r| r.attempts)),
        Rate::of(sum(&|r| r.cleared), sum(&|r| r.objects)),
    )
}

const MS: u64 = 1_000_000;
/// Log start time (2026-01-01T00:00:00Z), so simulated logs have plausible stamps.
pub const T0: u64 = 1_767_225_600_000_000_000;
/// Length of one attempt in the log.
pub const ATTEMPT_NS: u64 = 3_000 * MS;
/// The camera's optical frame, as realsense-ros and openni2 name it.
const OPTICAL_FRAME: &str = "camera_depth_optical_frame";

/// The stream pile round `round` drops its pile from.
fn round_rng(seed: u64, round: u32) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x70_11e0 ^ ((round as u64) << 40))
}

/// The stream pile round `round`'s attempts draw from (the depth noise, perception's and the
/// planner's draws), from its start: whatever a planner drew in earlier rounds, every planner's
/// first attempt of the round sees the same frame and perceives it alike.
fn round_attempts_rng(seed: u64, round: u32) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x006e_6f69_7365 ^ ((round as u64) << 40))
}

/// The stream isolated attempt `attempt` draws its scene (`part` 0) and its depth noise (`part`
/// 1) from: the seed's, whatever a planner drew before it.
fn attempt_rng(seed: u64, attempt: u32, part: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed ^ 0x150_1a7e ^ ((attempt as u64) << 32) ^ (part << 56))
}

/// The pile planner's choice (module doc): the grasp of highest quality over the largest
/// segments, and the object under its surface point. `None` when perception finds no segment
/// or no segment gets a grasp.
fn plan_in_pile(
    frame: &Frame,
    cam: &Camera,
    spec: &TrialSpec,
    planner: &mut dyn Planner,
    view: &DepthView,
    rng: &mut ChaCha8Rng,
) -> Option<(Grasp, usize)> {
    let seen = super::perceive::perceive(frame, cam, rng.random())?;
    let segments = seen.segments(spec.cut_with());
    let v = |i: &usize| seen.point(*i);
    let scene_points: Vec<Vector> = seen.above.iter().map(v).collect();
    let mut best: Option<(Grasp, &Vec<usize>)> = None;
    for seg in segments.iter().take(CANDIDATE_SEGMENTS) {
        let target: Vec<Vector> = seg.iter().map(v).collect();
        let planned = planner.plan(
            &Observation {
                target: &target,
                scene: &scene_points,
                view: Some(view),
                table: scene::table_plane(),
                grip_n: spec.grip_n,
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

/// The isolated planner's choice: the object with the most visible points (alone on the table,
/// the object), planned on its points with every object point seen for collisions.
fn plan_isolated(
    frame: &Frame,
    cam: &Camera,
    target: usize,
    planner: &mut dyn Planner,
    view: &DepthView,
    grip_n: f32,
    rng: &mut ChaCha8Rng,
) -> Option<Grasp> {
    let (points, _) = camera::object_points(frame, cam, target);
    let (seen, _) = camera::points_where(frame, cam, |object| object >= 0);
    planner.plan(
        &Observation {
            target: &points,
            scene: &seen,
            view: Some(view),
            table: scene::table_plane(),
            grip_n,
        },
        rng,
    )
}

/// The object with the most pixels with a reading in `frame` (0 when none is seen).
fn most_seen(scene: &Scene, frame: &Frame) -> usize {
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
}

fn new_scene(spec: &TrialSpec, rng: &mut ChaCha8Rng) -> Result<Scene, SimError> {
    let pick =
        |rng: &mut ChaCha8Rng| Arc::clone(&spec.objects[rng.random_range(0..spec.objects.len())]);
    match spec.scenario {
        Scenario::Isolated => scene::isolated(pick(rng), rng),
        Scenario::Pile => scene::pile((0..PILE_SIZE).map(|_| pick(rng)).collect(), rng),
    }
}

/// The log a trial is recorded to: the writer and the rig it records (topics, the camera, the
/// gripper, the tool's home pose).
struct Recorder<W: Write + Seek> {
    out: TrialWriter<W>,
    topics: TopicMap,
    info: ros::CameraInfo,
    gripper: Gripper,
    home: Pose,
}

impl<W: Write + Seek> Recorder<W> {
    /// Starts the log: the static transform of the camera.
    fn new(w: W, spec: &TrialSpec, cam: &Camera) -> Result<Self, SimError> {
        let topics = TopicMap::default();
        let options = WriterOptions {
            chunk_size: spec.chunk_size,
            ..Default::default()
        };
        let mut out = TrialWriter::new(w, &topics, options, false)?;
        out.tf(
            T0,
            &ros::TfMessage {
                transforms: vec![transform(&topics.frames.base, OPTICAL_FRAME, T0, &cam.pose)],
            },
            true,
        )?;
        Ok(Recorder {
            out,
            info: ros::CameraInfo::pinhole(cam.k(), OPTICAL_FRAME),
            topics,
            gripper: Gripper {
                force_n: spec.grip_n,
                ..Gripper::default()
            },
            home: Pose::from_parts(
                Vector::new(0.3, 0.0, 0.45),
                Rotation::from_rotation_x(std::f32::consts::PI),
            ),
        })
    }

    /// The attempt's start: its event (what is on the table) and the camera info.
    fn start(
        &mut self,
        t0: u64,
        attempt: u32,
        spec: &TrialSpec,
        scene: &Scene,
    ) -> Result<(), SimError> {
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
            attempt,
            scenario: Some(spec.scenario.name().into()),
            objects,
            extra: Default::default(),
        };
        self.out.event(t0, &start)?;
        self.out.camera_info(t0 + MS, &self.info)?;
        Ok(())
    }

    /// The depth frame (16UC1 millimetres) and the instance-id image of the same pixels.
    fn frame(&mut self, t: u64, frame: &Frame) -> Result<(), SimError> {
        let data: Vec<u8> = frame.to_mm().iter().flat_map(|v| v.to_le_bytes()).collect();
        let img = ros::Image {
            header: ros::Header {
                stamp: ros::Time::from_ns(t),
                frame_id: OPTICAL_FRAME.into(),
            },
            height: frame.height,
            width: frame.width,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: frame.width * 2,
            data: &data,
        };
        self.out.depth(t, &img)?;
        // The instance-id image (`INSTANCES_TOPIC`): little-endian 16UC1, as the depth.
        let ids: Vec<u8> = frame
            .instance_ids()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        self.out.instances(
            t,
            &ros::Image {
                encoding: "16UC1".into(),
                data: &ids,
                ..img.clone()
            },
        )?;
        Ok(())
    }

    /// The gripper's opening at `s` seconds into an attempt that opened to `open` and closed to
    /// `closed` (module doc).
    fn opening(&self, s: f64, open: f64, closed: f64) -> f64 {
        let max = self.gripper.max_opening as f64;
        if s < 1.0 {
            max + (open - max) * (s / 1.0)
        } else if s < 1.3 {
            open + (closed - open) * ((s - 1.0) / 0.3)
        } else if s < 2.3 {
            closed
        } else {
            max
        }
    }

    /// The tool's pose at `s` seconds into an attempt at `grasp` (home without one; module doc).
    fn tool(&self, s: f64, grasp: Option<Pose>) -> Pose {
        let Some(gp) = grasp else {
            return self.home;
        };
        let pre = Pose::from_parts(
            gp.translation - gp.rotation * Vector::Z * APPROACH_BACK,
            gp.rotation,
        );
        let lift = Pose::from_parts(gp.translation + Vector::Z * 0.15, gp.rotation);
        if s < 0.6 {
            self.home.lerp(&pre, (s / 0.6) as f32)
        } else if s < 1.0 {
            pre.lerp(&gp, ((s - 0.6) / 0.4) as f32)
        } else if s < 1.3 {
            gp
        } else if s < 2.0 {
            gp.lerp(&lift, ((s - 1.3) / 0.7) as f32)
        } else {
            lift.lerp(&self.home, ((s - 2.0) / 0.8).min(1.0) as f32)
        }
    }

    /// The robot's motion: joint states with the gripper's opening and the tool's transform,
    /// every 16 ms from 0.3 s, for `planned` executed as `execution` (or no grasp).
    fn motion(
        &mut self,
        t0: u64,
        planned: Option<&Grasp>,
        execution: Option<&Execution>,
    ) -> Result<(), SimError> {
        let grasp_pose = planned.map(|g| g.pose());
        let open = planned.map_or(self.gripper.max_opening, |g| g.width) as f64;
        let closed = execution.map_or(0.0, |e| {
            if e.outcome == Outcome::Success {
                e.contact_width as f64
            } else {
                0.0
            }
        });
        let (base, tool) = (&self.topics.frames.base, &self.topics.frames.tool);
        for k in 0..=150u64 {
            let t = t0 + 300 * MS + k * 16 * MS;
            let s = (t - t0) as f64 / 1e9;
            let js = ros::JointState {
                header: ros::Header {
                    stamp: ros::Time::from_ns(t),
                    frame_id: String::new(),
                },
                name: vec![self.topics.gripper.joint.clone()],
                position: vec![self.opening(s, open, closed)],
                velocity: vec![],
                effort: vec![],
            };
            self.out.joint_state(t, &js)?;
            let message = ros::TfMessage {
                transforms: vec![transform(base, tool, t, &self.tool(s, grasp_pose))],
            };
            self.out.tf(t, &message, false)?;
        }
        Ok(())
    }

    /// The attempt's end: the executed grasp's event (when there was one) and the outcome.
    fn end(
        &mut self,
        t0: u64,
        attempt: u32,
        planned: Option<&Grasp>,
        outcome: Outcome,
        object_id: &str,
    ) -> Result<(), SimError> {
        if let Some(g) = planned {
            let grasp = ExecutedGrasp {
                frame: self.topics.frames.base.clone(),
                position: geom::array_f64(g.position),
                orientation_xyzw: geom::xyzw_f64(g.rotation),
                width: g.width as f64,
            };
            self.out
                .event(t0 + 1_000 * MS, &Event::Grasp { attempt, grasp })?;
        }
        let end = Event::AttemptEnd {
            attempt,
            outcome: Some(outcome),
            object_id: Some(object_id.into()),
            extra: Default::default(),
        };
        self.out.event(t0 + ATTEMPT_NS - MS, &end)?;
        Ok(())
    }
}

/// `pose` as the transform of `child` in `parent` at `t`.
fn transform(parent: &str, child: &str, t: u64, pose: &Pose) -> ros::TransformStamped {
    ros::TransformStamped::new(
        parent,
        child,
        t,
        geom::array_f64(pose.translation),
        geom::xyzw_f64(pose.rotation),
    )
}

/// Runs a trial and records it. Returns what happened per attempt.
pub fn run<W: Write + Seek>(
    w: W,
    spec: &TrialSpec,
    planner: &mut dyn Planner,
) -> Result<(W, Vec<AttemptResult>), SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    // A stream of its own, so the scenes and the noise are those of the seed whatever the camera.
    let cam = Camera::choose(
        &spec.camera,
        Vector::new(
            (WORKSPACE_X.0 + WORKSPACE_X.1) / 2.0,
            (WORKSPACE_Y.0 + WORKSPACE_Y.1) / 2.0,
            0.0,
        ),
        &mut ChaCha8Rng::seed_from_u64(spec.seed ^ 0x6361_6d65_7261),
    );
    let mut rec = Recorder::new(w, spec, &cam)?;
    let pile = spec.scenario == Scenario::Pile;
    let mut round = u32::from(pile);
    // A pile round: its pile, and the stream its attempts draw from.
    let new_round = |round: u32| -> Result<(Scene, ChaCha8Rng), SimError> {
        let scene = new_scene(spec, &mut round_rng(spec.seed, round))?;
        Ok((scene, round_attempts_rng(spec.seed, round)))
    };
    let mut scene = if pile {
        let (scene, stream) = new_round(round)?;
        rng = stream;
        scene
    } else {
        new_scene(spec, &mut attempt_rng(spec.seed, 1, 0))?
    };
    let mut results: Vec<AttemptResult> = Vec::new();
    let mut failures_in_a_row = 0;
    for n in 1..=spec.attempts {
        if pile && results.last().is_some_and(|r| r.round_end.is_some()) {
            if spec.rounds.is_some_and(|k| round >= k) {
                break;
            }
            round += 1;
            (scene, rng) = new_round(round)?;
            failures_in_a_row = 0;
        }
        let t0 = T0 + (n as u64 - 1) * ATTEMPT_NS;
        rec.start(t0, n, spec, &scene)?;
        let noise = if pile {
            rng.random()
        } else {
            attempt_rng(spec.seed, n, 1).random()
        };
        let frame = camera::render(&scene, &cam, Some(noise));
        rec.frame(t0 + 200 * MS, &frame)?;
        let view = camera::depth_view(&frame, &cam);
        let (planned, target) = if pile {
            match plan_in_pile(&frame, &cam, spec, planner, &view, &mut rng) {
                Some((g, object)) => (Some(g), object),
                // The record names the object seen most when no grasp was found.
                None => (None, most_seen(&scene, &frame)),
            }
        } else {
            let target = most_seen(&scene, &frame);
            let planned =
                plan_isolated(&frame, &cam, target, planner, &view, spec.grip_n, &mut rng);
            (planned, target)
        };
        let execution = planned.map(|g| execute(&rec.gripper, &scene, target, &g));
        let (outcome, reason) = execution.map_or((Outcome::Failure, "no grasp found"), |e| {
            (e.outcome, e.reason)
        });
        rec.motion(t0, planned.as_ref(), execution.as_ref())?;
        let target_model = Arc::clone(scene.objects[target].model());
        let target_class = scene.objects[target].class().to_string();
        rec.end(t0, n, planned.as_ref(), outcome, &target_model.id)?;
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
            Scenario::Isolated => scene = new_scene(spec, &mut attempt_rng(spec.seed, n + 1, 0))?,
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
    Ok((rec.out.finish()?, results))
}
