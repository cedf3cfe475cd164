//! An independent check of the execution test: the grasp lifted and shaken in rapier3d, as
//! ACRONYM and VGN judge grasps (`evaluate --physics`, `docs/simulation.md#lift-and-shake`).
//!
//! The object floats where it lies (no table, no neighbours: those the execution test's sweep
//! and approach already judged), with its mass ([`ObjectModel::mass`]) and friction mu = 0.5
//! ([`FRICTION`]); its collider is its convex hull, or for the classes with hollows or handles
//! (mugs, bowls, flat objects, cutlery) a convex decomposition of its mesh (V-HACD, computed once
//! per object and kept in [`Shapes`]). The hand is a kinematic body at the grasp pose; each finger
//! a dynamic box on a prismatic joint to it, driven closed by a motor of at most the gripper's
//! rated force ([`Gripper::force_n`]). [`CLOSE_S`] seconds without gravity for the fingers to
//! close and centre the object, then gravity, a lift of [`LIFT_M`] over [`LIFT_S`] seconds, and
//! [`SHAKE_S`] seconds of shaking (along the approach and about the closing axis at 2 Hz). Held
//! when the object's centre then lies within [`HELD_M`] of where it was in the hand after
//! closing.

use std::{collections::HashMap, sync::Mutex};

use parry3d::{
    math::{Pose, Rotation, Vector},
    shape::SharedShape,
    transformation::vhacd::VHACDParameters,
};
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, PrismaticJointBuilder, RigidBodyBuilder};

use super::{objects::ObjectModel, scene::Scene};
use crate::grasp::gripper::{FRICTION, Grasp, Gripper};

/// Seconds the fingers close, without gravity.
pub const CLOSE_S: f32 = 0.3;
/// The lift: metres, over seconds.
pub const LIFT_M: f32 = 0.1;
pub const LIFT_S: f32 = 0.5;
/// Seconds of shaking: +-2 cm along the approach and +-0.2 rad about the closing axis, at 2 Hz.
pub const SHAKE_S: f32 = 1.0;
/// The object is held when its centre moved less than this in the hand (metres).
pub const HELD_M: f32 = 0.03;
/// Simulation steps per second.
pub const RATE_HZ: f32 = 480.0;

/// Voxels across an object's longest side for its convex decomposition: V-HACD's default of 64
/// leaves a 5 mm mug wall or cutlery handle one or two voxels thick.
pub const VHACD_RESOLUTION: u32 = 128;

/// The colliders of objects, one per object id, computed when first needed.
#[derive(Default)]
pub struct Shapes {
    cache: Mutex<HashMap<String, SharedShape>>,
}

impl Shapes {
    /// The collider shape of `model` (module doc).
    pub fn of(&self, model: &ObjectModel) -> SharedShape {
        if let Some(s) = self.cache.lock().expect("not poisoned").get(&model.id) {
            return s.clone();
        }
        let m = &model.mesh;
        let shape = match model.class.as_str() {
            "mug" | "bowl" | "flat" | "cutlery" => SharedShape::convex_decomposition_with_params(
                &m.vertices,
                &m.indices,
                &VHACDParameters {
                    resolution: VHACD_RESOLUTION,
                    ..Default::default()
                },
            ),
            _ => SharedShape::convex_hull(&m.vertices)
                .unwrap_or_else(|| SharedShape::convex_decomposition(&m.vertices, &m.indices)),
        };
        self.cache
            .lock()
            .expect("not poisoned")
            .insert(model.id.clone(), shape.clone());
        shape
    }
}

/// What the lift and shake did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaken {
    pub held: bool,
    /// How far the object's centre moved in the hand from after closing to the end (metres).
    pub moved_m: f32,
}

/// Lifts and shakes `target` of `scene` held by `grasp` (module doc).
pub fn lift_and_shake(
    g: &Gripper,
    scene: &Scene,
    target: usize,
    grasp: &Grasp,
    shapes: &Shapes,
) -> Shaken {
    let o = &scene.objects[target];
    let model = &o.solid.model;
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = 1.0 / RATE_HZ;
    // Hand-sized objects: tolerances scaled to 10 cm, and more solver iterations for a squeeze.
    world.integration_parameters.length_unit = 0.1;
    world.integration_parameters.num_solver_iterations = 8;
    // Stiff contacts: at rapier's default 30 Hz a 70 N squeeze on bodies of tens of grams sinks
    // the pads centimetres into the object.
    world
        .integration_parameters
        .contact_softness
        .natural_frequency = 300.0;
    let object = world.insert(
        RigidBodyBuilder::dynamic()
            .pose(o.pose)
            .ccd_enabled(true)
            .build(),
        ColliderBuilder::new(shapes.of(model))
            .mass(o.solid.mass)
            .friction(FRICTION)
            .build(),
    );
    let start = grasp.pose();
    let hand = world.insert_body(
        RigidBodyBuilder::kinematic_position_based()
            .pose(start)
            .build(),
    );
    let (fd, fw, ft) = (g.finger_depth, g.finger_width, g.finger_thickness);
    for side in [-1.0f32, 1.0] {
        let open = grasp.width / 2.0 + ft / 2.0;
        let finger = world.insert(
            RigidBodyBuilder::dynamic()
                .pose(start * Pose::from_translation(Vector::new(0.0, side * open, 0.0)))
                .ccd_enabled(true)
                .build(),
            ColliderBuilder::cuboid(fw / 2.0, ft / 2.0, fd / 2.0)
                .mass(0.2)
                .friction(FRICTION)
                .build(),
        );
        // The joint's coordinate is the finger centre's distance from the hand's centre plane,
        // along the finger's outward side; the motor drives it closed with at most the grip.
        let joint = PrismaticJointBuilder::new(Vector::Y * side)
            .limits([ft / 2.0, open + 0.001])
            // A stiff position motor towards fully closed, its force capped at the grip: once
            // the pad meets the object it squeezes with the full grip.
            .motor_position(ft / 2.0, 1.0e4, 100.0)
            .motor_max_force(g.force_n);
        world.insert_impulse_joint(hand, finger.0, joint);
    }
    let steps = |s: f32| (s * RATE_HZ).round() as usize;
    let in_hand = |world: &PhysicsWorld| {
        let hand_pose = *world.bodies[hand].position();
        let centre = *world.bodies[object.0].position() * o.solid.centre_of_mass;
        hand_pose.inverse() * centre
    };
    let step_to = |world: &mut PhysicsWorld, pose: Pose| {
        world.bodies[hand].set_next_kinematic_position(pose);
        world.step();
    };
    for _ in 0..steps(CLOSE_S) {
        step_to(&mut world, start);
    }
    let settled = in_hand(&world);
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    let lift = steps(LIFT_S);
    for k in 1..=lift {
        // A smooth lift: cosine velocity profile.
        let s = k as f32 / lift as f32;
        let up = LIFT_M * (1.0 - (std::f32::consts::PI * s).cos()) / 2.0;
        step_to(
            &mut world,
            Pose::from_parts(start.translation + Vector::Z * up, start.rotation),
        );
    }
    let top = Pose::from_parts(start.translation + Vector::Z * LIFT_M, start.rotation);
    let shake = steps(SHAKE_S);
    for k in 1..=shake {
        let t = k as f32 / RATE_HZ;
        let phase = (2.0 * std::f32::consts::TAU * t).sin();
        let along = grasp.approach() * (0.02 * phase);
        let turn = Rotation::from_axis_angle(grasp.closing(), 0.2 * phase);
        step_to(
            &mut world,
            Pose::from_parts(top.translation + along, turn * top.rotation),
        );
    }
    let moved = (in_hand(&world) - settled).length();
    Shaken {
        held: moved.is_finite() && moved < HELD_M,
        moved_m: moved,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{objects, scene::Placed};
    use std::sync::Arc;

    fn scene_of(mesh: objects::Mesh, density: f32) -> Scene {
        let mut model = objects::ObjectModel::new("o".into(), "box".into(), mesh, "t".into());
        model.density = density;
        Scene {
            objects: vec![Placed {
                solid: objects::SolidObject::new(Arc::new(model)).unwrap(),
                pose: Pose::from_translation(Vector::new(0.5, 0.0, 0.0)),
            }],
        }
    }

    #[test]
    fn a_box_squeezed_across_its_middle_stays_and_one_too_heavy_falls() {
        let g = Gripper::default();
        let grasp = Grasp {
            point: Vector::new(0.5, 0.0, 0.08),
            position: Vector::new(0.5, 0.0, 0.08),
            rotation: Rotation::from_rotation_x(std::f32::consts::PI),
            width: 0.07,
            quality: 1.0,
        };
        let shapes = Shapes::default();
        let light = lift_and_shake(
            &g,
            &scene_of(objects::cuboid(0.05, 0.05, 0.1), 400.0),
            0,
            &grasp,
            &shapes,
        );
        assert!(light.held, "{light:?}");
        // 10 kg in a 70 N grip with mu = 0.5: at most 70 N of friction against 98 N of weight.
        let heavy = lift_and_shake(
            &g,
            &scene_of(objects::cuboid(0.05, 0.05, 0.1), 40_000.0),
            0,
            &grasp,
            &shapes,
        );
        assert!(!heavy.held, "{heavy:?}");
        // Closing beside the box, on nothing: it stays behind.
        let beside = Grasp {
            position: Vector::new(0.5, 0.1, 0.08),
            ..grasp
        };
        let missed = lift_and_shake(
            &g,
            &scene_of(objects::cuboid(0.05, 0.05, 0.1), 400.0),
            0,
            &beside,
            &shapes,
        );
        assert!(!missed.held, "{missed:?}");
    }
}
