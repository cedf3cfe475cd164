//! Planners: what chooses a grasp for a target from what the camera saw ([`Planner`], shown an
//! [`Observation`]; only the simulator's execution test sees the true scene), and the two there
//! are: the network ([`ModelPlanner`]: [`super::infer_on`]) and the annealing planner without a
//! network ([`AnnealingPlanner`]).
//!
//! The annealing planner works on the observed cloud only: candidates on the target's points
//! ([`super::candidates`]), each placed and judged on the observed scene at its deepest free
//! depth ([`super::observed`]); the fittest are placed at their fittest depth
//! ([`Observed::best`]) and the fittest few also annealed ([`super::annealing`]); of these
//! states, the one whose small perturbations are most often still predicted to hold wins
//! ([`ranking`]: the [`robustness`] plus half the fitness). It is the simulator's default planner
//! and the reference the models are compared with.

use parry3d::math::{Rotation, Vector};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{
    Settings,
    annealing::{self, Params},
    bounded,
    candidates::{self, Candidate},
    gripper::Grasp,
    observed::{Judged, Observed, Unweighed, fitness},
};
use crate::{
    geom,
    model::Model,
    perception::{DepthView, cloud::Plane},
};

/// What a planner is shown of an attempt: what the camera saw, points and depth (world frame),
/// and the table they stand on.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The target's points.
    pub target: &'a [Vector],
    /// Every point seen on an object (the target's included), for collisions.
    pub scene: &'a [Vector],
    /// The depth image they came from, if the planner may use it.
    pub view: Option<&'a DepthView>,
    /// The table plane.
    pub table: Plane,
    /// The gripper's grip (newtons, [`super::gripper::Gripper::force_n`]).
    pub grip_n: f32,
}

impl Observation<'_> {
    /// The observed scene grasps are judged on: the points on a 4 mm voxel grid
    /// ([`super::observed_scene`]), the table, and the depth view when there is one.
    pub fn observed(&self) -> Observed {
        let o = super::observed_scene(
            &geom::arrays(self.target),
            &geom::arrays(self.scene),
            Some(&self.table),
        )
        .with_grip(self.grip_n);
        match self.view {
            Some(v) => o.with_view(v.clone()),
            None => o,
        }
    }
}

/// Chooses a grasp for a target from what the camera saw; only the simulator's execution test
/// sees the true scene.
pub trait Planner {
    fn name(&self) -> String;
    fn plan(&mut self, seen: &Observation, rng: &mut ChaCha8Rng) -> Option<Grasp>;
}

/// The network as planner: the target's points through [`super::infer_on`] (vote, smoothing,
/// placement and judgement on the observed scene, with its depth view, as the annealing planner
/// judges).
pub struct ModelPlanner<'a> {
    pub model: &'a Model,
    pub settings: Settings,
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
        let inf = super::infer_on(
            self.model,
            &geom::arrays(seen.target),
            seen.observed(),
            &nalgebra::Isometry3::identity(),
            "base_link",
            &self.settings,
            rng,
        )
        .ok()?;
        let g = inf.grasp?;
        let position = geom::vector_f64(g.position);
        Some(Grasp {
            point: inf.grasp_point.map_or(position, geom::vector),
            position,
            rotation: geom::rotation_f64(g.orientation_xyzw),
            width: g.width as f32,
            // Compared across a pile's segments as the annealing planner's are: the judge's.
            quality: g.judged_score as f32,
        })
    }
}

/// Pitches of the closing axis the annealing planner's candidates take (radians,
/// [`candidates::Spec::pitches`]): level, and a bowl's flared wall pinched square to it.
pub const PITCHES: [f32; 5] = [0.0, 0.3, -0.3, 0.6, -0.6];

/// The annealing planner and its settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnealingPlanner {
    pub candidates: candidates::Spec,
    pub annealing: Params,
    /// How many of the fittest candidates are annealed.
    pub refine: usize,
    /// How many of the fittest states are ranked by [`robustness`].
    pub rank: usize,
}

impl Default for AnnealingPlanner {
    fn default() -> Self {
        AnnealingPlanner {
            candidates: candidates::Spec {
                pitches: PITCHES.to_vec(),
                ..candidates::Spec::default()
            },
            annealing: Params::default(),
            refine: 4,
            rank: 24,
        }
    }
}

impl Planner for AnnealingPlanner {
    fn name(&self) -> String {
        "annealing".into()
    }
    fn plan(&mut self, seen: &Observation, rng: &mut ChaCha8Rng) -> Option<Grasp> {
        if seen.target.is_empty() {
            return None;
        }
        let p = self.plan_on(seen.target, &seen.observed(), rng)?;
        Some(Grasp {
            point: p.point,
            position: p.judged.pose.translation,
            rotation: p.rotation,
            width: p.judged.width,
            quality: p.judged.score.clamp(0.0, 1.0),
        })
    }
}

/// A planned grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planned {
    /// The surface point the approach passes through.
    pub point: Vector,
    pub rotation: Rotation,
    pub judged: Judged,
}

impl AnnealingPlanner {
    /// Plans a grasp on `target` (the target's observed points) in `observed` (the scene as
    /// seen). `None` when no candidate can be placed.
    pub fn plan_on(
        &self,
        target: &[Vector],
        observed: &Observed,
        rng: &mut impl Rng,
    ) -> Option<Planned> {
        let cands = candidates::generate(&observed.gripper, target, &self.candidates, rng);
        // Each candidate judged at its deepest, and the fittest few weighed and ordered as if
        // all were ([`bounded::top_k`]: the others could not be among them).
        let unweighed: Vec<(Candidate, Unweighed)> = cands
            .into_iter()
            .filter_map(|c| {
                let p = observed.placement(target[c.point], c.rotation, c.width)?;
                Some((c, observed.judge_unweighed(&p, c.width)))
            })
            .collect();
        let bounds: Vec<f32> = unweighed.iter().map(|(_, u)| fitness(&u.judged)).collect();
        let judged: Vec<(Candidate, Judged)> =
            bounded::top_k(&bounds, self.rank.max(1).max(self.refine), 1, |i| {
                let (c, u) = &unweighed[i];
                let j = observed.weigh(u.clone());
                Some((fitness(&j), (*c, j)))
            })
            .into_iter()
            .map(|(_, _, cj)| cj)
            .collect();
        // The fittest (judged at their deepest), each at its fittest depth.
        let mut states: Vec<Planned> = judged
            .iter()
            .take(self.rank.max(1))
            .filter_map(|(c, _)| {
                Some(Planned {
                    point: target[c.point],
                    rotation: c.rotation,
                    judged: observed.best(target[c.point], c.rotation, c.width)?,
                })
            })
            .collect();
        for (c, _) in judged.iter().take(self.refine) {
            let point = target[c.point];
            if let Some((rotation, j)) =
                annealing::anneal(observed, point, c.rotation, c.width, &self.annealing, rng)
            {
                states.push(Planned {
                    point,
                    rotation,
                    judged: j,
                });
            }
        }
        // The best ranked, the last of equals (as `max_by` takes it): ranked only where its
        // fitness leaves it a chance (robustness is at most 1).
        let n = states.len();
        let bounds: Vec<f32> = states
            .iter()
            .rev()
            .map(|p| 1.0 + 0.5 * fitness(&p.judged))
            .collect();
        bounded::top_k(&bounds, 1, 1, |i| {
            let p = states[n - 1 - i];
            Some((ranking(observed, target, &p), p))
        })
        .pop()
        .map(|(_, _, p)| p)
    }
}

/// How the planner ranks its states, and [`super::select`] the network's grasps: the
/// [`robustness`] plus half the [`fitness`].
pub fn ranking(observed: &Observed, target: &[Vector], p: &Planned) -> f32 {
    robustness(observed, target, p) + 0.5 * fitness(&p.judged)
}

/// The share of small perturbations of a planned grasp (turned 0.12 rad either way about the
/// approach, moved 4 mm either way along the closing axis and across it, each onto the surface
/// point found there) that are still predicted to hold: a grasp on the edge of what holds is
/// likely to fail where the object is not quite as seen.
pub fn robustness(observed: &Observed, target: &[Vector], p: &Planned) -> f32 {
    use rayon::prelude::*;
    let approach = p.rotation * Vector::Z;
    let width = p.judged.width;
    let holds = |point: Vector, rotation: Rotation| {
        observed
            .judge(point, rotation, width)
            .is_some_and(|j| j.pass)
    };
    // Turned about the approach by an angle, or moved (then onto the surface point found there).
    enum Perturbation {
        Turned(f32),
        Moved(Vector),
    }
    let perturbations = [
        Perturbation::Turned(-0.12),
        Perturbation::Turned(0.12),
        Perturbation::Moved(Vector::new(0.0, 0.004, 0.0)),
        Perturbation::Moved(Vector::new(0.0, -0.004, 0.0)),
        Perturbation::Moved(Vector::new(0.004, 0.0, 0.0)),
        Perturbation::Moved(Vector::new(-0.004, 0.0, 0.0)),
    ];
    // Each judged on its own, on all cores (the planners' ranking of a lone grasp waits on them).
    let held = perturbations
        .par_iter()
        .filter(|perturbation| match perturbation {
            Perturbation::Turned(turn) => {
                let r = (Rotation::from_axis_angle(approach, *turn) * p.rotation).normalize();
                holds(p.point, r)
            }
            Perturbation::Moved(shift) => {
                let through = p.point + p.rotation * (*shift + Vector::new(0.0, 0.0, -0.01));
                candidates::surface_point(target, through, p.rotation)
                    .is_some_and(|i| holds(target[i], p.rotation))
            }
        })
        .count();
    held as f32 / perturbations.len() as f32
}
