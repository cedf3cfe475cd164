//! Simulated annealing of one grasp (paper section 4): the grasp's surface point stays fixed;
//! its rotation and opening are annealed. A better state is accepted; a worse one with
//! probability exp(df / T), the temperature T falling linearly to zero; a move from a state that
//! can be placed to one that cannot (every insertion depth blocked) is never made; approaches
//! pointing up by more than [`Params::max_upward`] are out of reach and never proposed.
//!
//! The fitness is not the paper's five-factor score but the observed-cloud prediction of the
//! execution test ([`fitness`] of a [`Judged`] grasp, placed at its fittest depth,
//! [`Observed::best`]): the paper's factors (points between the fingers, finger contact, normals,
//! gap, centre) reward grasps that look tidy, and the best of 24 grasps annealed on them passed
//! the execution test in 43% of isolated attempts (`docs/simulation.md`). The state starts from a
//! candidate ([`super::candidates`]) rather than a random rotation.

use parry3d::math::{Rotation, Vector};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::observed::{Judged, Observed, fitness};

/// Annealing schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    pub iterations: u32,
    pub start_temperature: f32,
    /// Standard deviation of a rotation step at the start (radians); shrinks with the temperature.
    pub rotation_step: f32,
    /// Standard deviation of an opening step (metres).
    pub width_step: f32,
    /// Largest allowed upward component of the approach direction (sine of the elevation).
    pub max_upward: f32,
    /// Depths of a state judged and weighed at once ([`Observed::best_on`]): more than 1 uses
    /// the cores a lone chain leaves idle, with the same answer.
    pub at_once: usize,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            iterations: 30,
            start_temperature: 0.2,
            rotation_step: 0.25,
            width_step: 0.008,
            max_upward: 0.2,
            at_once: 1,
        }
    }
}

fn perturb(rot: Rotation, sigma: f32, rng: &mut impl Rng) -> Rotation {
    let n = Normal::new(0.0f32, sigma.max(1e-4)).expect("positive sigma");
    let axis = Vector::new(n.sample(rng), n.sample(rng), n.sample(rng));
    (Rotation::from_scaled_axis(axis) * rot).normalize()
}

/// Anneals a grasp at surface `point` from `rotation` and `width` (module doc). Returns the best
/// state that could be placed with its judgement, or `None` when none could.
pub fn anneal(
    observed: &Observed,
    point: Vector,
    rotation: Rotation,
    width: f32,
    params: &Params,
    rng: &mut impl Rng,
) -> Option<(Rotation, Judged)> {
    let g = &observed.gripper;
    let best_at = |r: Rotation, w: f32| observed.best_on(point, r, w, params.at_once);
    let mut state = (rotation, width, best_at(rotation, width));
    let mut best = state.2.map(|j| (rotation, j));
    let width_noise = Normal::new(0.0f32, params.width_step.max(1e-5)).expect("positive sigma");
    let value = |j: &Option<Judged>| j.as_ref().map_or(f32::MIN, fitness);
    for i in 0..params.iterations {
        let temp = params.start_temperature * (1.0 - i as f32 / params.iterations as f32);
        let cooling = temp / params.start_temperature.max(1e-6);
        let cand = perturb(state.0, params.rotation_step * cooling + 0.02, rng);
        if (cand * Vector::Z).z > params.max_upward {
            continue;
        }
        let cand_w = (state.1 + width_noise.sample(rng)).clamp(g.min_opening, g.max_opening);
        let judged = best_at(cand, cand_w);
        if state.2.is_some() && judged.is_none() {
            continue;
        }
        let (f, cf) = (value(&state.2), value(&judged));
        let accept = state.2.is_none()
            || cf >= f
            || (temp > 0.0 && rng.random::<f32>() < ((cf - f) / temp).exp());
        if accept {
            state = (cand, cand_w, judged);
            if let Some(j) = judged
                && best.is_none_or(|(_, b)| fitness(&j) > fitness(&b))
            {
                best = Some((cand, j));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{grasp::candidates, grasp::gripper::Gripper, perception::cloud::Plane};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn annealing_turns_a_skewed_grasp_square_to_a_bar() {
        // A bar 3 cm wide along y, 10 cm along x, 2 cm high (top face and the -y side seen).
        let mut cloud: Vec<Vector> = Vec::new();
        for i in 0..51 {
            for j in 0..16 {
                cloud.push(Vector::new(
                    0.4 + i as f32 * 0.002,
                    -0.015 + j as f32 * 0.002,
                    0.02,
                ));
            }
            for k in 0..10 {
                cloud.push(Vector::new(
                    0.4 + i as f32 * 0.002,
                    -0.015,
                    k as f32 * 0.002,
                ));
            }
        }
        let observed = Observed::new(
            Gripper::default(),
            cloud.clone(),
            cloud.clone(),
            Some(Plane {
                normal: [0.0, 0.0, 1.0],
                d: 0.0,
            }),
        );
        let point = Vector::new(0.45, 0.0, 0.02);
        // Closing 35 degrees off the bar's cross direction: predicted to slip.
        let start = candidates::rotation(0.6, 0.0);
        let before = observed.judge(point, start, 0.07).expect("placed");
        assert!(!before.pass, "{before:?}");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let params = Params {
            iterations: 60,
            ..Params::default()
        };
        let (rot, after) = anneal(&observed, point, start, 0.07, &params, &mut rng).unwrap();
        assert!(after.pass, "{after:?}");
        assert!(fitness(&after) > fitness(&before));
        assert!((rot * Vector::Z).z <= params.max_upward + 1e-5);
    }
}
