//! The two-finger gripper: three boxes (two fingers and the palm) sized like a Franka Hand
//! (0.08 m maximum opening, fingers 0.05 m long), the grasp it executes, the friction of its pads
//! and the straight approach to a grasp. The planners, the model's grasp selection, the review UI
//! and the Rerun export draw and judge grasps with it; the simulator's collision test against
//! true meshes is `sim::collide`.
//!
//! Gripper frame: the origin is the grasp centre, midway between the finger pads and halfway
//! along them; +z is the approach direction (palm to fingertips); +y is the closing direction
//! (the fingers sit at y = +-width/2); x = y cross z.

use parry3d::{
    math::{Pose, Rotation, Vector},
    shape::Cuboid,
};

use crate::geom;

/// Friction coefficient of the finger pads (Coulomb), the execution test's and the judge's.
pub const FRICTION: f32 = 0.5;

/// How far back along the approach axis the straight approach to a grasp starts (metres): the
/// pre-grasp pose, the execution test's approach and the observed-scene placement's.
pub const APPROACH_BACK: f32 = 0.1;

/// The gripper's rated grip (newtons): the Franka Hand's continuous grasping force.
pub const DEFAULT_FORCE_N: f32 = 70.0;

/// Gripper dimensions (metres) and grip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gripper {
    pub max_opening: f32,
    pub min_opening: f32,
    /// Finger length along the approach axis.
    pub finger_depth: f32,
    /// Finger extent along x.
    pub finger_width: f32,
    /// Finger thickness along the closing axis.
    pub finger_thickness: f32,
    /// Palm half extents (x, y, z).
    pub palm_half: Vector,
    /// The grip the fingers squeeze with (newtons): the Franka Hand's rated continuous force,
    /// 70 N, by default (`[gripper] force_n` in a topic map; `simulate --grip-force`).
    pub force_n: f32,
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper {
            max_opening: 0.08,
            min_opening: 0.0,
            finger_depth: 0.05,
            finger_width: 0.02,
            finger_thickness: 0.012,
            palm_half: Vector::new(0.03, 0.1, 0.02),
            force_n: DEFAULT_FORCE_N,
        }
    }
}

/// A grasp: the gripper frame in the world, the opening, and a quality in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grasp {
    /// The object point the grasp belongs to.
    pub point: Vector,
    /// The gripper origin (the point moved along the approach by the insertion depth).
    pub position: Vector,
    pub rotation: Rotation,
    pub width: f32,
    pub quality: f32,
}

impl Grasp {
    pub fn pose(&self) -> Pose {
        Pose::from_parts(self.position, self.rotation)
    }
    /// The approach direction (gripper +z) in the world.
    pub fn approach(&self) -> Vector {
        self.rotation * Vector::Z
    }
    /// The closing direction (gripper +y) in the world.
    pub fn closing(&self) -> Vector {
        self.rotation * Vector::Y
    }
    /// Quaternion as `[x, y, z, w]`.
    pub fn xyzw(&self) -> [f32; 4] {
        geom::xyzw(self.rotation)
    }
}

/// Corner `i` (0..8; bit 0 picks +x, bit 1 +y, bit 2 +z) of a box with half extents `h`,
/// centred on its frame's origin.
pub fn corner(h: Vector, i: usize) -> Vector {
    Vector::new(
        if i & 1 == 0 { -h.x } else { h.x },
        if i & 2 == 0 { -h.y } else { h.y },
        if i & 4 == 0 { -h.z } else { h.z },
    )
}

/// A gripper box placed in the world: centre, half extents and orientation (`[x, y, z, w]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBox {
    pub pose: Pose,
    pub half_extents: Vector,
}

impl WorldBox {
    pub fn centre(&self) -> [f32; 3] {
        geom::array(self.pose.translation)
    }
    pub fn xyzw(&self) -> [f32; 4] {
        geom::xyzw(self.pose.rotation)
    }
    /// Corner `i` (see [`corner`]) in the world.
    pub fn corner(&self, i: usize) -> [f32; 3] {
        geom::array(self.pose.transform_point(corner(self.half_extents, i)))
    }
}

impl Gripper {
    /// The three boxes (left finger, right finger, palm) of a grasp at `position` (metres) and
    /// orientation `xyzw` with opening `width`, in the grasp's frame.
    pub fn world_boxes(&self, position: [f64; 3], xyzw: [f64; 4], width: f64) -> [WorldBox; 3] {
        let pose = Pose::from_parts(geom::vector_f64(position), geom::rotation_f64(xyzw));
        self.boxes(width as f32).map(|(local, cuboid)| WorldBox {
            pose: pose * local,
            half_extents: cuboid.half_extents,
        })
    }

    /// The three boxes in the gripper frame at opening `width`: left finger, right finger, palm.
    pub fn boxes(&self, width: f32) -> [(Pose, Cuboid); 3] {
        let (fd, fw, ft) = (self.finger_depth, self.finger_width, self.finger_thickness);
        let finger = Cuboid::new(Vector::new(fw / 2.0, ft / 2.0, fd / 2.0));
        let y = width / 2.0 + ft / 2.0;
        [
            (Pose::from_translation(Vector::new(0.0, -y, 0.0)), finger),
            (Pose::from_translation(Vector::new(0.0, y, 0.0)), finger),
            (
                Pose::from_translation(Vector::new(0.0, 0.0, -fd / 2.0 - self.palm_half.z)),
                Cuboid::new(self.palm_half),
            ),
        ]
    }

    /// One finger (side -1 or +1) with its pad `offset` metres from the gripper's centre plane.
    pub fn finger(&self, side: f32, offset: f32) -> (Pose, Cuboid) {
        let (fd, fw, ft) = (self.finger_depth, self.finger_width, self.finger_thickness);
        (
            Pose::from_translation(Vector::new(0.0, side * (offset + ft / 2.0), 0.0)),
            Cuboid::new(Vector::new(fw / 2.0, ft / 2.0, fd / 2.0)),
        )
    }
}
