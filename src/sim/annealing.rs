//! Grasp synthesis by simulated annealing (paper section 4): the grasp centre is fixed at a
//! point of the object's cloud; the gripper's orientation and opening are annealed.
//!
//! - Start: a random top-down (approach straight down, random yaw) or side rotation (approach
//!   horizontal, towards the object from the robot's side, random roll).
//! - Step: a small random rotation and a change of opening. A better state is accepted; a worse
//!   one with probability exp(df / T), the temperature T falling linearly to zero. A move from a
//!   non-colliding to a colliding state is never made. Rotations whose approach points up by more
//!   than [`Params::max_upward`] are out of reach and never proposed.
//! - Result: the best non-colliding state seen, or `None` when every state collided.
//!
//! The fitness has the paper's five factors, weighted by [`Weights`] (the one place they live).
//!
//! Insertion depth: a state (rotation, opening) at grasp point p is executed with the gripper
//! origin at p + d x approach, d the deepest depth, in 5 mm steps from +finger_depth/2 to
//! -finger_depth/2, that is free of collision ([`place`]). This keeps the paper's state (only
//! orientation and opening are annealed) while letting thin objects on the table be taken at the
//! fingertips and tall ones deep between the fingers; the Rust runner applies the same rule to the
//! network's grasps.

use parry3d::math::{Pose, Rotation, Vector};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::{
    gripper::{Grasp, Gripper},
    scene::Scene,
};

/// Weights of the five fitness factors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Share of the object's points between the fingers.
    pub between: f32,
    /// Closeness of each finger to the points between the fingers.
    pub finger_contact: f32,
    /// Alignment of finger normals (the closing axis) with surface normals near the fingers.
    pub normals: f32,
    /// Penalty per metre of finger gap, relative to the maximum opening.
    pub gap_penalty: f32,
    /// Base fitness for a grasp centre near the object's centre.
    pub centre: f32,
}

/// The weights used everywhere (dataset and planner).
pub const WEIGHTS: Weights = Weights {
    between: 1.0,
    finger_contact: 0.5,
    normals: 1.0,
    gap_penalty: 0.3,
    centre: 0.5,
};

/// Length scales of the factors (metres).
pub const CONTACT_SCALE: f32 = 0.01;
pub const CENTRE_SCALE: f32 = 0.05;
/// Step of the insertion-depth search (metres).
pub const DEPTH_STEP: f32 = 0.005;
/// Points within this distance of a finger pad count as touching it (for the normal factor).
pub const NEAR_FINGER: f32 = 0.01;

/// Annealing schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    pub iterations: u32,
    pub start_temperature: f32,
    /// Standard deviation of a rotation step at the start (radians); shrinks with the temperature.
    pub rotation_step: f32,
    pub width_step: f32,
    /// Largest allowed upward component of the approach direction (sine of the elevation).
    pub max_upward: f32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            iterations: 100,
            start_temperature: 0.3,
            rotation_step: 0.4,
            width_step: 0.01,
            max_upward: 0.2,
        }
    }
}

/// The object cloud a grasp is scored on (world frame).
pub struct ObjectCloud<'a> {
    pub points: &'a [Vector],
    pub normals: &'a [Vector],
    pub centre: Vector,
}

/// The five factors of a grasp.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Factors {
    pub between: f32,
    pub finger_contact: f32,
    pub normals: f32,
    pub gap: f32,
    pub centre: f32,
}

impl Factors {
    pub fn fitness(&self, w: &Weights) -> f32 {
        w.between * self.between + w.finger_contact * self.finger_contact + w.normals * self.normals
            - w.gap_penalty * self.gap
            + w.centre * self.centre
    }
}

/// Highest fitness a grasp can reach, for scaling fitness to a quality in [0, 1].
pub fn max_fitness(w: &Weights) -> f32 {
    w.between + w.finger_contact + w.normals + w.centre
}

/// Scores a grasp on a cloud.
pub fn factors(
    g: &Gripper,
    cloud: &ObjectCloud,
    position: Vector,
    rotation: Rotation,
    width: f32,
) -> Factors {
    let inv = rotation.inverse();
    let (hx, hz, hw) = (g.finger_width / 2.0, g.finger_depth / 2.0, width / 2.0);
    let (mut n_between, mut left_gap, mut right_gap) = (0usize, f32::MAX, f32::MAX);
    let (mut normal_sum, mut normal_n) = (0.0f32, 0usize);
    for (p, n) in cloud.points.iter().zip(cloud.normals) {
        let l = inv * (*p - position);
        if l.x.abs() <= hx && l.z.abs() <= hz && l.y.abs() <= hw {
            n_between += 1;
            let (dl, dr) = (l.y + hw, hw - l.y);
            left_gap = left_gap.min(dl);
            right_gap = right_gap.min(dr);
            if dl.min(dr) <= NEAR_FINGER {
                normal_sum += (inv * *n).y.abs();
                normal_n += 1;
            }
        }
    }
    let total = cloud.points.len().max(1) as f32;
    let contact = |gap: f32| {
        if gap == f32::MAX {
            0.0
        } else {
            (-gap / CONTACT_SCALE).exp()
        }
    };
    Factors {
        between: n_between as f32 / total,
        finger_contact: (contact(left_gap) + contact(right_gap)) / 2.0,
        normals: if normal_n > 0 {
            normal_sum / normal_n as f32
        } else {
            0.0
        },
        gap: width / g.max_opening,
        centre: (-(position - cloud.centre).length() / CENTRE_SCALE).exp(),
    }
}

/// A random starting rotation: top-down or from the side.
pub fn start_rotation(position: Vector, rng: &mut impl Rng) -> Rotation {
    let spin = rng.random_range(0.0..std::f32::consts::TAU);
    if rng.random_bool(0.5) {
        // Gripper +z to world -z, then a yaw about the approach axis.
        Rotation::from_rotation_z(spin) * Rotation::from_rotation_x(std::f32::consts::PI)
    } else {
        let horizontal = Vector::new(position.x, position.y, 0.0).normalize_or(Vector::X);
        let to_approach = Rotation::from_rotation_arc(Vector::Z, horizontal);
        to_approach * Rotation::from_rotation_z(spin)
    }
}

fn perturb(rot: Rotation, sigma: f32, rng: &mut impl Rng) -> Rotation {
    let n = Normal::new(0.0f32, sigma.max(1e-4)).expect("positive sigma");
    let axis = Vector::new(n.sample(rng), n.sample(rng), n.sample(rng));
    (Rotation::from_scaled_axis(axis) * rot).normalize()
}

/// The executable pose of a grasp at `point` with `rotation` and `width`: the deepest
/// collision-free insertion depth, or `None` when every depth collides.
pub fn place(
    g: &Gripper,
    scene: &Scene,
    ignore: &[usize],
    point: Vector,
    rotation: Rotation,
    width: f32,
) -> Option<Pose> {
    place_with(g, point, rotation, |pose| {
        g.collides(scene, pose, width, ignore)
    })
}

/// [`place`] with any collision test (the grasp selector tests against a point cloud).
pub fn place_with(
    g: &Gripper,
    point: Vector,
    rotation: Rotation,
    collides: impl Fn(&Pose) -> bool,
) -> Option<Pose> {
    let approach = rotation * Vector::Z;
    let steps = (g.finger_depth / DEPTH_STEP).round() as u32;
    (0..=steps)
        .map(|k| g.finger_depth / 2.0 - k as f32 * DEPTH_STEP)
        .find_map(|d| {
            let pose = Pose::from_parts(point + approach * d, rotation);
            (!collides(&pose)).then_some(pose)
        })
}

/// A grasp at grasp point `position`: its executable origin (`None` when it collides at every
/// insertion depth) and its fitness (`f32::MIN` then).
#[allow(clippy::too_many_arguments)]
pub fn score(
    g: &Gripper,
    scene: &Scene,
    ignore: &[usize],
    cloud: &ObjectCloud,
    position: Vector,
    rotation: Rotation,
    width: f32,
    w: &Weights,
) -> (Option<Vector>, f32) {
    match place(g, scene, ignore, position, rotation, width) {
        Some(pose) => {
            let mut f = factors(g, cloud, pose.translation, rotation, width);
            f.centre = (-(position - cloud.centre).length() / CENTRE_SCALE).exp();
            (Some(pose.translation), f.fitness(w))
        }
        None => (None, f32::MIN),
    }
}

/// A fitness as the dataset's quality: over [`max_fitness`], clamped to [0, 1].
pub fn quality(fitness: f32, w: &Weights) -> f32 {
    (fitness / max_fitness(w)).clamp(0.0, 1.0)
}

/// Anneals one grasp at grasp point `position`. `scene` and `ignore` give what the gripper must not
/// touch (the table always).
#[allow(clippy::too_many_arguments)]
pub fn anneal(
    g: &Gripper,
    scene: &Scene,
    ignore: &[usize],
    cloud: &ObjectCloud,
    position: Vector,
    params: &Params,
    w: &Weights,
    rng: &mut impl Rng,
) -> Option<Grasp> {
    let evaluate =
        |rot: Rotation, width: f32| score(g, scene, ignore, cloud, position, rot, width, w);
    let mut rot = start_rotation(position, rng);
    let mut width = rng.random_range(0.5 * g.max_opening..=g.max_opening);
    let (mut origin, mut fit) = evaluate(rot, width);
    let mut colliding = origin.is_none();
    let mut best = origin.map(|o| (fit, rot, width, o));
    let width_noise = Normal::new(0.0f32, params.width_step).expect("positive sigma");
    for i in 0..params.iterations {
        let temp = params.start_temperature * (1.0 - i as f32 / params.iterations as f32);
        let cooling = temp / params.start_temperature;
        let cand = perturb(rot, params.rotation_step * cooling + 0.02, rng);
        if (cand * Vector::Z).z > params.max_upward {
            continue;
        }
        let cand_w = (width + width_noise.sample(rng)).clamp(g.min_opening, g.max_opening);
        let (cand_origin, cand_fit) = evaluate(cand, cand_w);
        let cand_colliding = cand_origin.is_none();
        if !colliding && cand_colliding {
            continue;
        }
        let accept = cand_fit >= fit
            || (temp > 0.0 && rng.random::<f32>() < ((cand_fit - fit) / temp).exp());
        if accept || colliding {
            (rot, width, colliding, fit, origin) =
                (cand, cand_w, cand_colliding, cand_fit, cand_origin);
            if let Some(o) = origin.filter(|_| best.is_none_or(|b| fit > b.0)) {
                best = Some((fit, rot, width, o));
            }
        }
    }
    best.map(|(fit, rotation, width, origin)| Grasp {
        point: position,
        position: origin,
        rotation,
        width,
        quality: quality(fit, w),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{camera, objects, scene};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::sync::Arc;

    fn setup(class: &str) -> (Scene, Vec<Vector>, Vec<Vector>) {
        let model = objects::builtin_catalog()
            .into_iter()
            .find(|o| o.class == class)
            .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let s = scene::isolated(Arc::clone(&model), &mut rng).unwrap();
        let cam = camera::Camera::rig();
        let f = camera::render_rect(&s, &cam, camera::object_rect(&s, &cam, 0, 4), Some(1));
        let (p, n) = camera::object_points(&f, &cam, 0);
        (s, p, n)
    }

    #[test]
    fn annealing_never_returns_a_colliding_grasp_and_finds_good_ones() {
        let g = Gripper::default();
        for class in ["box", "mug", "sphere", "cutlery"] {
            let (s, pts, normals) = setup(class);
            let centre = pts.iter().copied().sum::<Vector>() / pts.len() as f32;
            let cloud = ObjectCloud {
                points: &pts,
                normals: &normals,
                centre,
            };
            // The same seed per position gives both runs the same starting state.
            let run = |iterations: u32| -> Vec<Option<f32>> {
                let params = Params {
                    iterations,
                    ..Params::default()
                };
                (0..16)
                    .map(|k| {
                        let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
                        let p = pts[k * 37 % pts.len()];
                        anneal(&g, &s, &[], &cloud, p, &params, &WEIGHTS, &mut rng).map(|grasp| {
                            assert!(
                                !g.collides(&s, &grasp.pose(), grasp.width, &[]),
                                "{class}: colliding grasp returned"
                            );
                            assert!((0.0..=1.0).contains(&grasp.quality));
                            assert!(grasp.approach().z <= params.max_upward + 1e-4);
                            grasp.quality
                        })
                    })
                    .collect()
            };
            let (annealed, starts) = (run(100), run(0));
            let pairs: Vec<(f32, f32)> = annealed
                .iter()
                .zip(&starts)
                .filter_map(|(a, b)| Some(((*a)?, (*b)?)))
                .collect();
            assert!(
                pairs.iter().all(|(a, b)| a >= b),
                "{class}: annealing lost fitness"
            );
            let found = annealed.iter().flatten().count();
            eprintln!(
                "{class}: {found} of 16 annealed, {} starts free of collision",
                starts.iter().flatten().count()
            );
            assert!(
                found >= 5 && found > starts.iter().flatten().count(),
                "{class}: only {found} grasps found"
            );
            if !pairs.is_empty() {
                let gain = pairs.iter().map(|(a, b)| a - b).sum::<f32>() / pairs.len() as f32;
                assert!(gain > 0.02, "{class}: mean gain {gain}");
            }
            let annealed: Vec<f32> = annealed.into_iter().flatten().collect();
            let best = annealed.iter().cloned().fold(0.0, f32::max);
            assert!(best > 0.2, "{class}: best quality {best}");
        }
    }

    #[test]
    fn factors_reward_points_between_the_fingers() {
        let g = Gripper::default();
        let pts: Vec<Vector> = (0..100)
            .map(|i| Vector::new(0.0, (i as f32 / 99.0 - 0.5) * 0.04, 0.0))
            .collect();
        let normals = vec![Vector::Y; 100];
        let cloud = ObjectCloud {
            points: &pts,
            normals: &normals,
            centre: Vector::ZERO,
        };
        let tight = factors(&g, &cloud, Vector::ZERO, Rotation::IDENTITY, 0.042);
        let wide = factors(&g, &cloud, Vector::ZERO, Rotation::IDENTITY, 0.08);
        let turned = factors(
            &g,
            &cloud,
            Vector::ZERO,
            Rotation::from_rotation_z(std::f32::consts::FRAC_PI_2),
            0.042,
        );
        assert_eq!(tight.between, 1.0);
        assert!(tight.finger_contact > wide.finger_contact);
        assert!((tight.normals - 1.0).abs() < 1e-6);
        // Turned 90 degrees the line runs across the finger pads' width: half of it fits, and the
        // surface normals no longer face the fingers.
        assert!(turned.between <= 0.55, "{}", turned.between);
        assert!(turned.normals < 0.01);
        assert!(tight.fitness(&WEIGHTS) > wide.fitness(&WEIGHTS));
        assert!(tight.fitness(&WEIGHTS) > turned.fitness(&WEIGHTS));
    }
}
