//! An independent check of the execution test: the grasp lifted and shaken in rapier3d, as
//! ACRONYM and VGN judge grasps (`evaluate --physics`, `docs/simulation.md#lift-and-shake`).
//!
//! The object floats where it lies (no table, no neighbours: those the execution test's sweep
//! and approach already judged), with its mesh's mass, centre of mass and inertia
//! ([`ObjectModel::density`]) and friction mu = 0.5 ([`FRICTION`]). It collides as the connected
//! parts of its mesh: a convex part as its hull, a concave one (a mug's or bowl's wall, a plate)
//! as its own triangles ([`Shapes`], computed once per object). The hand is a kinematic body at
//! the grasp pose; each finger a dynamic box on a prismatic joint to it, closed at
//! [`CLOSE_SPEED`] by a motor whose force is capped at the gripper's rated grip
//! ([`Gripper::force_n`]), so that a pad that meets the object squeezes with that grip.
//! [`CLOSE_S`] seconds without gravity for the fingers to close and centre the object (damped
//! meanwhile, [`CLOSE_DAMPING`], as the table and its weight would hold it), then the fingers
//! move together as a parallel gripper's do (one locked where it stopped, the other squeezing),
//! gravity, a lift of [`LIFT_M`] over [`LIFT_S`] seconds, and [`SHAKE_S`] seconds of shaking
//! (along the approach and about the closing axis at 2 Hz). Held when the object's centre then
//! lies within [`HELD_M`] of where it was in the hand after closing.

use std::{
    collections::HashMap,
    sync::{Arc, Mutex},
};

use parry3d::{
    mass_properties::MassProperties,
    math::{Pose, Rotation, Vector},
    shape::{SharedShape, TriMeshFlags},
};
use rapier3d::prelude::{
    ColliderBuilder, JointAxis, MotorModel, PhysicsWorld, PrismaticJointBuilder, RigidBodyBuilder,
};

use super::{
    objects::{self, ObjectModel},
    scene::Scene,
};
use crate::grasp::gripper::{FRICTION, Grasp, Gripper};

/// Seconds the fingers close, without gravity.
pub const CLOSE_S: f32 = 0.5;
/// The object's linear and angular damping while the fingers close (1/s), for the table's
/// friction and its weight that keep a real object from flying off the first pad to touch it.
pub const CLOSE_DAMPING: f32 = 20.0;
/// The lift: metres, over seconds.
pub const LIFT_M: f32 = 0.1;
pub const LIFT_S: f32 = 0.5;
/// Seconds of shaking: +-2 cm along the approach and +-0.2 rad about the closing axis, at 2 Hz.
pub const SHAKE_S: f32 = 1.0;
/// The object is held when its centre moved less than this in the hand (metres).
pub const HELD_M: f32 = 0.03;
/// Solver iterations per step: at 8, rapier's friction let a spoon held 6 cm from its centre
/// creep round the closing axis during the shake (`docs/simulation.md#lift-and-shake`).
pub const SOLVER_ITERATIONS: usize = 24;
/// Simulation steps per second.
pub const RATE_HZ: f32 = 480.0;

/// A part of an object's mesh is taken as convex, and collides as its convex hull, when the hull
/// encloses at most this fraction more than the part itself.
pub const CONVEX_SLACK: f32 = 0.01;

/// How fast each finger closes (m/s); the closing phase gives it time to cross the whole opening.
pub const CLOSE_SPEED: f32 = 0.1;

/// The colliders of objects, per object id, computed when first needed.
#[derive(Default)]
pub struct Shapes {
    cache: Mutex<HashMap<String, Arc<[SharedShape]>>>,
}

impl Shapes {
    /// The collider shapes of `model`, one per connected part of its mesh
    /// ([`objects::Mesh::parts`]): a convex part's hull (a box, a can, a mug's handle bar, a
    /// spoon's head), a concave part's own triangles (a mug's or bowl's wall, a plate), so that a
    /// finger meets the surface the execution test's rays meet.
    pub fn of(&self, model: &ObjectModel) -> Arc<[SharedShape]> {
        if let Some(s) = self.cache.lock().expect("not poisoned").get(&model.id) {
            return s.clone();
        }
        let shapes: Arc<[SharedShape]> =
            model.mesh.parts().iter().filter_map(collider_of).collect();
        self.cache
            .lock()
            .expect("not poisoned")
            .insert(model.id.clone(), shapes.clone());
        shapes
    }
}

/// A part's collider (see [`Shapes::of`]); `None` for a part with nothing to collide (no area).
fn collider_of(part: &objects::Mesh) -> Option<SharedShape> {
    let hull = SharedShape::convex_hull(&part.vertices);
    let volume = part.signed_volume().abs();
    if let Some(hull) = &hull
        && hull.mass_properties(1.0).mass() <= volume * (1.0 + CONVEX_SLACK)
    {
        return Some(hull.clone());
    }
    SharedShape::trimesh_with_flags(
        part.vertices.clone(),
        part.indices.clone(),
        TriMeshFlags::FIX_INTERNAL_EDGES,
    )
    .ok()
    .or(hull)
}

/// What the lift and shake did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaken {
    pub held: bool,
    /// How far the object's centre moved in the hand from after closing to the end (metres).
    pub moved_m: f32,
    /// The lesser of the two pads' normal forces on the object after closing (N): the rated
    /// grip when both pads squeeze it, 0 when one closed on nothing.
    pub squeeze_n: f32,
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
    world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
    // Stiff contacts: at rapier's default 30 Hz a 70 N squeeze on bodies of tens of grams sinks
    // the pads centimetres into the object.
    world
        .integration_parameters
        .contact_softness
        .natural_frequency = 300.0;
    // The body's mass, centre of mass and inertia are the whole mesh's; its colliders weigh
    // nothing (parts overlap, and a wall collides as its surface).
    let object = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(o.pose)
            .ccd_enabled(true)
            .linear_damping(CLOSE_DAMPING)
            .angular_damping(CLOSE_DAMPING)
            .additional_mass_properties(MassProperties::from_trimesh(
                model.density,
                &model.mesh.vertices,
                &model.mesh.indices,
            ))
            .build(),
    );
    let parts: Vec<_> = shapes
        .of(model)
        .iter()
        .map(|shape| {
            world.insert_collider(
                ColliderBuilder::new(shape.clone())
                    .density(0.0)
                    .friction(FRICTION)
                    .build(),
                Some(object),
            )
        })
        .collect();
    let start = grasp.pose();
    let hand = world.insert_body(
        RigidBodyBuilder::kinematic_position_based()
            .pose(start)
            .build(),
    );
    let (fd, fw, ft) = (g.finger_depth, g.finger_width, g.finger_thickness);
    let (mut fingers, mut joints) = (Vec::new(), Vec::new());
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
            // A velocity motor closing at CLOSE_SPEED, its force capped at the grip: once the pad
            // meets the object the motor cannot reach its speed and squeezes with the full grip,
            // however thin the object (a position motor's spring would squeeze a thin wall less).
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(-CLOSE_SPEED, 1.0e4)
            .motor_max_force(g.force_n);
        joints.push(world.insert_impulse_joint(hand, finger.0, joint));
        fingers.push(finger);
    }
    let steps = |s: f32| (s * RATE_HZ).round() as usize;
    let in_hand = |world: &PhysicsWorld| {
        let hand_pose = *world.bodies[hand].position();
        let centre = *world.bodies[object].position() * o.solid.centre_of_mass;
        hand_pose.inverse() * centre
    };
    let step_to = |world: &mut PhysicsWorld, pose: Pose| {
        world.bodies[hand].set_next_kinematic_position(pose);
        world.step();
    };
    for _ in 0..steps(CLOSE_S) {
        step_to(&mut world, start);
    }
    // A parallel gripper's fingers move together: once closed, the pair does not slide along
    // the closing axis in the hand (the arm takes the load along it, as in the execution test).
    // The first finger is locked where it stopped; the second keeps squeezing with the grip.
    {
        let hand_pose = *world.bodies[hand].position();
        // Its joint coordinate: its distance from the centre plane on its side (-y).
        let at = -(hand_pose.inverse() * world.bodies[fingers[0].0].position().translation).y;
        let joint = world
            .impulse_joints
            .get_mut(joints[0], true)
            .expect("the finger's joint");
        joint.data.set_limits(JointAxis::LinX, [at, at]);
        joint.data.set_motor_max_force(JointAxis::LinX, 0.0);
        world.bodies[object].set_linear_damping(0.0);
        world.bodies[object].set_angular_damping(0.0);
    }
    let settled = in_hand(&world);
    // Each pad's normal force on the object now, from the last step's contact impulses.
    let squeeze_n = fingers
        .iter()
        .map(|&(_, f)| {
            parts
                .iter()
                .filter_map(|&p| world.contact_pair(p, f))
                .map(|pair| pair.total_impulse_magnitude())
                .sum::<f32>()
                * RATE_HZ
        })
        .fold(f32::INFINITY, f32::min);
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
        squeeze_n,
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
    fn the_pads_squeeze_with_the_rated_grip_however_thin_the_object() {
        let g = Gripper::default();
        let shapes = Shapes::default();
        // Pinched across 5 cm of a box, and across 4 mm of a plate standing on its edge, fully
        // open either way: a spring towards closed would push the thin one far less.
        for (across, mesh) in [
            (0.05, objects::cuboid(0.05, 0.05, 0.1)),
            (0.004, objects::cuboid(0.05, 0.004, 0.1)),
        ] {
            let grasp = Grasp {
                point: Vector::new(0.5, 0.0, 0.08),
                position: Vector::new(0.5, 0.0, 0.08),
                rotation: Rotation::from_rotation_x(std::f32::consts::PI),
                width: g.max_opening,
                quality: 1.0,
            };
            let shaken = lift_and_shake(&g, &scene_of(mesh, 400.0), 0, &grasp, &shapes);
            assert!(
                (shaken.squeeze_n - g.force_n).abs() < 0.1 * g.force_n,
                "{across} m across: {shaken:?}"
            );
            assert!(shaken.held, "{across} m across: {shaken:?}");
        }
    }

    #[test]
    fn the_fingers_move_together_so_a_held_box_does_not_slide_along_the_closing_axis() {
        let g = Gripper::default();
        // The box and the grasp of the test below, both turned 0.8 rad about the world x axis:
        // the weight then pulls along the closing axis as much as across it.
        let tilt = Pose::from_rotation(Rotation::from_rotation_x(0.8));
        let mut scene = scene_of(objects::cuboid(0.05, 0.05, 0.1), 400.0);
        scene.objects[0].pose = tilt * scene.objects[0].pose;
        let at = tilt * Vector::new(0.5, 0.0, 0.08);
        let grasp = Grasp {
            point: at,
            position: at,
            rotation: tilt.rotation * Rotation::from_rotation_x(std::f32::consts::PI),
            width: g.max_opening,
            quality: 1.0,
        };
        let shaken = lift_and_shake(&g, &scene, 0, &grasp, &Shapes::default());
        assert!(shaken.held && shaken.moved_m < 0.005, "{shaken:?}");
    }

    #[test]
    fn a_mug_collides_as_its_wall_and_handle_not_as_their_hull() {
        let mug = objects::builtin_catalog()
            .into_iter()
            .find(|o| o.class == "mug")
            .unwrap();
        let shapes = Shapes::default().of(&mug);
        assert!(shapes.len() > 1, "{}", shapes.len());
        // A point in the middle of the mug's opening is outside every collider.
        let (lo, hi) = mug.mesh.bounds();
        let inside = Vector::new(0.0, 0.0, (lo.z + hi.z) / 2.0);
        for s in shapes.iter() {
            let p = s.project_local_point(inside, true);
            assert!(!p.is_inside, "{:?}", s.shape_type());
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
