//! The execution test: the one meaning of grasp success in the simulator, the dataset's labels,
//! `evaluate` and the model card (`docs/simulation.md#the-execution-test`). Only this module sees
//! the true meshes a grasp meets; planners see what the camera saw (`grasp::observed`).
//!
//! (1) The approach from [`APPROACH_BACK`] back along the approach axis to the grasp pose is
//! free of collision with the table and every object ([`approach_clear`]); (2) each finger closes
//! from the planned opening until it touches the target (the object is pushed to the centre); a
//! finger that reaches the centre plane touched nothing, and a finger whose sweep meets another
//! object pushes into it and fails; (3) each pad touches the target on a patch: the surface its
//! rays meet within [`PATCH_DEPTH`] of the nearest hit ([`pad_patches`]); (4) the grip those
//! patches need to hold the object's weight times [`LIFT_FACTOR`] at its centre of mass, with
//! Coulomb friction cones and soft-finger torsion at each patch point ([`wrench::grip_needed`]),
//! is within the gripper's rated force ([`Gripper::force_n`]): then the object is held through
//! the lift ([`execute`]). (5) When the patches cannot hold it, the object turns on the table in
//! the squeeze the way the pads' pushes turn it, until they stop turning it (at most
//! [`SETTLE_MAX`]), and the patches where it stopped are weighed again ([`settle`]): a mug
//! pinched a little off radial turns until the pinch is radial. The execution's `capacity` says
//! how many times its weight the grasp holds at the rated force.

use parry3d::{
    math::{Pose, Vector},
    query::{self, PointQuery, Ray, RayCast},
    shape::Cuboid,
};

use super::scene::Scene;
use crate::{
    grasp::{
        gripper::{APPROACH_BACK, FRICTION, Grasp, Gripper, corner},
        wrench::{self, GRAVITY, LIFT_FACTOR, PATCH_DEPTH, PadContact},
    },
    log::Outcome,
};

/// Rays of a pad's contact patch ([`pad_patches`]): across its width, along its length.
pub const PAD_RAYS: (usize, usize) = (5, 21);

/// Whether a box at `world` touches object `k` of the scene.
pub fn box_touches(scene: &Scene, k: usize, world: &Pose, cuboid: &Cuboid) -> bool {
    let o = &scene.objects[k];
    query::intersection_test(world, cuboid, &o.pose, &o.solid.shape)
        .map_or(true, |r| r.intersecting)
        || o.solid.shape.contains_point(&o.pose, world.translation)
}

/// Whether the gripper at `pose` with opening `width` touches the table (z < 0) or any object
/// in the scene other than those in `ignore`.
pub fn collides(g: &Gripper, scene: &Scene, pose: &Pose, width: f32, ignore: &[usize]) -> bool {
    for (local, cuboid) in g.boxes(width) {
        let world = *pose * local;
        if (0..8).any(|i| world.transform_point(corner(cuboid.half_extents, i)).z < 0.0) {
            return true;
        }
        if (0..scene.objects.len())
            .any(|k| !ignore.contains(&k) && box_touches(scene, k, &world, &cuboid))
        {
            return true;
        }
    }
    false
}

/// What happened when a grasp was executed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Execution {
    pub outcome: Outcome,
    /// Opening when the fingers stopped (metres).
    pub contact_width: f32,
    pub reason: &'static str,
    /// How many times the object's weight the pads' patches hold at the gripper's rated force
    /// (held when at least [`LIFT_FACTOR`]); 0 when the grasp failed before the patches were
    /// tested or no grip holds the object.
    pub capacity: f32,
    /// The grip the lift needs (newtons: the weight times [`LIFT_FACTOR`]), when some grip holds.
    pub grip_n: Option<f32>,
}

/// The reason of a grasp whose patches no grip can make hold the object's weight.
pub const NO_GRIP: &str = "no grip holds the object (the contacts do not oppose)";

impl Execution {
    /// Whether the grasp reached the wrench stage: its patches were weighed (it held, slipped,
    /// or no grip holds it).
    pub fn weighed(&self) -> bool {
        self.grip_n.is_some() || self.reason == NO_GRIP
    }
}

/// Whether the straight approach from [`APPROACH_BACK`] back along the approach axis to the grasp
/// pose is free of collision with the table and every object.
pub fn approach_clear(g: &Gripper, scene: &Scene, grasp: &Grasp) -> bool {
    let pose = grasp.pose();
    let approach = grasp.approach();
    (0..=10).all(|k| {
        let back = Pose::from_parts(
            pose.translation - approach * (APPROACH_BACK * k as f32 / 10.0),
            pose.rotation,
        );
        !collides(g, scene, &back, grasp.width, &[])
    })
}

/// Points of a pad's patch the wrench test uses ([`wrench::patch_extremes`]): its four corners
/// and the point nearest its middle. The corners bound the torques a flat patch resists; on a
/// curved one, the points between them differ a little in normal, which this leaves out (a
/// patch of 9 points needed about twice the time and held the same grasps in `simulate`).
pub const PATCH_POINTS: usize = 5;

/// The contact patches of the pads stopped `offsets` from the centre plane (left, right), on
/// object `target`: for each pad, rays along the closing axis from a grid over the pad
/// ([`PAD_RAYS`]) that meet the object facing the pad, within [`PATCH_DEPTH`] of the nearest such
/// hit, thinned to [`PATCH_POINTS`]. The normal is the surface's inward one: the direction the pad
/// pushes.
pub fn pad_patches(
    g: &Gripper,
    scene: &Scene,
    target: usize,
    grasp: &Grasp,
    offsets: [f32; 2],
) -> Vec<PadContact> {
    let o = &scene.objects[target];
    let pose = grasp.pose();
    let closing = grasp.closing();
    let x_axis = grasp.rotation * Vector::X;
    let approach = grasp.approach();
    let (across, along) = PAD_RAYS;
    let mut out = Vec::new();
    for (i, side) in [-1.0f32, 1.0].into_iter().enumerate() {
        // (distance along the ray, across, along, point, inward normal)
        let mut hits: Vec<(f32, f32, f32, Vector, Vector)> = Vec::new();
        for u in 0..across {
            for v in 0..along {
                let fu = (u as f32 / (across - 1) as f32 - 0.5) * 0.9 * g.finger_width;
                let fv = (v as f32 / (along - 1) as f32 - 0.5) * 0.96 * g.finger_depth;
                let start = pose.translation
                    + closing * (side * (offsets[i] + 0.002))
                    + x_axis * fu
                    + approach * fv;
                let ray = Ray::new(start, closing * -side);
                if let Some(hit) = o
                    .solid
                    .shape
                    .cast_ray_and_get_normal(&o.pose, &ray, 0.005, true)
                    && hit.normal.dot(closing * side) > 1e-3
                {
                    let inward = -hit.normal.normalize();
                    hits.push((
                        hit.time_of_impact,
                        fu,
                        fv,
                        ray.point_at(hit.time_of_impact),
                        inward,
                    ));
                }
            }
        }
        let Some(nearest) = hits.iter().map(|h| h.0).reduce(f32::min) else {
            continue;
        };
        hits.retain(|h| h.0 <= nearest + PATCH_DEPTH);
        let coords: Vec<(f32, f32)> = hits.iter().map(|h| (h.1, h.2)).collect();
        let keep = wrench::patch_extremes(&coords, PATCH_POINTS);
        out.extend(keep.into_iter().map(|k| PadContact {
            pad: i,
            point: hits[k].3,
            normal: hits[k].4,
        }));
    }
    out
}

/// Executes a grasp on `target` in `scene` (see the module doc for the test).
pub fn execute(g: &Gripper, scene: &Scene, target: usize, grasp: &Grasp) -> Execution {
    let pose = grasp.pose();
    let fail = |contact_width: f32, reason| Execution {
        outcome: Outcome::Failure,
        contact_width,
        reason,
        capacity: 0.0,
        grip_n: None,
    };
    if !approach_clear(g, scene, grasp) {
        return fail(grasp.width, "approach collides");
    }
    let offsets = close_on(g, scene, target, grasp);
    let contact = offsets[0] + offsets[1];
    if offsets.iter().all(|a| *a <= 0.0) {
        return fail(0.0, "closed on nothing");
    }
    if offsets.iter().any(|a| *a <= 0.0) {
        return fail(contact, "one finger does not touch the object");
    }
    // The fingers' sweeps, from the opening to where they stopped, against every other object.
    for (i, side) in [-1.0f32, 1.0].into_iter().enumerate() {
        let (open, stop) = (grasp.width / 2.0, offsets[i]);
        let (local, cuboid) = g.finger(side, (open + stop) / 2.0);
        let swept = Cuboid::new(cuboid.half_extents + Vector::new(0.0, (open - stop) / 2.0, 0.0));
        let world = pose * local;
        if (0..scene.objects.len()).any(|k| k != target && box_touches(scene, k, &world, &swept)) {
            return fail(contact, "a finger closes on another object");
        }
    }
    // The pads' patches against the object's weight at its centre of mass; when they cannot
    // hold it, the object turned in the squeeze until they do or it stops turning.
    let o = &scene.objects[target];
    let weight = o.solid.mass * GRAVITY;
    let patches = pad_patches(g, scene, target, grasp, offsets);
    let mut per_newton = weigh(scene, target, grasp, &patches);
    if per_newton.is_none_or(|p| !holds(g, p, weight))
        && let Some(settled) = settle(g, scene, target, grasp, offsets, &patches)
    {
        per_newton = Some(settled);
    }
    let Some(per_newton) = per_newton else {
        return fail(contact, NO_GRIP);
    };
    let grip = lift_grip(per_newton, weight);
    let held = holds(g, per_newton, weight);
    Execution {
        outcome: if held {
            Outcome::Success
        } else {
            Outcome::Failure
        },
        contact_width: contact,
        reason: if held {
            "held"
        } else {
            "slips: the lift needs more grip than the gripper has"
        },
        capacity: g.force_n / (per_newton * weight).max(f32::MIN_POSITIVE),
        grip_n: Some(grip),
    }
}

/// Each finger closed from the opening until it touches `target` (the object is pushed to the
/// centre, or the gripper complies), in 1 mm steps: the pads' distances from the centre plane
/// (left, right), 0 for a finger that reached the centre plane.
fn close_on(g: &Gripper, scene: &Scene, target: usize, grasp: &Grasp) -> [f32; 2] {
    close_from(g, scene, target, grasp, [grasp.width / 2.0; 2])
}

/// [`close_on`], each finger starting at `from` (its distance from the centre plane) where it
/// does not touch the target there, else from the opening: `settle` starts the fingers a little
/// outside where they stopped before a small turn.
fn close_from(
    g: &Gripper,
    scene: &Scene,
    target: usize,
    grasp: &Grasp,
    from: [f32; 2],
) -> [f32; 2] {
    let pose = grasp.pose();
    let open = grasp.width / 2.0;
    let mut offsets = [0.0f32; 2];
    for (i, side) in [-1.0f32, 1.0].into_iter().enumerate() {
        let touches = |a: f32| {
            let (local, cuboid) = g.finger(side, a);
            box_touches(scene, target, &(pose * local), &cuboid)
        };
        let mut a = from[i].min(open);
        if a < open && touches(a) {
            a = open;
        }
        while a > 0.0 && !touches(a) {
            a -= 0.001;
        }
        offsets[i] = if a <= 0.0 { 0.0 } else { (a + 0.001).min(open) };
    }
    offsets
}

/// The grip per newton of load that the pads' `patches` need to hold the target's weight at its
/// centre of mass ([`wrench::grip_needed`]); `None` when no grip holds it.
fn weigh(scene: &Scene, target: usize, grasp: &Grasp, patches: &[PadContact]) -> Option<f32> {
    let o = &scene.objects[target];
    let centre = o.pose.transform_point(o.solid.centre_of_mass);
    let closing = grasp.closing();
    wrench::grip_needed(
        patches,
        [closing, -closing],
        centre,
        Vector::new(0.0, 0.0, -1.0),
        FRICTION,
    )
}

/// The torque of the pads' pushes about the vertical through `centre`: each pad pushes with the
/// same force, shared among its patch points, along their inward normals (per newton of grip).
pub fn yaw_torque(patches: &[PadContact], centre: Vector) -> f32 {
    let mut torque = 0.0;
    for pad in 0..2 {
        let n = patches.iter().filter(|c| c.pad == pad).count();
        for c in patches.iter().filter(|c| c.pad == pad) {
            torque += (c.point - centre).cross(c.normal).z / n as f32;
        }
    }
    torque
}

/// The most the object turns in the squeeze ([`settle`]), the turn of each step it is first
/// followed in, and the halvings of the step where the pushes' torque changes sign.
pub const SETTLE_MAX: f32 = 0.3;
pub const SETTLE_STEP: f32 = 0.1;
pub const SETTLE_HALVINGS: usize = 2;
/// How far outside where a finger stopped it starts closing again after a settling step
/// (metres): a step moves a pad's contact about a millimetre.
const SETTLE_SLACK: f32 = 0.004;

/// The object turned on the table about the vertical through the grasp's centre, the way the
/// pads' pushes turn it, until the pushes stop turning it (their torque about that vertical
/// changes sign) or it has turned [`SETTLE_MAX`]: a mug pinched a little off radial turns until
/// the pinch is radial. The object turning is the gripper turning the other way about the same
/// vertical (the weight, vertical, is the same either way). The turn is followed in steps of
/// [`SETTLE_STEP`]; where the torque changes sign, the step is halved [`SETTLE_HALVINGS`] times
/// about the change, and the patches at the two ends of the last half are weighed, the end of
/// smaller torque first. The grip per newton of load of the first that holds; `None` when
/// neither does, a finger stops touching, or the pushes do not turn the object.
pub fn settle(
    g: &Gripper,
    scene: &Scene,
    target: usize,
    grasp: &Grasp,
    offsets: [f32; 2],
    patches: &[PadContact],
) -> Option<f32> {
    let torque = yaw_torque(patches, grasp.position);
    let direction = torque.signum();
    if direction == 0.0 {
        return None;
    }
    // The object turned by `turn` (radians, the way it turns): the turned grasp, its patches and
    // the torque along the turn, or None when a finger then touches nothing.
    struct Turned {
        turn: f32,
        grasp: Grasp,
        offsets: [f32; 2],
        patches: Vec<PadContact>,
        torque: f32,
    }
    let at = |turn: f32, near: [f32; 2]| -> Option<Turned> {
        let grasp = Grasp {
            rotation: parry3d::math::Rotation::from_rotation_z(-direction * turn) * grasp.rotation,
            ..*grasp
        };
        let offsets = close_from(g, scene, target, &grasp, near.map(|a| a + SETTLE_SLACK));
        if offsets.iter().any(|a| *a <= 0.0) {
            return None;
        }
        let patches = pad_patches(g, scene, target, &grasp, offsets);
        let torque = yaw_torque(&patches, grasp.position) * direction;
        Some(Turned {
            turn,
            grasp,
            offsets,
            patches,
            torque,
        })
    };
    let start = Turned {
        turn: 0.0,
        grasp: *grasp,
        offsets,
        patches: patches.to_vec(),
        torque: torque.abs(),
    };
    let (mut before, mut after) = (start, None);
    let steps = (SETTLE_MAX / SETTLE_STEP).round() as usize;
    for k in 1..=steps {
        let t = at(SETTLE_STEP * k as f32, before.offsets)?;
        if t.torque <= 0.0 {
            after = Some(t);
            break;
        }
        before = t;
    }
    let mut ends = match after {
        None => vec![before],
        Some(mut after) => {
            for _ in 0..SETTLE_HALVINGS {
                let mid = at((before.turn + after.turn) / 2.0, before.offsets)?;
                if mid.torque <= 0.0 {
                    after = mid;
                } else {
                    before = mid;
                }
            }
            if before.torque.abs() < after.torque.abs() {
                vec![before, after]
            } else {
                vec![after, before]
            }
        }
    };
    // The start was weighed already.
    ends.retain(|t| t.turn > 0.0);
    let weight = scene.objects[target].solid.mass * GRAVITY;
    ends.iter()
        .filter_map(|t| weigh(scene, target, &t.grasp, &t.patches))
        .find(|p| holds(g, *p, weight))
}

/// The grip (newtons) the lift needs from patches that need `per_newton` of grip per newton of
/// load, for an object of `weight` newtons: the weight times [`LIFT_FACTOR`].
fn lift_grip(per_newton: f32, weight: f32) -> f32 {
    per_newton * weight * LIFT_FACTOR
}

/// Whether the gripper's rated force is enough for the lift ([`lift_grip`]).
fn holds(g: &Gripper, per_newton: f32, weight: f32) -> bool {
    lift_grip(per_newton, weight) <= g.force_n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{objects, scene::Placed};
    use parry3d::math::Rotation;
    use std::sync::Arc;

    fn scene() -> Scene {
        let model = Arc::new(objects::ObjectModel::new(
            "b".into(),
            "box".into(),
            objects::cuboid(0.05, 0.05, 0.1),
            "t".into(),
        ));
        Scene {
            objects: vec![Placed {
                solid: objects::SolidObject::new(model).unwrap(),
                pose: Pose::from_translation(Vector::new(0.5, 0.0, 0.0)),
            }],
        }
    }

    #[test]
    fn top_down_grasp_collides_only_when_too_narrow_or_too_low() {
        let g = Gripper::default();
        let s = scene();
        // Approach straight down: gripper +z = world -z.
        let down = Rotation::from_rotation_x(std::f32::consts::PI);
        let at = |z: f32| Pose::from_parts(Vector::new(0.5, 0.0, z), down);
        assert!(
            !collides(&g, &s, &at(0.08), 0.07, &[]),
            "open around a 5 cm box"
        );
        assert!(
            collides(&g, &s, &at(0.08), 0.03, &[]),
            "fingers inside the box"
        );
        assert!(
            collides(&g, &s, &at(0.01), 0.07, &[]),
            "fingertips below the table"
        );
        assert!(!collides(&g, &s, &at(0.08), 0.03, &[0]), "ignored object");
        // A finger wholly inside the object is caught by the containment test.
        let inside = Pose::from_parts(Vector::new(0.5, 0.0, 0.05), down);
        assert!(collides(&g, &s, &inside, 0.0, &[]));
    }

    fn placed(mesh: objects::Mesh, class: &str, density: f32, at: Vector) -> Placed {
        let mut model = objects::ObjectModel::new("o".into(), class.into(), mesh, "t".into());
        model.density = density;
        Placed {
            solid: objects::SolidObject::new(Arc::new(model)).unwrap(),
            pose: Pose::from_translation(at),
        }
    }

    /// A top-down grasp at `(x, y, z)` closing along world y, opening `width`.
    fn top_down(x: f32, y: f32, z: f32, width: f32) -> Grasp {
        Grasp {
            point: Vector::new(x, y, z),
            position: Vector::new(x, y, z),
            rotation: Rotation::from_rotation_x(std::f32::consts::PI),
            width,
            quality: 1.0,
        }
    }

    #[test]
    fn a_box_holds_until_it_is_too_heavy_for_the_grip() {
        let g = Gripper::default();
        let grasp = top_down(0.5, 0.0, 0.08, 0.07);
        let box_of = |density: f32| Scene {
            objects: vec![placed(
                objects::cuboid(0.05, 0.05, 0.1),
                "box",
                density,
                Vector::new(0.5, 0.0, 0.0),
            )],
        };
        let light = box_of(400.0);
        let e = execute(&g, &light, 0, &grasp);
        assert_eq!(e.outcome, Outcome::Success, "{e:?}");
        // 0.1 kg on two square pads: the lift needs about 1.5 x 0.98 N / (2 mu) of grip.
        let weight = 0.1 * GRAVITY;
        let grip = e.grip_n.unwrap();
        let exact = LIFT_FACTOR * weight / (2.0 * crate::grasp::gripper::FRICTION);
        assert!(
            grip >= 0.999 * exact && grip <= exact / (std::f32::consts::PI / 8.0).cos(),
            "{grip} against {exact}"
        );
        assert!((e.capacity - g.force_n / (grip / LIFT_FACTOR)).abs() < 1e-3 * e.capacity);
        // The same box a hundred times denser (10 kg) slips out of a 70 N grip.
        let heavy = box_of(40_000.0);
        let e = execute(&g, &heavy, 0, &grasp);
        assert_eq!(e.outcome, Outcome::Failure, "{e:?}");
        assert!(e.capacity < LIFT_FACTOR && e.capacity > 0.0, "{e:?}");
        assert!(e.reason.starts_with("slips"), "{}", e.reason);
        // A gripper of 200 N holds it.
        let strong = Gripper {
            force_n: 200.0,
            ..g
        };
        assert_eq!(
            execute(&strong, &heavy, 0, &grasp).outcome,
            Outcome::Success
        );
    }

    #[test]
    fn a_lying_cylinder_held_far_from_its_middle_needs_more_grip() {
        let g = Gripper::default();
        // A can 20 cm long lying along x, radius 3 cm, at 800 kg/m^3 (0.45 kg).
        let (r, l) = (0.03, 0.2);
        let lying = Pose::from_parts(
            Vector::new(0.0, 0.0, r),
            Rotation::from_rotation_y(std::f32::consts::FRAC_PI_2),
        ) * Pose::from_translation(Vector::new(0.0, 0.0, -l / 2.0));
        let mesh = objects::cylinder(r, l).transformed(&lying);
        let scene = Scene {
            objects: vec![placed(
                mesh,
                "horizontal_cylinder",
                800.0,
                Vector::new(0.5, 0.0, 0.0),
            )],
        };
        let at = |x: f32| execute(&g, &scene, 0, &top_down(0.5 + x, 0.0, 0.05, 0.075));
        let (middle, end) = (at(0.0), at(0.08));
        assert_eq!(middle.outcome, Outcome::Success, "{middle:?}");
        assert!(
            end.capacity < middle.capacity / 3.0,
            "{} at the end, {} in the middle",
            end.capacity,
            middle.capacity
        );
    }

    #[test]
    fn a_finger_closing_through_a_neighbour_fails() {
        let g = Gripper::default();
        let target = placed(
            objects::cuboid(0.05, 0.05, 0.05),
            "box",
            400.0,
            Vector::new(0.5, 0.0, 0.0),
        );
        // A 1 cm slab between the right finger's open position (y from 0.0375) and the box's
        // face (y = 0.025).
        let slab = placed(
            objects::cuboid(0.05, 0.009, 0.03),
            "box",
            400.0,
            Vector::new(0.5, 0.031, 0.0),
        );
        let grasp = top_down(0.5, 0.0, 0.04, 0.075);
        let alone = Scene {
            objects: vec![target],
        };
        let e = execute(&g, &alone, 0, &grasp);
        assert_eq!(e.outcome, Outcome::Success, "{e:?}");
        let mut objects = alone.objects;
        objects.push(slab);
        let crowded = Scene { objects };
        assert!(
            approach_clear(&g, &crowded, &grasp),
            "the slab is clear of the open fingers"
        );
        let e = execute(&g, &crowded, 0, &grasp);
        assert_eq!(e.outcome, Outcome::Failure);
        assert_eq!(e.reason, "a finger closes on another object");
    }

    #[test]
    fn mass_and_centre_of_mass_come_from_the_mesh() {
        let m = objects::ObjectModel::new(
            "b".into(),
            "box".into(),
            objects::cuboid(0.1, 0.2, 0.3),
            "t".into(),
        );
        assert!((m.mass() - 0.006 * 400.0).abs() < 1e-4, "{}", m.mass());
        let c = m.centre_of_mass();
        assert!((c - Vector::new(0.0, 0.0, 0.15)).length() < 1e-5, "{c:?}");
        // A mug's centre of mass leans towards its handle.
        let mug = objects::builtin_catalog()
            .into_iter()
            .find(|o| o.class == "mug")
            .unwrap();
        assert!(mug.centre_of_mass().x > 0.0);
        assert!(mug.mass() > 0.1 && mug.mass() < 0.6, "{}", mug.mass());
    }

    #[test]
    fn a_mug_pinched_off_radial_turns_in_the_squeeze_until_it_holds() {
        let g = Gripper::default();
        let (r, h, t) = (0.04, 0.09, 0.005);
        let wall = objects::mug_body(r, h, t);
        let at = Vector::new(0.5, 0.0, 0.0);
        let density = crate::classes::density("mug").unwrap();
        let scene = Scene {
            objects: vec![placed(wall, "mug", density, at)],
        };
        // A pinch of the wall 2 cm below the rim on the +x side, its closing axis turned `off`
        // from radial.
        let pinch = |off: f32| {
            let position = at + Vector::new(r - t / 2.0, 0.0, h - 0.02 + g.finger_depth / 2.0);
            Grasp {
                point: position,
                position,
                rotation: crate::grasp::candidates::rotation(
                    std::f32::consts::FRAC_PI_2 + off,
                    0.0,
                ),
                width: 0.03,
                quality: 1.0,
            }
        };
        let radial = execute(&g, &scene, 0, &pinch(0.0));
        assert_eq!(radial.outcome, Outcome::Success, "{radial:?}");
        for off in [0.1f32, -0.1] {
            let grasp = pinch(off);
            // As it was pinched, the flat pad meets the concave inner wall at one edge: no grip
            // holds it.
            let patches = pad_patches(&g, &scene, 0, &grasp, close_on(&g, &scene, 0, &grasp));
            assert_eq!(weigh(&scene, 0, &grasp, &patches), None, "{off}");
            let e = execute(&g, &scene, 0, &grasp);
            assert_eq!(e.outcome, Outcome::Success, "{off}: {e:?}");
        }
        // Turned further than the object settles: dropped.
        let far = execute(&g, &scene, 0, &pinch(0.4));
        assert_eq!(far.outcome, Outcome::Failure, "{far:?}");
    }
}
