//! Scenes on the table: one object placed at random in the workspace (`isolated`), or five
//! dropped with random rotations and settled by rapier so they overlap and occlude (`pile`).
//!
//! The world is the robot's base frame: z up, the table top at z = 0, the robot at the origin and
//! the workspace in front of it (x forward).

use std::sync::Arc;

use parry3d::math::{Pose, Rotation, Vector};
use rand::Rng;
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};

use super::{
    SimError,
    objects::{ObjectModel, SolidObject},
};
use crate::perception::cloud::Plane;

/// Workspace on the table (base frame, metres).
pub const WORKSPACE_X: (f32, f32) = (0.4, 0.6);
pub const WORKSPACE_Y: (f32, f32) = (-0.12, 0.12);
/// Half extents of the table top.
pub const TABLE_HALF: (f32, f32) = (0.6, 0.5);
/// Centre of the table top.
pub const TABLE_CENTRE: (f32, f32) = (0.5, 0.0);

/// The table top as a plane: z = 0, known to the simulator's planners.
pub fn table_plane() -> Plane {
    Plane {
        normal: [0.0, 0.0, 1.0],
        d: 0.0,
    }
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    Isolated,
    Pile,
}

impl Scenario {
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Isolated => "isolated",
            Scenario::Pile => "pile",
        }
    }
}

/// An object at a pose in the world.
pub struct Placed {
    pub solid: SolidObject,
    pub pose: Pose,
}

impl Placed {
    pub fn model(&self) -> &Arc<ObjectModel> {
        &self.solid.model
    }
    /// The class it is named by as it lies ([`ObjectModel::class_as_placed`]).
    pub fn class(&self) -> &str {
        self.solid.model.class_as_placed(self.pose.rotation)
    }
    /// World-frame centre of the object's bounds.
    pub fn centre(&self) -> Vector {
        let (lo, hi) = self.solid.model.mesh.bounds();
        self.pose.transform_point((lo + hi) / 2.0)
    }
}

/// The objects on the table.
pub struct Scene {
    pub objects: Vec<Placed>,
}

/// A random yaw about z.
fn yaw(rng: &mut impl Rng) -> Rotation {
    Rotation::from_rotation_z(rng.random_range(0.0..std::f32::consts::TAU))
}

fn workspace_point(rng: &mut impl Rng) -> (f32, f32) {
    (
        rng.random_range(WORKSPACE_X.0..WORKSPACE_X.1),
        rng.random_range(WORKSPACE_Y.0..WORKSPACE_Y.1),
    )
}

/// One object, upright as modelled, at a random position and yaw in the workspace.
pub fn isolated(model: Arc<ObjectModel>, rng: &mut impl Rng) -> Result<Scene, SimError> {
    let (x, y) = workspace_point(rng);
    let pose = Pose::from_parts(Vector::new(x, y, 0.0), yaw(rng));
    Ok(Scene {
        objects: vec![Placed {
            solid: SolidObject::new(model)?,
            pose,
        }],
    })
}

/// Drops the objects from staggered heights with random rotations onto the table, inside a
/// small bin of invisible walls, and lets rapier settle them.
pub fn pile(models: Vec<Arc<ObjectModel>>, rng: &mut impl Rng) -> Result<Scene, SimError> {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    let ground = ColliderBuilder::cuboid(TABLE_HALF.0, TABLE_HALF.1, 0.05)
        .translation(Vector::new(TABLE_CENTRE.0, TABLE_CENTRE.1, -0.05))
        .friction(0.8)
        .build();
    world.insert_collider(ground, None);
    // Walls keep the pile inside the workspace while it settles (not rendered).
    let (cx, cy) = (
        (WORKSPACE_X.0 + WORKSPACE_X.1) / 2.0,
        (WORKSPACE_Y.0 + WORKSPACE_Y.1) / 2.0,
    );
    let (hx, hy) = (
        (WORKSPACE_X.1 - WORKSPACE_X.0) / 2.0 + 0.02,
        (WORKSPACE_Y.1 - WORKSPACE_Y.0) / 2.0 + 0.02,
    );
    for (x, y, ex, ey) in [
        (cx - hx, cy, 0.01, hy),
        (cx + hx, cy, 0.01, hy),
        (cx, cy - hy, hx, 0.01),
        (cx, cy + hy, hx, 0.01),
    ] {
        world.insert_collider(
            ColliderBuilder::cuboid(ex, ey, 0.3)
                .translation(Vector::new(x, y, 0.3))
                .build(),
            None,
        );
    }
    let mut handles: Vec<(RigidBodyHandle, SolidObject)> = Vec::new();
    for (k, model) in models.into_iter().enumerate() {
        let solid = SolidObject::new(model)?;
        let (x, y) = workspace_point(rng);
        let axis = Vector::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let rot = Rotation::from_axis_angle(
            axis.normalize_or(Vector::Z),
            rng.random_range(0.0..std::f32::consts::PI),
        );
        let body = RigidBodyBuilder::dynamic()
            .pose(Pose::from_parts(
                Vector::new(x * 0.5 + cx * 0.5, y * 0.5, 0.12 + 0.1 * k as f32),
                rot,
            ))
            .linear_damping(0.5)
            .angular_damping(0.5)
            .build();
        let m = &solid.model.mesh;
        let collider = ColliderBuilder::convex_hull(&m.vertices)
            .ok_or_else(|| SimError::Object {
                id: solid.model.id.clone(),
                problem: "no convex hull".into(),
            })?
            .density(400.0)
            .friction(0.8)
            .build();
        let (h, _) = world.insert(body, collider);
        handles.push((h, solid));
    }
    for _ in 0..600 {
        world.step();
    }
    let objects = handles
        .into_iter()
        .map(|(h, solid)| Placed {
            pose: *world.bodies[h].position(),
            solid,
        })
        .collect();
    Ok(Scene { objects })
}
