//! The simulated depth camera: ASUS Xtion-like pinhole intrinsics at 640x480, looking at the
//! table from above and in front, rendering depth by ray casting against the scene's meshes
//! (parry's BVH over each triangle mesh) with a sensor noise model.
//!
//! Noise model (documented in `docs/simulation.md`):
//! - axial Gaussian noise with sigma(z) = 1.2 mm + 1.9 mm x (z - 0.4 m)^2 / m^2 (the Kinect-class
//!   model of Nguyen, Izadi and Lovell, 2012), then quantised to millimetres;
//! - no reading where the ray meets the surface at a grazing angle (|cos| < 0.2, about 78 degrees);
//! - no reading, with probability 0.6, at depth edges (a 4-neighbour differs by more than 2 cm);
//! - no reading beyond 3.5 m or nearer than 0.35 m (the Xtion's range).

use parry3d::{
    math::{Pose, Vector},
    query::{Ray, RayCast},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::scene::{Scene, TABLE_CENTRE, TABLE_HALF};
use crate::{log::Intrinsics, perception::DepthView};

/// A camera: intrinsics and the optical frame's pose in the base frame (z forward, x right, y down).
#[derive(Debug, Clone)]
pub struct Camera {
    pub k: Intrinsics,
    pub pose: Pose,
}

impl Camera {
    /// Optical frame at `eye` looking at `target`, image x to the right of the view.
    pub fn looking_at(k: Intrinsics, eye: Vector, target: Vector) -> Self {
        let z = (target - eye).normalize();
        let x = z.cross(Vector::Z).normalize();
        let y = z.cross(x);
        let rot = parry3d::math::Rotation::from_mat3(&parry3d::math::Matrix::from_cols(x, y, z));
        Camera {
            k,
            pose: Pose::from_parts(eye, rot),
        }
    }

    /// The rig's camera: 0.75 m above the table near the robot, looking at the workspace.
    pub fn rig() -> Self {
        Self::looking_at(
            Intrinsics::xtion(),
            Vector::new(0.1, 0.0, 0.75),
            Vector::new(0.5, 0.0, 0.0),
        )
    }

    /// The pinhole `(fx, fy, cx, cy)` in the `f32` the renderer computes in.
    fn pinhole(&self) -> (f32, f32, f32, f32) {
        let k = &self.k;
        (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32)
    }

    /// World ray through pixel centre (u, v), and the optical z of its unit direction.
    pub fn ray(&self, u: f32, v: f32) -> (Ray, f32) {
        let (fx, fy, cx, cy) = self.pinhole();
        let d = Vector::new((u - cx) / fx, (v - cy) / fy, 1.0).normalize();
        (Ray::new(self.pose.translation, self.pose.rotation * d), d.z)
    }

    /// Projects a world point to pixel coordinates and optical depth.
    pub fn project(&self, p: Vector) -> (f32, f32, f32) {
        let (fx, fy, cx, cy) = self.pinhole();
        let c = self.pose.inverse_transform_point(p);
        (fx * c.x / c.z + cx, fy * c.y / c.z + cy, c.z)
    }

    /// Back-projects pixel (u, v) at optical depth z to a world point.
    pub fn unproject(&self, u: f32, v: f32, z: f32) -> Vector {
        let (fx, fy, cx, cy) = self.pinhole();
        let c = Vector::new((u - cx) / fx * z, (v - cy) / fy * z, z);
        self.pose.transform_point(c)
    }
}

/// What one pixel saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Optical depth (metres), exact.
    pub z: f32,
    /// Index of the object in the scene, or -1 for the table.
    pub object: i32,
    /// World surface normal.
    pub normal: Vector,
    /// Cosine between the ray and the normal.
    pub cos: f32,
}

/// A rendered frame: noisy depth (NaN = no reading) and the exact hits behind it.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// Top-left corner of the rendered rectangle in the full image.
    pub origin: (u32, u32),
    pub depth_m: Vec<f32>,
    pub hits: Vec<Option<Hit>>,
}

impl Frame {
    /// Depth in millimetres, 0 = no reading (the 16UC1 convention).
    pub fn to_mm(&self) -> Vec<u16> {
        self.depth_m
            .iter()
            .map(|d| {
                if d.is_finite() {
                    (d * 1000.0).round().clamp(1.0, 65535.0) as u16
                } else {
                    0
                }
            })
            .collect()
    }

    /// The instance id of every pixel (the simulator's `/graspcaps/sim/instances` image): the
    /// index + 1 of the object the pixel saw, 0 for the table or nothing.
    pub fn instance_ids(&self) -> Vec<u16> {
        self.hits
            .iter()
            .map(|h| h.map_or(0, |h| (h.object + 1).clamp(0, u16::MAX as i32) as u16))
            .collect()
    }
}

fn table_hit(ray: &Ray) -> Option<(f32, Vector)> {
    if ray.dir.z >= 0.0 {
        return None;
    }
    let t = -ray.origin.z / ray.dir.z;
    let p = ray.point_at(t);
    let inside = (p.x - TABLE_CENTRE.0).abs() <= TABLE_HALF.0
        && (p.y - TABLE_CENTRE.1).abs() <= TABLE_HALF.1;
    inside.then_some((t, Vector::Z))
}

/// Casts one ray into the scene.
pub fn cast(scene: &Scene, ray: &Ray, max: f32) -> Option<(f32, i32, Vector)> {
    let mut best = table_hit(ray)
        .filter(|(t, _)| *t <= max)
        .map(|(t, n)| (t, -1, n));
    for (i, o) in scene.objects.iter().enumerate() {
        let limit = best.map_or(max, |b| b.0);
        if let Some(hit) = o
            .solid
            .shape
            .cast_ray_and_get_normal(&o.pose, ray, limit, true)
            && best.is_none_or(|b| hit.time_of_impact < b.0)
        {
            best = Some((hit.time_of_impact, i as i32, hit.normal));
        }
    }
    best
}

/// Axial noise sigma (metres) at depth z.
pub fn noise_sigma(z: f32) -> f32 {
    0.0012 + 0.0019 * (z - 0.4).powi(2)
}

/// Renders the rectangle `[u0, u0 + w) x [v0, v0 + h)` of the image. `noise_seed` turns the
/// noise model on (deterministic for a seed); `None` gives exact depth.
pub fn render_rect(
    scene: &Scene,
    cam: &Camera,
    (u0, v0, w, h): (u32, u32, u32, u32),
    noise_seed: Option<u64>,
) -> Frame {
    let hits: Vec<Option<Hit>> = (0..h)
        .into_par_iter()
        .flat_map_iter(|row| {
            (0..w).map(move |col| {
                let (ray, dz) = cam.ray((u0 + col) as f32, (v0 + row) as f32);
                cast(scene, &ray, 4.0).map(|(t, object, normal)| Hit {
                    z: t * dz,
                    object,
                    normal,
                    cos: -normal.dot(ray.dir),
                })
            })
        })
        .collect();
    let exact: Vec<f32> = hits.iter().map(|h| h.map_or(f32::NAN, |h| h.z)).collect();
    let depth_m = match noise_seed {
        None => exact,
        Some(seed) => (0..h)
            .into_par_iter()
            .flat_map_iter(|row| {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    seed ^ (row as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
                );
                let exact = &exact;
                let hits = &hits;
                (0..w)
                    .map(|col| {
                        let i = (row * w + col) as usize;
                        let Some(hit) = hits[i] else { return f32::NAN };
                        let z = exact[i];
                        if !(0.35..=3.5).contains(&z) || hit.cos.abs() < 0.2 {
                            return f32::NAN;
                        }
                        let edge =
                            [(0i64, -1i64), (0, 1), (-1, 0), (1, 0)]
                                .iter()
                                .any(|(dr, dc)| {
                                    let (r, c) = (row as i64 + dr, col as i64 + dc);
                                    if r < 0 || c < 0 || r >= h as i64 || c >= w as i64 {
                                        return false;
                                    }
                                    let n = exact[(r as u32 * w + c as u32) as usize];
                                    !n.is_finite() || (n - z).abs() > 0.02
                                });
                        if edge && rng.random_bool(0.6) {
                            return f32::NAN;
                        }
                        let noisy = z + Normal::new(0.0, noise_sigma(z))
                            .expect("positive sigma")
                            .sample(&mut rng);
                        (noisy * 1000.0).round() / 1000.0
                    })
                    .collect::<Vec<f32>>()
            })
            .collect(),
    };
    Frame {
        width: w,
        height: h,
        origin: (u0, v0),
        depth_m,
        hits,
    }
}

/// Renders the full image.
pub fn render(scene: &Scene, cam: &Camera, noise_seed: Option<u64>) -> Frame {
    render_rect(scene, cam, (0, 0, cam.k.width, cam.k.height), noise_seed)
}

/// The image rectangle (clamped) covering an object's bounds, with a margin in pixels.
pub fn object_rect(
    scene: &Scene,
    cam: &Camera,
    object: usize,
    margin: u32,
) -> (u32, u32, u32, u32) {
    let o = &scene.objects[object];
    let (lo, hi) = o.solid.model.mesh.bounds();
    let (mut umin, mut vmin, mut umax, mut vmax) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for i in 0..8 {
        let corner = Vector::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        let (u, v, _) = cam.project(o.pose.transform_point(corner));
        umin = umin.min(u);
        vmin = vmin.min(v);
        umax = umax.max(u);
        vmax = vmax.max(v);
    }
    let clamp_u = |x: f32| (x.max(0.0) as u32).min(cam.k.width);
    let clamp_v = |x: f32| (x.max(0.0) as u32).min(cam.k.height);
    let (u0, v0) = (clamp_u(umin - margin as f32), clamp_v(vmin - margin as f32));
    let (u1, v1) = (
        clamp_u(umax + margin as f32 + 1.0),
        clamp_v(vmax + margin as f32 + 1.0),
    );
    (u0, v0, u1.saturating_sub(u0), v1.saturating_sub(v0))
}

/// A rendered frame as the depth view grasps are judged against (what is hidden behind a seen
/// surface).
pub fn depth_view(frame: &Frame, cam: &Camera) -> DepthView {
    DepthView::new(
        frame.depth_m.clone(),
        (frame.width, frame.height),
        frame.origin,
        &cam.k,
        cam.pose,
    )
}

/// World points (and their surface normals) of the pixels that saw `object` and have a reading.
pub fn object_points(frame: &Frame, cam: &Camera, object: usize) -> (Vec<Vector>, Vec<Vector>) {
    points_where(frame, cam, |o| o == object as i32)
}

/// World points (and their surface normals) of the pixels with a reading whose hit's object
/// index (-1 for the table) passes `keep`.
pub fn points_where(
    frame: &Frame,
    cam: &Camera,
    keep: impl Fn(i32) -> bool,
) -> (Vec<Vector>, Vec<Vector>) {
    let mut pts = Vec::new();
    let mut normals = Vec::new();
    for row in 0..frame.height {
        for col in 0..frame.width {
            let i = (row * frame.width + col) as usize;
            let (Some(hit), z) = (frame.hits[i], frame.depth_m[i]) else {
                continue;
            };
            if keep(hit.object) && z.is_finite() {
                pts.push(cam.unproject(
                    (frame.origin.0 + col) as f32,
                    (frame.origin.1 + row) as f32,
                    z,
                ));
                normals.push(hit.normal);
            }
        }
    }
    (pts, normals)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{objects, scene};
    use std::sync::Arc;

    fn box_scene(x: f32, y: f32) -> Scene {
        let model = Arc::new(objects::ObjectModel::new(
            "b".into(),
            "box".into(),
            objects::cuboid(0.08, 0.08, 0.1),
            "test".into(),
        ));
        Scene {
            objects: vec![scene::Placed {
                solid: objects::SolidObject::new(model).unwrap(),
                pose: Pose::from_translation(Vector::new(x, y, 0.0)),
            }],
        }
    }

    #[test]
    fn depth_of_a_known_box_matches_geometry_within_noise() {
        let s = box_scene(0.5, 0.0);
        let cam = Camera::looking_at(
            Intrinsics::xtion(),
            Vector::new(0.5, 0.0, 0.8),
            Vector::new(0.5001, 0.0, 0.0),
        );
        let exact = render(&s, &cam, None);
        let noisy = render(&s, &cam, Some(7));
        let centre = (240 * 640 + 320) as usize;
        // Camera 0.8 m above the table, box top at 0.1 m: 0.7 m to the top face.
        assert!(
            (exact.depth_m[centre] - 0.7).abs() < 1e-3,
            "{}",
            exact.depth_m[centre]
        );
        assert_eq!(exact.hits[centre].unwrap().object, 0);
        // The table beside the box: 0.8 m (corner of the image is further, off-axis rays are longer but z is the same).
        let side = (240 * 640 + 100) as usize;
        assert!(
            (exact.depth_m[side] - 0.8).abs() < 1e-3,
            "{}",
            exact.depth_m[side]
        );
        // Noise: the top face's pixels scatter with about sigma(0.7 m).
        let top: Vec<f32> = (0..noisy.depth_m.len())
            .filter(|i| {
                exact.hits[*i].is_some_and(|h| h.object == 0) && noisy.depth_m[*i].is_finite()
            })
            .map(|i| noisy.depth_m[i] - exact.depth_m[i])
            .collect();
        assert!(top.len() > 3000, "{} box pixels", top.len());
        let mean = top.iter().sum::<f32>() / top.len() as f32;
        let sd = (top.iter().map(|d| (d - mean).powi(2)).sum::<f32>() / top.len() as f32).sqrt();
        let sigma = noise_sigma(0.7);
        assert!(mean.abs() < 0.0005, "mean {mean}");
        assert!((sd - sigma).abs() < 0.5 * sigma, "sd {sd} vs sigma {sigma}");
        // Edges of the box lose some readings; the same seed renders the same frame.
        assert!(noisy.depth_m.iter().filter(|d| d.is_nan()).count() > 50);
        let again = render(&s, &cam, Some(7));
        assert!(
            noisy
                .depth_m
                .iter()
                .zip(&again.depth_m)
                .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
        );
    }

    #[test]
    fn object_points_back_project_onto_the_object() {
        let s = box_scene(0.5, 0.05);
        let cam = Camera::rig();
        let rect = object_rect(&s, &cam, 0, 4);
        let f = render_rect(&s, &cam, rect, None);
        let (pts, normals) = object_points(&f, &cam, 0);
        assert!(pts.len() > 300, "{}", pts.len());
        assert_eq!(pts.len(), normals.len());
        for p in &pts {
            assert!(
                (p.x - 0.5).abs() <= 0.0401
                    && (p.y - 0.05).abs() <= 0.0401
                    && p.z > -1e-3
                    && p.z <= 0.1001,
                "{p:?}"
            );
        }
    }
}
