//! The vector and pose vocabulary at the boundaries between layers, and the one place its
//! dialects are converted into each other:
//!
//! - a log's transforms and the camera pose are nalgebra [`Isometry3<f64>`] (ROS stores `f64`);
//! - clouds are `[f32; 3]` points in the base frame (perception's output and the model's input);
//! - grasps and gripper geometry are parry's [`Vector`], [`Rotation`] and [`Pose`] (`f32`, what
//!   parry's queries take); a grasp leaves the grasp layer as `[f64; 3]` and `[f64; 4]` (`x, y, z,
//!   w`) in [`crate::grasp::ChosenGrasp`], as a log's executed grasp is recorded.
//!
//! Each conversion below is written once; code elsewhere calls these instead of spelling out
//! components.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use parry3d::math::{Pose, Rotation, Vector};

/// Axis-aligned bounds (min, max) of points; (`f32::MAX`, `f32::MIN`) on every axis for none.
pub fn bounds(points: impl IntoIterator<Item = Vector>) -> (Vector, Vector) {
    points.into_iter().fold(
        (Vector::splat(f32::MAX), Vector::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(p), hi.max(p)),
    )
}

/// A point as a parry vector.
pub fn vector(p: [f32; 3]) -> Vector {
    Vector::new(p[0], p[1], p[2])
}

/// A vector's components.
pub fn array(v: Vector) -> [f32; 3] {
    [v.x, v.y, v.z]
}

/// Points as parry vectors.
pub fn vectors(points: &[[f32; 3]]) -> Vec<Vector> {
    points.iter().copied().map(vector).collect()
}

/// Vectors' components.
pub fn arrays(vectors: &[Vector]) -> Vec<[f32; 3]> {
    vectors.iter().copied().map(array).collect()
}

/// An `f64` position (a recorded or chosen grasp's) as a parry vector.
pub fn vector_f64(p: [f64; 3]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

/// A vector's components in `f64`.
pub fn array_f64(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// A quaternion `[x, y, z, w]` as a rotation (normalised).
pub fn rotation(q: [f32; 4]) -> Rotation {
    Rotation::from_xyzw(q[0], q[1], q[2], q[3]).normalize()
}

/// An `f64` quaternion `[x, y, z, w]` as a rotation (normalised).
pub fn rotation_f64(q: [f64; 4]) -> Rotation {
    rotation([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
}

/// A rotation as `[x, y, z, w]`.
pub fn xyzw(r: Rotation) -> [f32; 4] {
    [r.x, r.y, r.z, r.w]
}

/// A rotation as `[x, y, z, w]` in `f64`.
pub fn xyzw_f64(r: Rotation) -> [f64; 4] {
    [r.x as f64, r.y as f64, r.z as f64, r.w as f64]
}

/// A quaternion `[x, y, z, w]` as nalgebra's unit quaternion (normalised).
pub fn unit_quaternion(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// A log's pose as a parry pose.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let (t, q) = (iso.translation.vector, iso.rotation.quaternion());
    Pose::from_parts(
        vector_f64([t.x, t.y, t.z]),
        rotation_f64([q.i, q.j, q.k, q.w]),
    )
}

/// A parry pose as a log's pose.
pub fn isometry(pose: &Pose) -> Isometry3<f64> {
    let (t, r) = (pose.translation, pose.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        unit_quaternion(xyzw_f64(r)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_survive_the_round_trip() {
        let p = Pose::from_parts(
            Vector::new(0.1, -0.2, 0.75),
            Rotation::from_rotation_x(2.5) * Rotation::from_rotation_z(0.3),
        );
        let back = pose(&isometry(&p));
        assert!((back.translation - p.translation).length() < 1e-6);
        assert!(back.rotation.dot(p.rotation).abs() > 1.0 - 1e-6);
        assert_eq!(array(vector([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]);
        assert_eq!(xyzw(rotation([0.0, 0.0, 0.0, 2.0])), [0.0, 0.0, 0.0, 1.0]);
    }
}
