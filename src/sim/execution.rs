//! The execution test: the one meaning of grasp success in the simulator, the dataset's labels,
//! `evaluate` and the model card (`docs/simulation.md`). Only this module sees the true meshes
//! a grasp meets; planners see what the camera saw (`grasp::observed`).
//!
//! (1) The approach from [`APPROACH_BACK`] back along the approach axis to the grasp pose is
//! free of collision with the table and every object ([`approach_clear`]); (2) each finger closes
//! from the planned opening until it touches the target (the object is pushed to the centre); a
//! finger that reaches the centre plane touched nothing; (3) both pads touch, and for each pad the
//! object's surface within 3 mm of it has a normal inside a friction cone of mu = [`FRICTION`]
//! about the closing axis: then the object is held through the lift ([`execute`]).

use parry3d::{
    math::{Pose, Vector},
    query::{self, PointQuery, Ray, RayCast},
    shape::Cuboid,
};

use super::scene::Scene;
use crate::{
    grasp::gripper::{APPROACH_BACK, FRICTION, Grasp, Gripper, corner},
    log::Outcome,
};

/// Rays of the friction test per finger pad: across its width, along its length.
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
            box_touches(scene, target, &(pose * local), &cuboid)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{objects, scene::Placed};
    use parry3d::math::Rotation;
    use std::sync::Arc;

    fn scene() -> Scene {
        let model = Arc::new(objects::ObjectModel {
            id: "b".into(),
            class: "box".into(),
            mesh: objects::cuboid(0.05, 0.05, 0.1),
            source: "t".into(),
        });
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
}
