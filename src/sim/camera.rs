//! The simulated depth camera: a [`Sensor`] (intrinsics, range, how it measures depth) at a
//! pose in the base frame, rendering depth by ray casting against the scene's meshes (parry's BVH
//! over each triangle mesh) and then imitating what that sensor does to depth.
//!
//! Two renders (documented in `docs/simulation.md`):
//! - the legacy render of the `xtion-rig` camera ([`Principle::Legacy`], the only one before
//!   2026-12-17, kept byte for byte so old logs regenerate): axial Gaussian noise with
//!   sigma(z) = 1.2 mm + 1.9 mm x (z - 0.4 m)^2 / m^2 (Nguyen, Izadi and Lovell, 2012), then
//!   millimetres; no reading at grazing angles (|cos| < 0.2), with probability 0.6 at depth
//!   edges (a 4-neighbour more than 2 cm away), or outside 0.35 to 3.5 m;
//! - the sensor render of every other camera (`sensor_depth`): the sensor's range and noise,
//!   no reading where its second viewpoint (projector or second stereo camera) is occluded, each
//!   object's [`Material`] drawn per scene (dark and glossy surfaces lose depth in patches),
//!   edge effects by principle (dropout, foreground fattening, flying pixels), and the sensor's
//!   quantisation.

use parry3d::{
    math::{Pose, Vector},
    query::{Ray, RayCast},
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::{
    scene::{Scene, TABLE_CENTRE, TABLE_HALF},
    sensor::{CameraChoice, Material, Principle, RigDistribution, SENSORS, Sensor},
};
use crate::{log::Intrinsics, perception::DepthView};

/// A camera: a sensor and the optical frame's pose in the base frame (z forward, x right, y down).
#[derive(Debug, Clone)]
pub struct Camera {
    pub sensor: Sensor,
    pub pose: Pose,
}

impl Camera {
    /// The legacy Xtion's optical frame at `eye` looking at `target`, image x to the right of
    /// the view (`eye` not straight above `target`).
    pub fn looking_at(k: Intrinsics, eye: Vector, target: Vector) -> Self {
        let sensor = Sensor {
            k,
            ..Sensor::xtion_legacy()
        };
        Self::with_sensor(sensor, eye, target)
    }

    /// `sensor` at `eye` looking at `target`, image up towards the world's up (`eye` not
    /// straight above `target`).
    pub fn with_sensor(sensor: Sensor, eye: Vector, target: Vector) -> Self {
        let pose = super::sensor::look_at_pose(eye, target, Vector::Z, 0.0)
            .expect("a view that is not vertical");
        Camera { sensor, pose }
    }

    /// The rig's camera (`xtion-rig`): 0.75 m above the table near the robot, looking at the
    /// workspace, with the legacy render.
    pub fn rig() -> Self {
        Self::looking_at(
            Intrinsics::xtion(),
            Vector::new(0.1, 0.0, 0.75),
            Vector::new(0.5, 0.0, 0.0),
        )
    }

    /// The camera `choice` gives for a scene whose objects stand about `target`: the rig's as
    /// it is (drawing nothing), else a sensor at a pose from the rig distribution (or the file's).
    pub fn choose(choice: &CameraChoice, target: Vector, rng: &mut impl Rng) -> Self {
        let rig = RigDistribution::default();
        match choice {
            CameraChoice::Rig => Self::rig(),
            CameraChoice::Any => {
                let sensor = Sensor::named(SENSORS[rng.random_range(0..SENSORS.len())])
                    .expect("a named sensor");
                let pose = rig.draw(&sensor, target, rng);
                Camera { sensor, pose }
            }
            CameraChoice::Sensor { sensor, pose } => Camera {
                pose: pose.unwrap_or_else(|| rig.draw(sensor, target, rng)),
                sensor: sensor.clone(),
            },
        }
    }

    /// The depth image's pinhole.
    pub fn k(&self) -> &Intrinsics {
        &self.sensor.k
    }

    /// The pinhole `(fx, fy, cx, cy)` in the `f32` the renderer computes in.
    fn pinhole(&self) -> (f32, f32, f32, f32) {
        let k = self.k();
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
    if let Some(seed) = noise_seed
        && cam.sensor.principle != Principle::Legacy
    {
        let (depth_m, hits) = sensor_depth(scene, cam, (u0, v0, w, h), hits, &exact, seed);
        return Frame {
            width: w,
            height: h,
            origin: (u0, v0),
            depth_m,
            hits,
        };
    }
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

/// Depth edges: the 4-neighbours more than 2 cm away (or without a hit) make a pixel an edge.
const EDGE_M: f32 = 0.02;
/// No reading where the ray meets the surface more obliquely than this cosine (about 78 degrees).
const GRAZING_COS: f32 = 0.2;
/// Side of the surface patches a material loses depth in (metres).
const PATCH_M: f32 = 0.006;

/// A uniform number in [0, 1) for a surface patch, the same for every pixel that sees it.
fn patch_uniform(seed: u64, object: i32, p: Vector) -> f32 {
    let cell = (p / PATCH_M).floor();
    let mut x = seed
        ^ (object as i64 as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (cell.x as i64 as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9)
        ^ (cell.y as i64 as u64).wrapping_mul(0x94d0_49bb_1331_11eb)
        ^ (cell.z as i64 as u64).wrapping_mul(0x2545_f491_4f6c_dd1d);
    // splitmix64's finaliser.
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 31;
    (x >> 40) as f32 / (1u64 << 24) as f32
}

/// Whether the straight line from `from` to `p` passes through an object before `p` (the
/// projector's shadow, or what the second stereo camera cannot see).
fn occluded(scene: &Scene, from: Vector, p: Vector) -> bool {
    let d = p - from;
    let len = d.length();
    if len < 1e-4 {
        return false;
    }
    let ray = Ray::new(from, d / len);
    let limit = len - 0.002;
    scene
        .objects
        .iter()
        .any(|o| o.solid.shape.intersects_ray(&o.pose, &ray, limit))
}

/// The material of each of the scene's objects in the sensor render with noise seed `seed`: the
/// catalogue's where it fixes one, else drawn (a draw per object either way, so fixing one
/// object's material leaves the others' as they were).
pub fn materials(scene: &Scene, seed: u64) -> Vec<Material> {
    let mut draw = ChaCha8Rng::seed_from_u64(seed ^ 0x6d61_7465_7269_616c);
    scene
        .objects
        .iter()
        .map(|o| {
            let drawn = Material::draw(&mut draw);
            o.model().material.unwrap_or(drawn)
        })
        .collect()
}

/// The sensor render (module doc): depth for every pixel of the rectangle from the exact hits,
/// and the hits as the sensor reports them (a fattened pixel takes the foreground's hit).
fn sensor_depth(
    scene: &Scene,
    cam: &Camera,
    (u0, v0, w, h): (u32, u32, u32, u32),
    mut hits: Vec<Option<Hit>>,
    exact: &[f32],
    seed: u64,
) -> (Vec<f32>, Vec<Option<Hit>>) {
    let sensor = &cam.sensor;
    let materials = materials(scene, seed);
    let second = sensor
        .second_viewpoint()
        .map(|o| cam.pose.transform_point(o));
    let (near, far) = sensor.range_m;
    let hits_ref = &hits;
    let materials = &materials;
    // Per pixel: the depth, and the pixel whose hit it reports when not its own.
    let out: Vec<(f32, Option<usize>)> = (0..h)
        .into_par_iter()
        .flat_map_iter(|row| {
            let mut rng = ChaCha8Rng::seed_from_u64(
                seed ^ (row as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            (0..w)
                .map(|col| {
                    let i = (row * w + col) as usize;
                    let Some(hit) = hits_ref[i] else {
                        return (f32::NAN, None);
                    };
                    let z = exact[i];
                    if !(near..=far).contains(&z) || hit.cos.abs() < GRAZING_COS {
                        return (f32::NAN, None);
                    }
                    let p = cam.unproject((u0 + col) as f32, (v0 + row) as f32, z);
                    if second.is_some_and(|o| occluded(scene, o, p)) {
                        return (f32::NAN, None);
                    }
                    let material =
                        usize::try_from(hit.object).map_or(Material::Matte, |o| materials[o]);
                    let loss = material.loss(z, hit.cos);
                    if loss > 0.0 && patch_uniform(seed, hit.object, p) < loss {
                        return (f32::NAN, None);
                    }
                    // Whether any 4-neighbour makes this an edge, and the nearest 4-neighbour
                    // if it is the edge's foreground.
                    let at = |dr: i64, dc: i64| {
                        let (r, c) = (row as i64 + dr, col as i64 + dc);
                        (r >= 0 && c >= 0 && r < h as i64 && c < w as i64)
                            .then(|| (r as u32 * w + c as u32) as usize)
                    };
                    let edge = [(0, -1), (0, 1), (-1, 0), (1, 0)].iter().any(|&(dr, dc)| {
                        at(dr, dc)
                            .is_some_and(|j| !exact[j].is_finite() || (exact[j] - z).abs() > EDGE_M)
                    });
                    let mut sigma = sensor.sigma(z);
                    let mut reported = z;
                    let mut adopt = None;
                    if edge {
                        let front = [(0, -1), (0, 1), (-1, 0), (1, 0)]
                            .iter()
                            .filter_map(|&(dr, dc)| at(dr, dc))
                            .filter(|&j| exact[j].is_finite() && z - exact[j] > EDGE_M)
                            .min_by(|&a, &b| exact[a].total_cmp(&exact[b]));
                        let u: f32 = rng.random_range(0.0..1.0);
                        match sensor.principle {
                            Principle::StructuredLight { .. } | Principle::Legacy => {
                                if u < 0.5 {
                                    return (f32::NAN, None);
                                }
                            }
                            Principle::ActiveStereo { .. } => {
                                if u < 0.25 {
                                    return (f32::NAN, None);
                                }
                                if u < 0.6
                                    && let Some(j) = front
                                {
                                    reported = exact[j];
                                    sigma = sensor.sigma(reported);
                                    adopt = Some(j);
                                }
                            }
                            Principle::TimeOfFlight { .. } => {
                                if u < 0.15 {
                                    return (f32::NAN, None);
                                }
                                // A mixed pixel: somewhere between the two surfaces.
                                let other = [(0, -1), (0, 1), (-1, 0), (1, 0)]
                                    .iter()
                                    .filter_map(|&(dr, dc)| at(dr, dc))
                                    .filter(|&j| exact[j].is_finite())
                                    .max_by(|&a, &b| {
                                        (exact[a] - z).abs().total_cmp(&(exact[b] - z).abs())
                                    });
                                if u < 0.55
                                    && let Some(j) = other
                                {
                                    let t: f32 = rng.random_range(0.2..0.8);
                                    reported = z + t * (exact[j] - z);
                                }
                            }
                        }
                    }
                    if matches!(sensor.principle, Principle::TimeOfFlight { .. })
                        && material == Material::Dark
                    {
                        // A weak echo: noisier rather than lost.
                        sigma *= 3.0;
                    }
                    let noisy = reported
                        + Normal::new(0.0, sigma)
                            .expect("positive sigma")
                            .sample(&mut rng);
                    (sensor.quantise(noisy), adopt)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let depth = out.iter().map(|o| o.0).collect();
    for (i, (_, adopt)) in out.iter().enumerate() {
        if let Some(j) = adopt {
            hits[i] = hits[*j].map(|hit| Hit {
                z: exact[*j],
                ..hit
            });
        }
    }
    (depth, hits)
}

/// Renders the full image.
pub fn render(scene: &Scene, cam: &Camera, noise_seed: Option<u64>) -> Frame {
    render_rect(
        scene,
        cam,
        (0, 0, cam.k().width, cam.k().height),
        noise_seed,
    )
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
    let clamp_u = |x: f32| (x.max(0.0) as u32).min(cam.k().width);
    let clamp_v = |x: f32| (x.max(0.0) as u32).min(cam.k().height);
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
        cam.k(),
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

#[cfg(test)]
mod sensor_tests {
    use super::*;
    use crate::sim::{objects, scene};
    use std::sync::Arc;

    fn box_at(x: f32) -> Scene {
        let model = Arc::new(objects::ObjectModel::new(
            "b".into(),
            "box".into(),
            objects::cuboid(0.06, 0.08, 0.12),
            "test".into(),
        ));
        Scene {
            objects: vec![scene::Placed {
                solid: objects::SolidObject::new(model).unwrap(),
                pose: Pose::from_translation(Vector::new(x, 0.0, 0.0)),
            }],
        }
    }

    /// A camera 0.75 m above (0.5, 0, 0) looking nearly straight down, image x along -y.
    fn above(name: &str) -> Camera {
        Camera::with_sensor(
            Sensor::named(name).unwrap(),
            Vector::new(0.499, 0.0, 0.75),
            Vector::new(0.5, 0.0, 0.0),
        )
    }

    /// A seed whose scene has `m` as the box's material.
    fn seed_with(s: &Scene, m: Material) -> u64 {
        (1..).find(|seed| materials(s, *seed)[0] == m).unwrap()
    }

    fn box_pixels(f: &Frame) -> (usize, usize) {
        let all: Vec<usize> = (0..f.hits.len())
            .filter(|i| f.hits[*i].is_some_and(|h| h.object == 0))
            .collect();
        let seen = all.iter().filter(|i| f.depth_m[**i].is_finite()).count();
        (all.len(), seen)
    }

    #[test]
    fn a_stereo_camera_loses_the_table_on_the_side_its_second_camera_cannot_see() {
        let s = box_at(0.5);
        for (name, shadowed) in [
            ("d435-640", true),
            ("primesense", true),
            ("azure-kinect-nfov", false),
        ] {
            let cam = above(name);
            let seed = seed_with(&s, Material::Matte);
            let f = render(&s, &cam, Some(seed));
            // Holes on the table beside the box, left and right of it along the image rows.
            let (w, h) = (f.width as usize, f.height as usize);
            let (mut left, mut right) = (0, 0);
            for row in 0..h {
                let cols: Vec<usize> = (0..w)
                    .filter(|c| f.hits[row * w + c].is_some_and(|hit| hit.object == 0))
                    .collect();
                let (Some(&c0), Some(&c1)) = (cols.first(), cols.last()) else {
                    continue;
                };
                let hole = |c: usize| {
                    f.hits[row * w + c].is_some_and(|hit| hit.object == -1)
                        && f.depth_m[row * w + c].is_nan()
                };
                left += (c0.saturating_sub(30)..c0).filter(|c| hole(*c)).count();
                right += (c1 + 1..(c1 + 31).min(w)).filter(|c| hole(*c)).count();
            }
            if shadowed {
                assert!(
                    left > 10 * right.max(10),
                    "{name}: {left} left, {right} right"
                );
            } else {
                assert!(
                    left < 3 * right.max(30),
                    "{name}: {left} left, {right} right"
                );
            }
        }
    }

    #[test]
    fn dark_and_glossy_objects_lose_depth_in_patches_and_matte_ones_do_not() {
        let s = box_at(0.5);
        let cam = above("d415-640");
        let share = |m: Material| {
            let (all, seen) = box_pixels(&render(&s, &cam, Some(seed_with(&s, m))));
            1.0 - seen as f64 / all as f64
        };
        let (matte, dark, glossy) = (
            share(Material::Matte),
            share(Material::Dark),
            share(Material::Glossy),
        );
        assert!(matte < 0.1, "matte {matte}");
        assert!(dark > matte + 0.15, "dark {dark} matte {matte}");
        // Seen from above, the box's top faces the camera: a glossy top saturates.
        assert!(glossy > matte + 0.3, "glossy {glossy} matte {matte}");
    }

    #[test]
    fn sensor_noise_follows_its_model_and_the_same_seed_renders_the_same_frame() {
        let s = box_at(0.5);
        for name in ["d435-640", "d415-1280", "azure-kinect-nfov", "primesense"] {
            let cam = above(name);
            let seed = seed_with(&s, Material::Matte);
            let exact = render(&s, &cam, None);
            let noisy = render(&s, &cam, Some(seed));
            let w = exact.width as usize;
            let on_top = |i: usize| {
                exact
                    .hits
                    .get(i)
                    .copied()
                    .flatten()
                    .is_some_and(|h| h.object == 0 && h.normal.z > 0.99)
            };
            // The top face away from its edges (where edge effects, not noise, decide).
            let top: Vec<f32> = (w + 1..exact.hits.len() - w - 1)
                .filter(|i| {
                    [*i - w - 1, *i - w + 1, *i + w - 1, *i + w + 1, *i]
                        .iter()
                        .all(|j| on_top(*j))
                        && noisy.depth_m[*i].is_finite()
                        && noisy.hits[*i].is_some_and(|h| h.object == 0)
                })
                .map(|i| noisy.depth_m[i] - exact.depth_m[i])
                .collect();
            assert!(top.len() > 1000, "{name}: {}", top.len());
            let mean = top.iter().sum::<f32>() / top.len() as f32;
            let sd =
                (top.iter().map(|d| (d - mean).powi(2)).sum::<f32>() / top.len() as f32).sqrt();
            // The sensor's sigma with its rounding to millimetres (or the disparity grid).
            let sigma = cam.sensor.sigma(0.63);
            let rounding = if name == "primesense" { 0.0016 } else { 0.001 } / 12f32.sqrt();
            let expected = (sigma * sigma + rounding * rounding).sqrt();
            assert!(mean.abs() < 0.0006, "{name}: mean {mean}");
            assert!(
                (sd - expected).abs() < 0.5 * expected,
                "{name}: sd {sd} expected {expected}"
            );
            let again = render(&s, &cam, Some(seed));
            assert!(
                noisy
                    .depth_m
                    .iter()
                    .zip(&again.depth_m)
                    .all(|(a, b)| a == b || (a.is_nan() && b.is_nan()))
            );
            assert_eq!(noisy.hits, again.hits);
        }
    }

    #[test]
    fn edges_fatten_on_a_stereo_camera_and_fly_on_a_time_of_flight_one() {
        let s = box_at(0.5);
        let (top, table) = (0.63, 0.75);
        // Stereo: the box's silhouette grows (table pixels report the box's depth and hit).
        let cam = above("d435-aligned-640");
        let seed = seed_with(&s, Material::Matte);
        let exact = box_pixels(&render(&s, &cam, None)).0;
        let fattened = box_pixels(&render(&s, &cam, Some(seed))).0;
        assert!(fattened > exact + 20, "{fattened} vs {exact}");
        // Time of flight: readings between the box's top and the table, far from both.
        let cam = above("azure-kinect-nfov");
        let f = render(&s, &cam, Some(seed));
        let flying = f
            .depth_m
            .iter()
            .filter(|z| z.is_finite() && **z > top + 0.02 && **z < table - 0.02)
            .count();
        assert!(flying > 20, "{flying}");
        // The legacy render has neither.
        let legacy = render(
            &s,
            &Camera::looking_at(
                Intrinsics::xtion(),
                Vector::new(0.499, 0.0, 0.75),
                Vector::new(0.5, 0.0, 0.0),
            ),
            Some(seed),
        );
        let flying = legacy
            .depth_m
            .iter()
            .filter(|z| z.is_finite() && **z > top + 0.02 && **z < table - 0.02)
            .count();
        assert_eq!(flying, 0);
    }
}
