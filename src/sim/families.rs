//! Object families beyond the 90 built-in objects: for each class, procedural families of other
//! proportions and parts (squat cans, bottles with shoulders and caps, handle-less tumblers,
//! cubes and cartons, knives and forks, coasters and trays, mugs with round handles or flared
//! bodies, deep and shallow bowls), each object drawn from its family's ranges with a fixed
//! seed so ids name the same shapes everywhere.
//!
//! One family per class is **held out** ([`HELD_OUT`]): never in a training set, drawn only by
//! `--objects held-out`, so its class accuracy predicts how the model meets a user's own objects.
//! [`ObjectSet`] is the `--objects` choice between the sets.

use std::{f32::consts::FRAC_PI_2, sync::Arc};

use parry3d::math::{Pose, Rotation, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::objects::{ObjectModel, builtin_catalog, cuboid, cylinder, lathe, sphere};

/// Objects drawn per family.
pub const PER_FAMILY: usize = 8;

/// The families: (name, class, whether held out).
pub const FAMILIES: [(&str, &str, bool); 17] = [
    ("cube", "box", false),
    ("carton", "box", true),
    ("can", "vertical_cylinder", false),
    ("tumbler", "vertical_cylinder", false),
    ("bottle", "vertical_cylinder", true),
    ("lying_can", "horizontal_cylinder", false),
    ("lying_bottle", "horizontal_cylinder", true),
    ("ball", "sphere", false),
    ("fruit", "sphere", true),
    ("knife", "cutlery", false),
    ("fork", "cutlery", true),
    ("coaster", "flat", false),
    ("tray", "flat", true),
    ("round_handle_mug", "mug", false),
    ("tapered_mug", "mug", true),
    ("shallow_bowl", "bowl", false),
    ("deep_bowl", "bowl", true),
];

/// The held-out families' names.
pub const HELD_OUT: [&str; 8] = [
    "carton",
    "bottle",
    "lying_bottle",
    "fruit",
    "fork",
    "tray",
    "tapered_mug",
    "deep_bowl",
];

/// A bottle's solid profile: body, shoulder, neck and cap.
fn bottle_profile(rng: &mut impl Rng) -> Vec<(f32, f32)> {
    let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
    let (r, body) = (u(0.025, 0.038), u(0.1, 0.17));
    let (neck_r, shoulder) = (u(0.011, 0.016), u(0.025, 0.045));
    let (neck, cap_r, cap) = (u(0.015, 0.03), u(0.013, 0.018), u(0.012, 0.02));
    let cap_r = cap_r.max(neck_r + 0.001);
    let (z1, z2) = (body, body + shoulder);
    let z3 = z2 + neck;
    vec![
        (0.0, 0.0),
        (r, 0.0),
        (r, z1),
        (neck_r, z2),
        (neck_r, z3),
        (cap_r, z3),
        (cap_r, z3 + cap),
        (0.0, z3 + cap),
    ]
}

/// An open vessel's profile: bottom radius `r0`, top radius `r1`, height `h`, wall `t`.
fn vessel(r0: f32, r1: f32, h: f32, t: f32) -> Vec<(f32, f32)> {
    let inner = |r: f32| (r - t).max(0.002);
    vec![
        (0.0, 0.0),
        (r0, 0.0),
        (r1, h),
        (inner(r1), h),
        (inner(r0), t),
        (0.0, t),
    ]
}

/// A bowl's profile with a foot of `foot` times its radius and a curved wall.
fn bowl_profile(r: f32, h: f32, foot: f32) -> Vec<(f32, f32)> {
    let t = 0.005;
    let n = 8;
    let wall = |k: usize, inset: f32, lift: f32| {
        let a = k as f32 / n as f32 * FRAC_PI_2;
        (
            (r * foot + r * (1.0 - foot) * a.sin() - inset).max(0.001),
            h * (1.0 - a.cos()) + lift,
        )
    };
    let mut p = vec![(0.0, 0.0)];
    p.extend((0..=n).map(|k| wall(k, 0.0, 0.0)));
    p.extend((0..=n).rev().map(|k| wall(k, t, t)));
    p.push((0.0, t));
    p
}

/// Lays an upright mesh of height `l` on its side: the axis along x, resting on z = 0.
fn lying(mesh: super::objects::Mesh, r: f32, l: f32) -> super::objects::Mesh {
    let pose = Pose::from_parts(
        Vector::new(0.0, 0.0, r),
        Rotation::from_rotation_y(FRAC_PI_2),
    ) * Pose::from_translation(Vector::new(0.0, 0.0, -l / 2.0));
    mesh.transformed(&pose)
}

/// A mug: `body` (a vessel profile with its top radius `r` and height `h`) and a handle of
/// `segments` bars on a half circle of `reach` beside it, centred at `height`.
fn mug(body: Vec<(f32, f32)>, r: f32, reach: f32, height: f32, span: f32) -> super::objects::Mesh {
    let ht = 0.009;
    let mut m = lathe(&body, 32);
    let segments = 5;
    let point = |k: usize| {
        let a = -FRAC_PI_2 + k as f32 / segments as f32 * std::f32::consts::PI;
        Vector::new(
            r - 0.003 + reach * a.cos(),
            0.0,
            height + span / 2.0 * a.sin(),
        )
    };
    for k in 0..segments {
        let (a, b) = (point(k), point(k + 1));
        let mid = (a + b) / 2.0;
        let d = b - a;
        let len = d.length() + ht;
        // A bar along x, turned in the x-z plane onto the segment.
        let turn = Rotation::from_rotation_y(-d.z.atan2(d.x));
        let bar = cuboid(len, ht, ht).transformed(&Pose::from_translation(Vector::new(
            0.0,
            0.0,
            -ht / 2.0,
        )));
        m = m.merge(bar.transformed(&Pose::from_parts(mid, turn)));
    }
    m
}

fn family_mesh(family: &str, rng: &mut impl Rng) -> super::objects::Mesh {
    match family {
        "cube" => {
            let s = rng.random_range(0.035..0.065);
            let mut j = || s * rng.random_range(0.9..1.1);
            cuboid(j(), j(), j())
        }
        "carton" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            cuboid(u(0.035, 0.065), u(0.06, 0.1), u(0.15, 0.22))
        }
        "can" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            cylinder(u(0.026, 0.042), u(0.055, 0.12))
        }
        "tumbler" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (r0, h) = (u(0.022, 0.03), u(0.08, 0.14));
            lathe(&vessel(r0, r0 + u(0.003, 0.008), h, 0.004), 32)
        }
        "bottle" => lathe(&bottle_profile(rng), 32),
        "lying_can" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (r, l) = (u(0.026, 0.035), u(0.08, 0.12));
            lying(cylinder(r, l), r, l)
        }
        "lying_bottle" => {
            let p = bottle_profile(rng);
            let r = p[1].0;
            let l = p.last().expect("a profile").1;
            lying(lathe(&p, 32), r, l)
        }
        "ball" => sphere(rng.random_range(0.018..0.038)),
        "fruit" => {
            let r = rng.random_range(0.026..0.034);
            let mut m = sphere(r);
            let (sx, sy, sz) = (
                rng.random_range(0.9..1.1),
                rng.random_range(0.9..1.1),
                rng.random_range(0.85..1.15),
            );
            for v in &mut m.vertices {
                *v = Vector::new(v.x * sx, v.y * sy, v.z * sz);
            }
            m
        }
        "knife" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (hl, bl) = (u(0.08, 0.11), u(0.09, 0.12));
            let handle = cuboid(hl, u(0.014, 0.02), u(0.008, 0.012))
                .transformed(&Pose::from_translation(Vector::new(-hl / 2.0, 0.0, 0.0)));
            let blade = cuboid(bl, u(0.016, 0.024), 0.003)
                .transformed(&Pose::from_translation(Vector::new(bl / 2.0, 0.0, 0.0)));
            handle.merge(blade)
        }
        "fork" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (hl, t) = (u(0.1, 0.13), u(0.004, 0.006));
            let handle = cuboid(hl, u(0.012, 0.016), t)
                .transformed(&Pose::from_translation(Vector::new(-hl / 2.0, 0.0, 0.0)));
            let (bl, bw) = (u(0.015, 0.02), u(0.022, 0.028));
            let mut m = handle.merge(
                cuboid(bl, bw, t).transformed(&Pose::from_translation(Vector::new(
                    bl / 2.0,
                    0.0,
                    0.0,
                ))),
            );
            let tine = u(0.03, 0.045);
            for k in 0..4 {
                let y = -bw / 2.0 + 0.0015 + k as f32 * (bw - 0.003) / 3.0;
                m = m.merge(cuboid(tine, 0.003, t).transformed(&Pose::from_translation(
                    Vector::new(bl + tine / 2.0 - 0.001, y, 0.0),
                )));
            }
            m
        }
        "coaster" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            cylinder(u(0.04, 0.055), u(0.005, 0.012))
        }
        "tray" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (x, y, h, t) = (u(0.18, 0.26), u(0.06, 0.075), u(0.015, 0.025), 0.005);
            let mut m = cuboid(x, y, t);
            for (dx, dy, sx, sy) in [
                (0.0, (y - t) / 2.0, x, t),
                (0.0, -(y - t) / 2.0, x, t),
                ((x - t) / 2.0, 0.0, t, y - 2.0 * t),
                (-(x - t) / 2.0, 0.0, t, y - 2.0 * t),
            ] {
                m = m.merge(
                    cuboid(sx, sy, h)
                        .transformed(&Pose::from_translation(Vector::new(dx, dy, 0.0))),
                );
            }
            m
        }
        "round_handle_mug" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (r, h) = (u(0.032, 0.045), u(0.07, 0.11));
            let (reach, span) = (u(0.018, 0.032), h * u(0.45, 0.7));
            let height = u(span / 2.0 + 0.01, h - span / 2.0 - 0.005);
            mug(vessel(r, r, h, 0.005), r, reach, height, span)
        }
        "tapered_mug" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            let (r0, h) = (u(0.028, 0.036), u(0.08, 0.11));
            let r1 = r0 + u(0.006, 0.014);
            let (reach, span) = (u(0.02, 0.03), h * u(0.5, 0.65));
            mug(
                vessel(r0, r1, h, 0.005),
                (r0 + r1) / 2.0,
                reach,
                h / 2.0 + 0.005,
                span,
            )
        }
        "shallow_bowl" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            lathe(
                &bowl_profile(u(0.075, 0.1), u(0.03, 0.045), u(0.35, 0.5)),
                32,
            )
        }
        "deep_bowl" => {
            let mut u = |lo: f32, hi: f32| rng.random_range(lo..hi);
            lathe(
                &bowl_profile(u(0.055, 0.075), u(0.06, 0.085), u(0.35, 0.5)),
                32,
            )
        }
        other => unreachable!("unknown family {other}"),
    }
}

/// Every family's objects, [`PER_FAMILY`] each, ids `FAMILY_NN`; the same every time.
pub fn family_catalog(held_out: bool) -> Vec<Arc<ObjectModel>> {
    let mut out = Vec::new();
    for (n, (family, class, out_of_training)) in FAMILIES.iter().enumerate() {
        if *out_of_training != held_out {
            continue;
        }
        // A stream per family, so adding a family changes no other's shapes.
        let mut rng = ChaCha8Rng::seed_from_u64(0x6661_6d69_6c79 ^ ((n as u64 + 1) << 20));
        for k in 0..PER_FAMILY {
            out.push(Arc::new(ObjectModel::new(
                format!("{family}_{:02}", k + 1),
                class.to_string(),
                family_mesh(family, &mut rng),
                format!("family {family}"),
            )));
        }
    }
    out
}

/// Which objects a dataset, a trial or an evaluation draws from (`--objects`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObjectSet {
    /// The 90 built-in objects, the only ones before 2026-12-17.
    Builtin,
    /// The built-in objects and the training families (162 in all): what models train on.
    Extended,
    /// The held-out families only (64 objects): never trained on.
    HeldOut,
}

impl ObjectSet {
    pub fn objects(self) -> Vec<Arc<ObjectModel>> {
        match self {
            ObjectSet::Builtin => builtin_catalog(),
            ObjectSet::Extended => {
                let mut all = builtin_catalog();
                all.extend(family_catalog(false));
                all
            }
            ObjectSet::HeldOut => family_catalog(true),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ObjectSet::Builtin => "builtin",
            ObjectSet::Extended => "extended",
            ObjectSet::HeldOut => "held-out",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{classes::CLASSES, sim::objects::SolidObject};

    #[test]
    fn every_family_object_is_a_closed_solid_of_graspable_size() {
        for held_out in [false, true] {
            for o in family_catalog(held_out) {
                assert_eq!(o.mesh.open_edges(), 0, "{}", o.id);
                assert!(
                    o.mesh.signed_volume() > 1e-6,
                    "{}: {}",
                    o.id,
                    o.mesh.signed_volume()
                );
                let (lo, hi) = o.mesh.bounds();
                let size = hi - lo;
                assert!(lo.z.abs() < 1e-4, "{} rests on z = 0: {}", o.id, lo.z);
                assert!(
                    size.max_element() < 0.3 && size.min_element() > 0.002,
                    "{}: {size:?}",
                    o.id
                );
                // Something the 80 mm gripper can close across (mugs, bowls and trays are
                // taken by a wall or a rim).
                if !["mug", "bowl", "flat"].contains(&o.class.as_str()) {
                    assert!(size.x.min(size.y).min(size.z) < 0.08, "{}: {size:?}", o.id);
                }
                SolidObject::new(Arc::clone(&o)).unwrap();
                assert!(
                    o.mass() > 0.005 && o.mass() < 1.5,
                    "{}: {} kg",
                    o.id,
                    o.mass()
                );
            }
        }
    }

    #[test]
    fn every_class_has_a_held_out_family_and_new_training_ones() {
        let train = family_catalog(false);
        let held = family_catalog(true);
        for class in CLASSES {
            assert!(held.iter().any(|o| o.class == class), "{class}");
            assert!(train.iter().any(|o| o.class == class), "{class}");
        }
        assert_eq!(held.len(), HELD_OUT.len() * PER_FAMILY);
        for o in &held {
            assert!(HELD_OUT.iter().any(|f| o.id.starts_with(f)), "{}", o.id);
        }
        assert!(
            ObjectSet::Extended
                .objects()
                .iter()
                .all(|o| !HELD_OUT.iter().any(|f| o.source == format!("family {f}")))
        );
        assert_eq!(ObjectSet::Extended.objects().len(), 90 + train.len());
        // The same shapes every time.
        let again = family_catalog(true);
        assert!(
            held.iter()
                .zip(&again)
                .all(|(a, b)| a.mesh.vertices == b.mesh.vertices)
        );
    }
}
