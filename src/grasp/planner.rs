//! The planner without a network, on the observed cloud only: candidates on the target's points
//! ([`super::candidates`]), each placed and judged on the observed scene at its deepest free
//! depth ([`super::observed`]); the fittest are placed at their fittest depth
//! ([`Observed::best`]) and the fittest few also annealed ([`super::annealing`]); of these
//! states, the one whose small perturbations are most often still predicted to hold wins
//! ([`ranking`]: the [`robustness`] plus half the fitness). It is the simulator's annealing planner and the
//! reference the models are compared with.

use parry3d::math::{Rotation, Vector};
use rand::Rng;

use super::{
    annealing::{self, Params},
    candidates::{self, Candidate},
    observed::{Judged, Observed, fitness},
};

/// Planner settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Planner {
    pub candidates: candidates::Spec,
    pub annealing: Params,
    /// How many of the fittest candidates are annealed.
    pub refine: usize,
    /// How many of the fittest states are ranked by [`robustness`].
    pub rank: usize,
}

impl Default for Planner {
    fn default() -> Self {
        Planner {
            candidates: candidates::Spec::default(),
            annealing: Params::default(),
            refine: 4,
            rank: 24,
        }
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

impl Planner {
    /// Plans a grasp on `target` (the target's observed points) in `observed` (the scene as
    /// seen). `None` when no candidate can be placed.
    pub fn plan(
        &self,
        target: &[Vector],
        observed: &Observed,
        rng: &mut impl Rng,
    ) -> Option<Planned> {
        let cands = candidates::generate(&observed.gripper, target, &self.candidates, rng);
        let mut judged: Vec<(Candidate, Judged)> = cands
            .into_iter()
            .filter_map(|c| {
                observed
                    .judge(target[c.point], c.rotation, c.width)
                    .map(|j| (c, j))
            })
            .collect();
        judged.sort_by(|a, b| fitness(&b.1).total_cmp(&fitness(&a.1)));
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
        states
            .into_iter()
            .map(|p| (ranking(observed, target, &p), p))
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, p)| p)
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
    let approach = p.rotation * Vector::Z;
    let width = p.judged.width;
    let holds = |point: Vector, rotation: Rotation| {
        observed
            .judge(point, rotation, width)
            .is_some_and(|j| j.pass)
    };
    let turned = [-0.12f32, 0.12].map(|turn| {
        let r = (Rotation::from_axis_angle(approach, turn) * p.rotation).normalize();
        holds(p.point, r)
    });
    let moved = [
        Vector::new(0.0, 0.004, 0.0),
        Vector::new(0.0, -0.004, 0.0),
        Vector::new(0.004, 0.0, 0.0),
        Vector::new(-0.004, 0.0, 0.0),
    ]
    .map(|shift| {
        let through = p.point + p.rotation * (shift + Vector::new(0.0, 0.0, -0.01));
        candidates::surface_point(target, through, p.rotation)
            .is_some_and(|i| holds(target[i], p.rotation))
    });
    let all: Vec<bool> = turned.into_iter().chain(moved).collect();
    all.iter().filter(|h| **h).count() as f32 / all.len() as f32
}
