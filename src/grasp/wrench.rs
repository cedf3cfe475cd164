//! Whether two finger pads can hold an object against a load: the quasi-static wrench test of the
//! execution test (`sim::execution`) and of the observed-scene judge (`grasp::observed`), and
//! its parameters (`docs/simulation.md`, the execution test).
//!
//! Each pad touches the object at a few points ([`PadContact`]: a point and the direction the
//! pad pushes there, the surface's inward normal). At each point the pad's force lies in the
//! Coulomb cone about that normal (mu = [`FRICTION`] for the execution test, less for the
//! judge), linearised as a pyramid of [`CONE_EDGES`] edges inscribed in it (so the test never
//! holds more than the cone would); each pad adds a torsion about its closing axis of at most
//! [`TORSION_ARM`] times its normal force (soft-finger contact). The forces must balance the
//! load (a force at the centre of mass: the weight times the lift's factor). The gripper squeezes with one motor: its grip is the mean of the two pads' pushes
//! along their closing directions, each at least zero. [`grip_needed`] solves the linear
//! program for the least grip that holds the load (`microlp`, a pure-Rust simplex solver); the
//! grasp holds when that grip is within the gripper's rated force ([`Gripper::force_n`]).
//!
//! [`Gripper::force_n`]: super::gripper::Gripper::force_n

use microlp::{ComparisonOp, OptimizationDirection, Problem};
use parry3d::math::Vector;

use super::gripper::FRICTION;

/// Edges of the pyramid a contact's friction cone is linearised as.
pub const CONE_EDGES: usize = 8;

/// Torsion a pad resists per newton of normal force beyond what the spread of its patch points
/// resists (metres): a soft pad pressed on a surface touches a small disc, and a disc of radius
/// a under uniform pressure resists a torsion of 2/3 mu a per newton (Howe and Cutkosky 1996);
/// a = 2 mm, the spacing of the pad's rays.
pub const TORSION_ARM: f32 = 2.0 / 3.0 * FRICTION * 0.002;

/// Surface within this distance (along the closing axis) of where a pad first touches it touches
/// the pad (metres): its rubber gives about a millimetre. The execution test's patches and the
/// observed-scene judge's.
pub const PATCH_DEPTH: f32 = 0.001;

/// Gravity (m/s^2).
pub const GRAVITY: f32 = 9.81;

/// The factor on the weight a grasp must hold: the lift's upward acceleration of half of g
/// (0.5 m/s^2 over 15 cm takes 0.25 s; VGN and ACRONYM lift at similar rates), so 1.5.
pub const LIFT_FACTOR: f32 = 1.5;

/// One point where a pad touches the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadContact {
    /// Which pad (0 or 1).
    pub pad: usize,
    /// World frame (metres).
    pub point: Vector,
    /// The direction the pad can push the object there: the surface's inward normal (unit).
    pub normal: Vector,
}

/// The points of a contact patch a linear program needs, as indices into `coords` (each point's
/// coordinates across the pad: width, length): the extremes in `count` - 1 directions evenly
/// spread from 45 / (`count` - 1) * 4 degrees (with 5, the four corners of a rectangular patch),
/// which bound the torques the patch resists, and the point nearest its middle; in index order,
/// each once.
pub fn patch_extremes(coords: &[(f32, f32)], count: usize) -> Vec<usize> {
    if coords.is_empty() {
        return Vec::new();
    }
    let n = coords.len() as f32;
    let (mu, mv) = coords
        .iter()
        .fold((0.0, 0.0), |(a, b), c| (a + c.0 / n, b + c.1 / n));
    let by = |f: &dyn Fn(&(f32, f32)) -> f32, max: bool| {
        (0..coords.len()).reduce(|p, q| {
            let (a, b) = (f(&coords[p]), f(&coords[q]));
            if (max && b > a) || (!max && b < a) {
                q
            } else {
                p
            }
        })
    };
    let mut keep: Vec<usize> = (0..count.saturating_sub(1))
        .filter_map(|k| {
            let a = (k as f32 + 0.5) / (count - 1) as f32 * std::f32::consts::TAU;
            let (c, s) = (a.cos(), a.sin());
            by(&|p: &(f32, f32)| p.0 * c + p.1 * s, true)
        })
        .collect();
    keep.extend(by(
        &|p: &(f32, f32)| (p.0 - mu).powi(2) + (p.1 - mv).powi(2),
        false,
    ));
    keep.sort_unstable();
    keep.dedup();
    keep
}

/// Length the torque rows are divided by (metres), so the program's coefficients stay within a
/// few orders of magnitude of each other.
const SCALE: f32 = 0.05;

/// The least grip (newtons: the mean of the two pads' pushes along `closing[pad]`, the direction
/// each pad closes in) at which the contacts hold the object against `load` (newtons, applied at
/// `centre`), or `None` when no grip holds it (the contacts cannot balance the load: they do not
/// oppose, or one pad touches nothing), with friction coefficient `mu` ([`FRICTION`] for the
/// execution test). Linear in the load: twice the load needs twice the grip.
pub fn grip_needed(
    contacts: &[PadContact],
    closing: [Vector; 2],
    centre: Vector,
    load: Vector,
    mu: f32,
) -> Option<f32> {
    grip_needed_proving(contacts, closing, centre, load, mu, true)
}

/// [`grip_needed`], trying [`cannot_balance`] before the linear program when `prove` (the same
/// answer: the tests' check of the proof).
fn grip_needed_proving(
    contacts: &[PadContact],
    closing: [Vector; 2],
    centre: Vector,
    load: Vector,
    mu: f32,
    prove: bool,
) -> Option<f32> {
    let magnitude = load.length() as f64;
    if !(magnitude > 0.0 && magnitude.is_finite()) || contacts.is_empty() {
        return None;
    }
    let closing = closing.map(|d| d.normalize_or_zero());
    let balance = Balance::of(contacts, closing, centre, load / magnitude as f32, mu)?;
    // Most contacts that cannot hold cannot balance the load at all, with any torsion and pads
    // free to pull: proved without the linear program ([`cannot_balance`]), which would take
    // about as long as judging the grasp's other tests to say so.
    if prove && cannot_balance(&balance.relaxed(), &balance.target) {
        return None;
    }
    let Balance {
        edges,
        torsion,
        target,
    } = balance;
    let mut lp = Problem::new(OptimizationDirection::Minimize);
    // The grip, minimised: the mean of the two pads' pushes along their closing directions, each
    // edge's weight times its share (the pads' pushes, each at least zero, are rows only where an
    // edge could pull).
    let mut rows: [Vec<(microlp::Variable, f64)>; 6] = Default::default();
    let mut pads: [Vec<(microlp::Variable, f64)>; 2] = Default::default();
    let mut pulls = [false; 2];
    // Per pad, the normal forces' weights (for its torsion bound).
    let mut normal_sums: [Vec<(microlp::Variable, f64)>; 2] = Default::default();
    for (pad, push, column) in &edges {
        let v = lp.add_var(0.5 * push, (0.0, f64::INFINITY));
        for (row, x) in rows.iter_mut().zip(column) {
            row.push((v, *x));
        }
        pads[*pad].push((v, *push));
        pulls[*pad] |= *push < 0.0;
        normal_sums[*pad].push((v, -(TORSION_ARM as f64)));
    }
    // Each pad's torsion about its closing axis, either way, at most TORSION_ARM times its
    // normal force (a soft pad pressed on a patch).
    for (pad, sums) in normal_sums.iter_mut().enumerate() {
        for sign in [1.0, -1.0] {
            let t = lp.add_var(0.0, (0.0, f64::INFINITY));
            let column = if sign > 0.0 {
                torsion[pad]
            } else {
                torsion[pad].map(|x| -x)
            };
            for (row, x) in rows[3..].iter_mut().zip(&column[3..]) {
                row.push((t, *x));
            }
            sums.push((t, 1.0));
        }
        lp.add_constraint(sums.as_slice(), ComparisonOp::Le, 0.0);
    }
    for (row, rhs) in rows.iter().zip(target) {
        lp.add_constraint(row.as_slice(), ComparisonOp::Eq, rhs);
    }
    // Each pad pushes along its closing direction (at least zero): a row only where one of its
    // edges points against it (else every weight >= 0 keeps it so).
    for (terms, pulls) in pads.iter().zip(pulls) {
        if pulls {
            lp.add_constraint(terms.as_slice(), ComparisonOp::Ge, 0.0);
        }
    }
    // A problem this small gains nothing from presolve, which takes most of the time.
    let mut options = microlp::SolveOptions::default();
    options.presolve = false;
    let solution = lp.solve_with(options).ok()?.into_solution().ok()?;
    let g = solution.objective() * magnitude;
    g.is_finite().then_some(g as f32)
}

/// The balance rows of [`grip_needed`]'s linear program (force, then torque over [`SCALE`]): the
/// columns of the contacts' cone edges and of each pad's torsion, and the load they must balance.
struct Balance {
    /// Each cone edge: its pad, its push along the pad's closing direction, its column.
    edges: Vec<(usize, f64, [f64; 6])>,
    /// Each pad's torsion about its closing axis, one way (the other is its negation).
    torsion: [[f64; 6]; 2],
    /// Minus the unit load: sum f = -load, sum r x f + torsion = 0 (the load acts at the centre).
    target: [f64; 6],
}

impl Balance {
    /// The rows for `contacts` closing along `closing` (unit), the `unit` load at `centre`, with
    /// friction `mu`; `None` when a pad touches nothing.
    fn of(
        contacts: &[PadContact],
        closing: [Vector; 2],
        centre: Vector,
        unit: Vector,
        mu: f32,
    ) -> Option<Balance> {
        let mut edges = Vec::with_capacity(contacts.len() * CONE_EDGES);
        for c in contacts {
            let n = c.normal.normalize_or_zero();
            if n == Vector::ZERO || c.pad > 1 {
                continue;
            }
            let (t1, t2) = n.any_orthonormal_pair();
            let arm = c.point - centre;
            let d = closing[c.pad];
            for k in 0..CONE_EDGES {
                let a = k as f32 / CONE_EDGES as f32 * std::f32::consts::TAU;
                // An edge of the inscribed pyramid; its normal component is 1, so the weights
                // sum to the normal force.
                let e = n + (t1 * a.cos() + t2 * a.sin()) * mu;
                let torque = arm.cross(e) / SCALE;
                let column = [e.x, e.y, e.z, torque.x, torque.y, torque.z].map(|x| x as f64);
                edges.push((c.pad, e.dot(d) as f64, column));
            }
        }
        if (0..2).any(|pad| !edges.iter().any(|e| e.0 == pad)) {
            return None;
        }
        let torsion = closing.map(|axis| {
            let torque = axis * (1.0 / SCALE);
            [0.0, 0.0, 0.0, torque.x, torque.y, torque.z].map(|x| x as f64)
        });
        let target = [-unit.x, -unit.y, -unit.z, 0.0, 0.0, 0.0].map(|x| x as f64);
        Some(Balance {
            edges,
            torsion,
            target,
        })
    }

    /// Every column with the torsions either way, and no bound on them: what [`cannot_balance`]
    /// is given.
    fn relaxed(&self) -> Vec<[f64; 6]> {
        let mut columns: Vec<[f64; 6]> = self.edges.iter().map(|e| e.2).collect();
        for t in self.torsion {
            columns.extend([t, t.map(|x| -x)]);
        }
        columns
    }
}

/// How far (newtons per newton of load) the load must lie from every balance the contacts can
/// make before [`cannot_balance`] calls it proved: far above the simplex's tolerances, so the
/// linear program would find no balance either.
const PROVED_GAP: f64 = 1e-3;

/// Whether no non-negative weights of `columns` sum to `target` (a Farkas certificate): the
/// residual `r` of the non-negative least-squares fit (Lawson and Hanson 1974) is at least
/// [`PROVED_GAP`] and no column has a positive component along it, so every non-negative
/// combination stays at least |r| from the target. `false` when a balance may exist or the fit
/// does not settle (the linear program then decides).
pub fn cannot_balance(columns: &[[f64; 6]], target: &[f64; 6]) -> bool {
    let finite = |c: &[f64; 6]| c.iter().all(|x| x.is_finite());
    if columns.is_empty() || !finite(target) || !columns.iter().all(finite) {
        return false;
    }
    let dot = |a: &[f64; 6], b: &[f64; 6]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let norm = |a: &[f64; 6]| dot(a, a).sqrt();
    let n = columns.len();
    let norms: Vec<f64> = columns
        .iter()
        .map(|c| norm(c).max(f64::MIN_POSITIVE))
        .collect();
    let mut x = vec![0.0f64; n];
    let mut passive = vec![false; n];
    let residual = |x: &[f64]| {
        let mut r = *target;
        for (c, w) in columns.iter().zip(x) {
            for (ri, ci) in r.iter_mut().zip(c) {
                *ri -= w * ci;
            }
        }
        r
    };
    let b = nalgebra::DVector::from_column_slice(target);
    for _ in 0..3 * n {
        let r = residual(&x);
        let gap = norm(&r);
        if gap < PROVED_GAP {
            return false;
        }
        // The column that most reduces the residual, among those not in use.
        let gain: Vec<f64> = (0..n).map(|j| dot(&columns[j], &r) / norms[j]).collect();
        let Some(t) = (0..n)
            .filter(|j| !passive[*j])
            .max_by(|a, b| gain[*a].total_cmp(&gain[*b]))
        else {
            return false;
        };
        if gain[t] <= 1e-9 * gap {
            // No column leads towards the target: the fit has settled, r is the certificate.
            return gain.iter().all(|g| *g <= 1e-9 * gap);
        }
        passive[t] = true;
        let mut settled = false;
        for _ in 0..2 * n {
            let used: Vec<usize> = (0..n).filter(|j| passive[*j]).collect();
            let a = nalgebra::DMatrix::from_fn(6, used.len(), |i, k| columns[used[k]][i]);
            let Ok(z) = a.svd(true, true).solve(&b, 1e-12) else {
                return false;
            };
            if z.iter().all(|v| *v > 0.0) {
                for (k, j) in used.iter().enumerate() {
                    x[*j] = z[k];
                }
                settled = true;
                break;
            }
            // Step towards the fit until a weight reaches zero, and drop those at zero.
            let alpha = used
                .iter()
                .enumerate()
                .filter(|(k, _)| z[*k] <= 0.0)
                .map(|(k, j)| x[*j] / (x[*j] - z[k]))
                .fold(f64::INFINITY, f64::min);
            for (k, j) in used.iter().enumerate() {
                x[*j] += alpha * (z[k] - x[*j]);
                if x[*j] <= 1e-15 {
                    x[*j] = 0.0;
                    passive[*j] = false;
                }
            }
        }
        if !settled {
            return false;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pad(pad: usize, x: f32, y: f32, z: f32, normal: Vector) -> PadContact {
        PadContact {
            pad,
            point: Vector::new(x, y, z),
            normal,
        }
    }

    /// A box 6 cm across held on two opposite faces by square patches, closing along y.
    fn box_grip(dx: f32, dz: f32) -> Vec<PadContact> {
        let mut out = Vec::new();
        for (p, y, n) in [(0, -0.03, Vector::Y), (1, 0.03, -Vector::Y)] {
            for (u, w) in [(-0.01, -0.01), (0.01, -0.01), (-0.01, 0.01), (0.01, 0.01)] {
                out.push(pad(p, dx + u, y, dz + w, n));
            }
        }
        out
    }

    #[test]
    fn a_centred_box_needs_half_its_weight_over_mu_and_more_off_centre() {
        let closing = [Vector::Y, -Vector::Y];
        let w = Vector::new(0.0, 0.0, -1.0);
        // Centred: two pads' friction carries the weight: 2 mu N >= W, N = W / (2 mu) = 1 N;
        // the inscribed pyramid of 8 edges reaches cos(22.5 deg) of the cone.
        let centred = grip_needed(&box_grip(0.0, 0.0), closing, Vector::ZERO, w, FRICTION).unwrap();
        let exact = 1.0 / (2.0 * FRICTION);
        assert!(
            centred >= exact * 0.999
                && centred <= exact / (std::f32::consts::PI / 8.0).cos() + 1e-3,
            "{centred}"
        );
        // Held 5 cm to the side of the centre of mass: the torque about the closing axis needs
        // far more grip.
        let off = grip_needed(&box_grip(0.05, 0.0), closing, Vector::ZERO, w, FRICTION).unwrap();
        assert!(off > 2.0 * centred, "{off} against {centred}");
        // Linear in the load.
        let twice = grip_needed(
            &box_grip(0.0, 0.0),
            closing,
            Vector::ZERO,
            w * 2.0,
            FRICTION,
        )
        .unwrap();
        assert!((twice - 2.0 * centred).abs() < 1e-3 * twice);
    }

    #[test]
    fn contacts_that_do_not_oppose_or_one_pad_alone_hold_nothing() {
        let closing = [Vector::Y, -Vector::Y];
        let w = Vector::new(0.0, 0.0, -1.0);
        let one_pad: Vec<_> = box_grip(0.0, 0.0)
            .into_iter()
            .filter(|c| c.pad == 0)
            .collect();
        assert_eq!(
            grip_needed(&one_pad, closing, Vector::ZERO, w, FRICTION),
            None
        );
        // Both pads push on surfaces that face up (a rim pinched from its inside and outside
        // tilted 80 degrees off the closing axis): the pads can only push the object down.
        let t = 80f32.to_radians();
        let up_left = Vector::new(0.0, t.cos(), -t.sin());
        let up_right = Vector::new(0.0, -t.cos(), -t.sin());
        let c = vec![
            pad(0, 0.0, -0.01, 0.0, up_left),
            pad(0, 0.005, -0.01, 0.0, up_left),
            pad(1, 0.0, 0.01, 0.0, up_right),
            pad(1, 0.005, 0.01, 0.0, up_right),
        ];
        assert_eq!(grip_needed(&c, closing, Vector::ZERO, w, FRICTION), None);
        // Tilted the other way (a wedge narrowing upwards), the pads hold it cheaply.
        let under = c
            .iter()
            .map(|c| PadContact {
                normal: Vector::new(c.normal.x, c.normal.y, -c.normal.z),
                ..*c
            })
            .collect::<Vec<_>>();
        assert!(grip_needed(&under, closing, Vector::ZERO, w, FRICTION).is_some());
        assert_eq!(grip_needed(&[], closing, Vector::ZERO, w, FRICTION), None);
        assert_eq!(
            grip_needed(
                &box_grip(0.0, 0.0),
                closing,
                Vector::ZERO,
                Vector::ZERO,
                FRICTION
            ),
            None
        );
    }

    #[test]
    fn a_patch_keeps_its_corners_and_middle() {
        let mut grid = Vec::new();
        for u in 0..5 {
            for v in 0..7 {
                grid.push((u as f32, v as f32));
            }
        }
        let keep = patch_extremes(&grid, 5);
        let kept: Vec<(f32, f32)> = keep.iter().map(|k| grid[*k]).collect();
        for corner in [(0.0, 0.0), (4.0, 0.0), (0.0, 6.0), (4.0, 6.0), (2.0, 3.0)] {
            assert!(kept.contains(&corner), "{corner:?} in {kept:?}");
        }
        assert!(keep.len() == 5 && keep.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(patch_extremes(&[(1.0, 1.0)], 9), vec![0]);
        assert!(patch_extremes(&[], 9).is_empty());
    }

    #[test]
    fn the_proof_that_nothing_balances_agrees_with_the_linear_program() {
        use rand::{Rng, SeedableRng};
        // A cone of columns below the horizontal cannot make an upward force; one with a column
        // on each side of straight up can.
        let up = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let down = [
            [1.0, 0.0, -0.1, 0.0, 0.0, 0.0],
            [-1.0, 0.2, -0.3, 0.0, 0.0, 0.0],
        ];
        assert!(cannot_balance(&down, &up));
        let around = [
            [1.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            [-1.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        ];
        assert!(!cannot_balance(&around, &up));
        assert!(!cannot_balance(&[], &up));
        assert!(!cannot_balance(&[[f64::NAN; 6]], &up));
        // Two pads closing on patches at random spacings (down to a thin wall pinched from both
        // sides at different heights), normals tilted off the closing axis, the load anywhere
        // near: the answer is the same with and without the proof, value for value, and the
        // proof settles most of those that hold nothing.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut none, mut proved) = (0, 0);
        for case in 0..1500 {
            let yaw = rng.random_range(0.0..std::f32::consts::TAU);
            let d = Vector::new(yaw.cos(), yaw.sin(), rng.random_range(-0.3..0.3)).normalize();
            let across = d.cross(Vector::Z).normalize();
            let width = if case % 3 == 0 {
                rng.random_range(0.0..0.002)
            } else {
                rng.random_range(0.0..0.08)
            };
            let mut contacts = Vec::new();
            for (pad, side) in [(0usize, -1.0f32), (1, 1.0)] {
                let height = rng.random_range(-0.02..0.02);
                let tilt = Vector::new(
                    rng.random_range(-0.8..0.8),
                    rng.random_range(-0.8..0.8),
                    rng.random_range(-0.8..0.8),
                );
                let normal = (-d * side + tilt).normalize();
                for _ in 0..rng.random_range(1..=5) {
                    let point = d * (side * width / 2.0)
                        + across * rng.random_range(-0.01..0.01)
                        + Vector::Z * (height + rng.random_range(-0.01..0.01));
                    contacts.push(PadContact { pad, point, normal });
                }
            }
            let centre = Vector::new(
                rng.random_range(-0.06..0.06),
                rng.random_range(-0.06..0.06),
                rng.random_range(-0.06..0.06),
            );
            let args = (&contacts[..], [d, -d], centre, Vector::new(0.0, 0.0, -1.0));
            let with = grip_needed_proving(args.0, args.1, args.2, args.3, 0.4, true);
            let without = grip_needed_proving(args.0, args.1, args.2, args.3, 0.4, false);
            assert_eq!(with, without, "case {case}");
            if without.is_none() {
                none += 1;
                let b = Balance::of(&contacts, [d, -d], centre, Vector::new(0.0, 0.0, -1.0), 0.4)
                    .expect("both pads touch");
                proved += cannot_balance(&b.relaxed(), &b.target) as usize;
            }
        }
        assert!(none > 100 && proved * 2 > none, "{proved} of {none} proved");
    }

    #[test]
    fn one_point_per_pad_resists_twist_only_by_torsion() {
        // A sphere held at two points on a horizontal closing axis, the load 2 cm to the side
        // along x: the twist about the closing axis is held by soft-finger torsion alone.
        let closing = [Vector::Y, -Vector::Y];
        let w = Vector::new(0.0, 0.0, -1.0);
        let c = vec![
            pad(0, 0.0, -0.03, 0.0, Vector::Y),
            pad(1, 0.0, 0.03, 0.0, -Vector::Y),
        ];
        let centred = grip_needed(&c, closing, Vector::ZERO, w, FRICTION).unwrap();
        let off = grip_needed(&c, closing, Vector::new(0.02, 0.0, 0.0), w, FRICTION).unwrap();
        // Torque 0.02 N m per newton of weight from two contacts of TORSION_ARM each.
        let by_torsion = 0.02 / (2.0 * TORSION_ARM);
        assert!(off >= by_torsion * 0.999, "{off} < {by_torsion}");
        assert!(off > 10.0 * centred);
    }
}
