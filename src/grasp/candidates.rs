//! Candidate grasps on an observed object cloud, for the planner and the dataset's labels.
//!
//! A candidate closes along a horizontal axis (the surfaces a parallel gripper can squeeze on a
//! table are walls: box sides, cylinder and rim walls, handle and cutlery edges), or along one
//! pitched out of the horizontal by [`Spec::pitches`] (a bowl's flared wall, pinched square to
//! it; the annealing planner's candidates, not the dataset's). Per seed point of the cloud, per
//! yaw of the closing axis over half a turn (the gripper is symmetric under a half turn about
//! its approach), per tilt of the approach about the closing axis (0 = straight down, pi/2 =
//! from the side) and per pitch, up to three candidates:
//!
//! - at the seed point itself, fully open;
//! - centred on what the cloud shows across the closing axis in the slab the fingers sweep on
//!   their way to the seed and below it (the seed moved to the middle of that extent, then onto
//!   the first surface point along the approach there), opened to the extent plus
//!   [`CENTRED_MARGIN`] a side, and fully open.
//!
//! A candidate is a surface point of the cloud, a rotation and an opening: the insertion depth is
//! found when it is placed ([`super::observed::Observed::place`]), as for the network's grasps.

use parry3d::math::{Rotation, Vector};
use rand::Rng;

use super::gripper::Gripper;

/// Clearance a side between the cloud's extent and a centred candidate's fingers (metres).
pub const CENTRED_MARGIN: f32 = 0.01;
/// Half-width of the line along which a surface point is looked for (metres).
pub const LINE_RADIUS: f32 = 0.003;

/// One candidate grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Index of the surface point (the approach line passes through it).
    pub point: usize,
    pub rotation: Rotation,
    pub width: f32,
}

/// How many candidates to make.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// Seed points drawn from the cloud.
    pub seeds: usize,
    /// Yaws of the closing axis over half a turn.
    pub yaws: usize,
    /// Tilts of the approach about the closing axis (radians; 0 = straight down).
    pub tilts: Vec<f32>,
    /// Pitches of the closing axis out of the horizontal, turning the gripper about its x axis
    /// (radians; 0 = the closing axis horizontal).
    pub pitches: Vec<f32>,
    /// Largest upward component of an approach (as in annealing).
    pub max_upward: f32,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            seeds: 48,
            yaws: 12,
            tilts: vec![0.0, 0.5, -0.5],
            pitches: vec![0.0],
            max_upward: 0.2,
        }
    }
}

/// The rotation of a grasp closing along the horizontal axis at `yaw` (gripper y = world
/// `(sin yaw, -cos yaw, 0)`), its approach tilted by `tilt` about the closing axis from
/// straight down.
pub fn rotation(yaw: f32, tilt: f32) -> Rotation {
    (Rotation::from_rotation_z(yaw)
        * Rotation::from_rotation_x(std::f32::consts::PI)
        * Rotation::from_rotation_y(tilt))
    .normalize()
}

/// `rotation` turned by `pitch` about its own x axis, so that its closing axis (gripper y) rises
/// out of the horizontal by `pitch` and its approach leans the same way; 0 leaves it as it is.
pub fn pitched(rotation: Rotation, pitch: f32) -> Rotation {
    if pitch == 0.0 {
        return rotation;
    }
    (rotation * Rotation::from_rotation_x(pitch)).normalize()
}

/// `rotation` pitched by each of `pitches` in turn ([`pitched`]), leaving out those whose
/// approach points up by more than `max_upward` (out of reach).
pub fn pitched_within_reach(
    rotation: Rotation,
    pitches: impl IntoIterator<Item = f32>,
    max_upward: f32,
) -> impl Iterator<Item = Rotation> {
    pitches
        .into_iter()
        .map(move |p| pitched(rotation, p))
        .filter(move |r| (*r * Vector::Z).z <= max_upward)
}

/// The first point of `cloud` (least distance along the approach) within [`LINE_RADIUS`] of the
/// approach line through `through`, or `None`.
pub fn surface_point(cloud: &[Vector], through: Vector, rotation: Rotation) -> Option<usize> {
    let inv = rotation.inverse();
    cloud
        .iter()
        .enumerate()
        .filter_map(|(i, q)| {
            let l = inv * (*q - through);
            (l.x.abs() <= LINE_RADIUS && l.y.abs() <= LINE_RADIUS).then_some((i, l.z))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// The candidates of one rotation at one seed point (module doc).
pub fn at_seed(
    g: &Gripper,
    cloud: &[Vector],
    seed: usize,
    rotation: Rotation,
    out: &mut Vec<Candidate>,
) {
    out.push(Candidate {
        point: seed,
        rotation,
        width: g.max_opening,
    });
    let inv = rotation.inverse();
    let p = cloud[seed];
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for q in cloud {
        let l = inv * (*q - p);
        // Everything the fingers pass on their way down to the seed, and what they reach below.
        if l.x.abs() <= g.finger_width / 2.0 && l.z <= g.finger_depth + 0.01 {
            lo = lo.min(l.y);
            hi = hi.max(l.y);
        }
    }
    if lo > hi {
        return;
    }
    let extent = hi - lo;
    let width = extent + 2.0 * CENTRED_MARGIN;
    if width > g.max_opening {
        return;
    }
    let middle = p + rotation * Vector::new(0.0, (lo + hi) / 2.0, -0.01);
    if let Some(point) = surface_point(cloud, middle, rotation) {
        out.push(Candidate {
            point,
            rotation,
            width: width.max(g.min_opening),
        });
        out.push(Candidate {
            point,
            rotation,
            width: g.max_opening,
        });
    }
}

/// Candidates on `cloud` (module doc): `spec.seeds` seed points drawn with `rng`, the yaws
/// offset by a random fraction of a step.
pub fn generate(g: &Gripper, cloud: &[Vector], spec: &Spec, rng: &mut impl Rng) -> Vec<Candidate> {
    let mut out = Vec::new();
    if cloud.is_empty() || spec.yaws == 0 {
        return out;
    }
    let step = std::f32::consts::PI / spec.yaws as f32;
    let offset = rng.random_range(0.0..step);
    for _ in 0..spec.seeds {
        let seed = rng.random_range(0..cloud.len());
        for k in 0..spec.yaws {
            let yaw = offset + k as f32 * step;
            for &tilt in &spec.tilts {
                let turned = rotation(yaw, tilt);
                for r in pitched_within_reach(turned, spec.pitches.iter().copied(), spec.max_upward)
                {
                    at_seed(g, cloud, seed, r, &mut out);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rotations_close_horizontally_and_approach_as_tilted() {
        for yaw in [0.0f32, 0.4, 2.0] {
            let r = rotation(yaw, 0.0);
            let (closing, approach) = (r * Vector::Y, r * Vector::Z);
            assert!(closing.z.abs() < 1e-6);
            assert!((approach - Vector::new(0.0, 0.0, -1.0)).length() < 1e-5);
            let side = rotation(yaw, std::f32::consts::FRAC_PI_2);
            assert!((side * Vector::Z).z.abs() < 1e-5, "from the side");
            assert!(
                ((side * Vector::Y) - closing).length() < 1e-5,
                "same closing axis"
            );
        }
    }

    #[test]
    fn pitched_rotations_raise_the_closing_axis_and_lean_the_approach() {
        for yaw in [0.0f32, 1.1] {
            let level = rotation(yaw, 0.0);
            assert_eq!(pitched(level, 0.0), level);
            for p in [0.3f32, -0.6] {
                let r = pitched(level, p);
                let (closing, approach) = (r * Vector::Y, r * Vector::Z);
                assert!(
                    (closing.z.abs() - p.abs().sin()).abs() < 1e-5,
                    "{closing:?}"
                );
                assert!(closing.dot(approach).abs() < 1e-5);
                assert!((approach.z + p.cos()).abs() < 1e-5, "{approach:?}");
            }
        }
        // Each pitch adds the candidates of its rotations.
        let cloud: Vec<Vector> = (0..200)
            .map(|i| Vector::new(0.4 + (i % 20) as f32 * 0.002, (i / 20) as f32 * 0.002, 0.03))
            .collect();
        let g = Gripper::default();
        let count = |pitches: Vec<f32>| {
            let spec = Spec {
                pitches,
                ..Spec::default()
            };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
            generate(&g, &cloud, &spec, &mut rng)
        };
        let (level, more) = (count(vec![0.0]), count(vec![0.0, 0.3, -0.3]));
        assert!(more.len() > level.len(), "{} {}", more.len(), level.len());
        assert!(more.iter().any(|c| (c.rotation * Vector::Y).z.abs() > 0.25));
        assert!(
            level
                .iter()
                .all(|c| (c.rotation * Vector::Y).z.abs() < 1e-5)
        );
    }

    #[test]
    fn centred_candidates_sit_on_the_middle_of_a_bar() {
        // A bar 3 cm wide along y, 10 cm long along x, top at z = 0.02, sampled every 2 mm.
        let cloud: Vec<Vector> = (0..51)
            .flat_map(|i| {
                (0..16).map(move |j| {
                    Vector::new(0.4 + i as f32 * 0.002, -0.015 + j as f32 * 0.002, 0.02)
                })
            })
            .collect();
        let g = Gripper::default();
        let seed = cloud
            .iter()
            .position(|p| (p.y - 0.011).abs() < 1e-4 && (p.x - 0.45).abs() < 1e-4)
            .unwrap();
        let mut out = Vec::new();
        // Yaw 0: closing along world -y, across the bar.
        at_seed(&g, &cloud, seed, rotation(0.0, 0.0), &mut out);
        assert_eq!(out.len(), 3, "{out:?}");
        let centred = cloud[out[1].point];
        assert!(centred.y.abs() < 0.004, "{centred:?}");
        assert!((out[1].width - 0.05).abs() < 0.004, "{}", out[1].width);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let all = generate(&g, &cloud, &Spec::default(), &mut rng);
        assert!(all.len() > 48 * 12);
        assert!(all.iter().all(|c| (c.rotation * Vector::Z).z <= 0.2 + 1e-5));
    }
}
