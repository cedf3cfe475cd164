//! Rendered depth against real depth (`graspcaps evaluate --sensors DIR`): for every log of a
//! real-frame folder (`tests/data/real-frames/`), the real frame and two renders of a stand-in
//! scene seen by the same camera (its intrinsics and calibrated pose from the log), one with the
//! legacy render and one with the sensor model of the frame's camera, measured the same way:
//!
//! - **holes at objects**: the share of pixels on or within [`NEAR_PX`] of an object (the
//!   person's mask; the render's truth) with no reading;
//! - **table holes**: the share of table pixels (at least [`CLEAR_PX`] from any object, whose ray
//!   meets the table within [`TABLE_RADIUS_M`] of the objects) with no reading;
//! - **table noise**: the robust spread (1.4826 x the median absolute deviation) of those table
//!   pixels' heights above the calibrated table plane, per range;
//! - **mixed pixels**: the share of depth-edge pixels (its two neighbours across the edge more
//!   than [`EDGE_M`] apart, each continued within 1 cm by the next pixel out) whose depth lies
//!   between those two, more than 1 cm from both, on or within [`NEAR_PX`] of an object.
//!
//! The stand-in scene puts, at each marked object's `grasp` event, the first built-in object of
//! the person's class (the frames' own objects have no meshes); the figures compare how the
//! sensors behave, not the scenes.

use std::path::Path;

use nalgebra::{Isometry3, Point3};
use parry3d::math::{Pose, Rotation, Vector};
use serde::Serialize;

use crate::{
    geom,
    log::{Intrinsics, ReadOptions, TrialLog},
    real_frames::{self, RealError},
    sim::{
        camera::{self, Camera},
        objects::SolidObject,
        objects::builtin_catalog,
        scene::{Placed, Scene},
        sensor::{Material, Sensor},
    },
};

/// Pixels around an object counted as at the object.
pub const NEAR_PX: i64 = 3;
/// Pixels from any object a table pixel keeps.
pub const CLEAR_PX: i64 = 10;
/// Radius around the objects' centre within which table pixels are measured (metres).
pub const TABLE_RADIUS_M: f64 = 0.25;
/// A depth edge: neighbours further apart than this (metres).
pub const EDGE_M: f32 = 0.03;
/// Range bands of the table noise (metres, upper bounds).
pub const BANDS: [f32; 3] = [0.5, 0.8, f32::INFINITY];

/// The figures of one depth frame (module doc).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DepthStats {
    pub holes_at_objects: f64,
    pub table_holes: f64,
    /// Robust spread of the table's heights (millimetres) per range band ([`BANDS`]), `None`
    /// where the band has fewer than 200 table pixels.
    pub table_noise_mm: Vec<Option<f64>>,
    pub mixed_pixels: f64,
}

/// One frame: the real frame's figures and each render's.
#[derive(Debug, Clone, Serialize)]
pub struct FrameComparison {
    pub frame: String,
    pub size: (u32, u32),
    /// The sensor model of the second render.
    pub sensor: String,
    pub real: DepthStats,
    pub legacy: DepthStats,
    pub sensor_render: DepthStats,
    /// The sensor render with every object matte: the holes the sensor's geometry makes
    /// (shadows, edges, range) without those of dark and glossy materials.
    pub sensor_matte: DepthStats,
}

/// The sensor model for a real frame: a RealSense D435 aligned to colour at the frame's width.
pub fn sensor_for(k: &Intrinsics) -> Sensor {
    let name = if k.width >= 1000 {
        "d435-aligned-1280"
    } else {
        "d435-aligned-640"
    };
    Sensor {
        k: k.clone(),
        ..Sensor::named(name).expect("a named sensor")
    }
}

/// Measures a depth frame (metres, NaN or 0 = no reading) seen with `k` at `pose` (base <-
/// optical, the table at z = 0), `object(i)` saying whether pixel i is an object's and `centre`
/// the objects' centre on the table.
pub fn stats(
    depth: &[f32],
    k: &Intrinsics,
    pose: &Isometry3<f64>,
    object: &dyn Fn(usize) -> bool,
    centre: [f64; 2],
) -> DepthStats {
    let (w, h) = (k.width as i64, k.height as i64);
    let reading = |i: usize| depth[i].is_finite() && depth[i] > 0.0;
    // Distance (in pixels, chessboard) to the nearest object pixel, up to CLEAR_PX + 1.
    let far = CLEAR_PX + 1;
    let mut dist: Vec<i64> = (0..depth.len())
        .map(|i| if object(i) { 0 } else { far })
        .collect();
    // Two chessboard-distance passes.
    for pass in 0..2 {
        let order: Box<dyn Iterator<Item = i64>> = if pass == 0 {
            Box::new(0..w * h)
        } else {
            Box::new((0..w * h).rev())
        };
        for i in order {
            let (r, c) = (i / w, i % w);
            let mut best = dist[i as usize];
            for (dr, dc) in [
                (-1, -1),
                (-1, 0),
                (-1, 1),
                (0, -1),
                (0, 1),
                (1, -1),
                (1, 0),
                (1, 1),
            ] {
                let (rr, cc) = (r + dr, c + dc);
                if rr >= 0 && cc >= 0 && rr < h && cc < w {
                    best = best.min(dist[(rr * w + cc) as usize] + 1);
                }
            }
            dist[i as usize] = best.min(far);
        }
    }
    let (mut near, mut near_holes) = (0usize, 0usize);
    let (mut table, mut table_holes) = (0usize, 0usize);
    let mut heights: Vec<Vec<f32>> = vec![Vec::new(); BANDS.len()];
    let origin = pose.translation.vector;
    for v in 0..h {
        for u in 0..w {
            let i = (v * w + u) as usize;
            if dist[i] <= NEAR_PX {
                near += 1;
                near_holes += usize::from(!reading(i));
                continue;
            }
            if dist[i] <= CLEAR_PX {
                continue;
            }
            let ray = (u as f64 - k.cx) / k.fx;
            let ray_y = (v as f64 - k.cy) / k.fy;
            let dir = pose.rotation * nalgebra::Vector3::new(ray, ray_y, 1.0);
            if dir.z >= -1e-6 {
                continue;
            }
            let t = -origin.z / dir.z;
            let hit = origin + t * dir;
            if (hit.x - centre[0]).hypot(hit.y - centre[1]) > TABLE_RADIUS_M {
                continue;
            }
            table += 1;
            if !reading(i) {
                table_holes += 1;
                continue;
            }
            let z = depth[i] as f64;
            let p = pose * Point3::new(ray * z, ray_y * z, z);
            if let Some(b) = BANDS.iter().position(|b| (z as f32) < *b) {
                heights[b].push(p.z as f32);
            }
        }
    }
    let table_noise_mm = heights
        .iter_mut()
        .map(|hs| (hs.len() >= 200).then(|| 1000.0 * robust_spread(hs) as f64))
        .collect();
    // Mixed pixels across the objects' depth edges, along rows and columns: an edge is a jump of more than
    // EDGE_M between the pixels either side whose own outer neighbours continue them within
    // 1 cm (a steep plane, whose depth changes fast from pixel to pixel, is no edge).
    let (mut edges, mut mixed) = (0usize, 0usize);
    for v in 2..h - 2 {
        for u in 2..w - 2 {
            let i = (v * w + u) as usize;
            if !reading(i) || dist[i] > NEAR_PX {
                continue;
            }
            let z = depth[i];
            let mut is_edge = false;
            let mut is_mixed = false;
            for step in [1usize, w as usize] {
                let (a, b, a2, b2) = (i - step, i + step, i - 2 * step, i + 2 * step);
                if ![a, b, a2, b2].iter().all(|j| reading(*j)) {
                    continue;
                }
                let flat_sides =
                    (depth[a] - depth[a2]).abs() < 0.01 && (depth[b] - depth[b2]).abs() < 0.01;
                let (lo, hi) = (depth[a].min(depth[b]), depth[a].max(depth[b]));
                if flat_sides && hi - lo > EDGE_M {
                    is_edge = true;
                    is_mixed |= z > lo + 0.01 && z < hi - 0.01;
                }
            }
            edges += usize::from(is_edge);
            mixed += usize::from(is_mixed);
        }
    }
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    DepthStats {
        holes_at_objects: share(near_holes, near),
        table_holes: share(table_holes, table),
        table_noise_mm,
        mixed_pixels: share(mixed, edges),
    }
}

/// 1.4826 x the median absolute deviation.
fn robust_spread(v: &mut [f32]) -> f32 {
    let median = |v: &mut [f32]| {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let m = median(v);
    let mut dev: Vec<f32> = v.iter().map(|x| (x - m).abs()).collect();
    1.4826 * median(&mut dev)
}

/// Compares every log of `dir` (module doc); `seed` drives the renders' noise.
pub fn compare(dir: &Path, seed: u64) -> Result<Vec<FrameComparison>, RealError> {
    let catalog = builtin_catalog();
    let mut out = Vec::new();
    for (path, mask_path) in real_frames::logs(dir)? {
        let log_error = |source| RealError::Log {
            path: path.clone(),
            source,
        };
        let log = TrialLog::open(&path, &ReadOptions::default()).map_err(log_error)?;
        let mask = real_frames::read_mask(&mask_path)?;
        let Some(first) = log.attempts.first() else {
            continue;
        };
        let problem = |problem: &str| RealError::Truth {
            path: path.clone(),
            attempt: first.attempt,
            problem: problem.into(),
        };
        let depth = log.depth_image(first).map_err(log_error)?;
        let k = first
            .intrinsics
            .clone()
            .ok_or_else(|| problem("no camera info"))?;
        let pose = first.camera_pose.ok_or_else(|| problem("no camera pose"))?;
        // The stand-in scene: per attempt, its class's first built-in object at its grasp.
        let mut objects = Vec::new();
        for a in &log.attempts {
            let (Some(g), Some(id)) = (&a.executed_grasp, &a.object_id) else {
                continue;
            };
            let class = a
                .objects
                .iter()
                .find(|o| &o.id == id)
                .map_or("box", |o| o.class.as_str());
            let model = catalog
                .iter()
                .find(|m| m.class == class)
                .unwrap_or(&catalog[0]);
            let solid = SolidObject::new(std::sync::Arc::clone(model))
                .map_err(|e| problem(&e.to_string()))?;
            let yaw = (a.attempt as f32 * 1.3).rem_euclid(std::f32::consts::TAU);
            objects.push(Placed {
                solid,
                pose: Pose::from_parts(
                    Vector::new(g.position[0] as f32, g.position[1] as f32, 0.0),
                    Rotation::from_rotation_z(yaw),
                ),
            });
        }
        if objects.is_empty() {
            continue;
        }
        let centre =
            objects.iter().map(|o| o.pose.translation).sum::<Vector>() / objects.len() as f32;
        let centre = [centre.x as f64, centre.y as f64];
        // The same scene with every object matte.
        let matte = Scene {
            objects: objects
                .iter()
                .map(|o| {
                    let mut model = (**o.model()).clone();
                    model.material = Some(Material::Matte);
                    SolidObject::new(std::sync::Arc::new(model)).map(|solid| Placed {
                        solid,
                        pose: o.pose,
                    })
                })
                .collect::<Result<_, _>>()
                .map_err(|e| problem(&e.to_string()))?,
        };
        let scene = Scene { objects };
        let labels = &mask.labels;
        let real = stats(
            &depth.depth_m,
            &k,
            &pose,
            &|i| labels.get(i).is_some_and(|l| *l > 0),
            centre,
        );
        let cam_pose = geom::pose(&pose);
        let render = |sensor: Sensor, scene: &Scene| {
            let cam = Camera {
                sensor,
                pose: cam_pose,
            };
            let f = camera::render(scene, &cam, Some(seed));
            let hits = &f.hits;
            stats(
                &f.depth_m,
                &k,
                &pose,
                &|i| hits[i].is_some_and(|h| h.object >= 0),
                centre,
            )
        };
        let legacy = render(
            Sensor {
                k: k.clone(),
                ..Sensor::xtion_legacy()
            },
            &scene,
        );
        let sensor = sensor_for(&k);
        let name = sensor.name.clone();
        let sensor_render = render(sensor.clone(), &scene);
        let sensor_matte = render(sensor, &matte);
        out.push(FrameComparison {
            frame: path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            size: (k.width, k.height),
            sensor: name,
            real,
            legacy,
            sensor_render,
            sensor_matte,
        });
    }
    Ok(out)
}

fn pct(x: f64) -> String {
    format!("{:5.1}%", 100.0 * x)
}

fn mm(x: Option<f64>) -> String {
    x.map_or("    -".into(), |x| format!("{x:5.1}"))
}

/// The comparison as a table: per frame, then the means over the frames.
pub fn text(frames: &[FrameComparison]) -> String {
    let mut s = String::from(
        "frame                               size       depth       holes@obj  table holes  noise<0.5m  0.5-0.8m  >0.8m  mixed@edges\n",
    );
    let row = |s: &mut String, frame: &str, size: String, what: &str, d: &DepthStats| {
        s.push_str(&format!(
            "{:<35} {:<10} {:<11} {:>9}  {:>11}  {:>10}  {:>8}  {:>5}  {:>11}\n",
            frame,
            size,
            what,
            pct(d.holes_at_objects),
            pct(d.table_holes),
            mm(d.table_noise_mm[0]),
            mm(d.table_noise_mm[1]),
            mm(d.table_noise_mm[2]),
            pct(d.mixed_pixels)
        ));
    };
    for f in frames {
        let size = format!("{}x{}", f.size.0, f.size.1);
        row(&mut s, &f.frame, size, "real", &f.real);
        row(&mut s, "", String::new(), "legacy", &f.legacy);
        row(&mut s, "", String::new(), "sensor", &f.sensor_render);
        row(&mut s, "", String::new(), "all matte", &f.sensor_matte);
    }
    let mean = |pick: &dyn Fn(&FrameComparison) -> &DepthStats| {
        let n = frames.len().max(1) as f64;
        let band = |b: usize| {
            let v: Vec<f64> = frames
                .iter()
                .filter_map(|f| pick(f).table_noise_mm[b])
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        DepthStats {
            holes_at_objects: frames.iter().map(|f| pick(f).holes_at_objects).sum::<f64>() / n,
            table_holes: frames.iter().map(|f| pick(f).table_holes).sum::<f64>() / n,
            table_noise_mm: (0..BANDS.len()).map(band).collect(),
            mixed_pixels: frames.iter().map(|f| pick(f).mixed_pixels).sum::<f64>() / n,
        }
    };
    let all = format!("mean of {} frames", frames.len());
    row(&mut s, &all, String::new(), "real", &mean(&|f| &f.real));
    row(&mut s, "", String::new(), "legacy", &mean(&|f| &f.legacy));
    row(
        &mut s,
        "",
        String::new(),
        "sensor",
        &mean(&|f| &f.sensor_render),
    );
    row(
        &mut s,
        "",
        String::new(),
        "all matte",
        &mean(&|f| &f.sensor_matte),
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_table_has_no_noise_and_holes_count_where_they_are() {
        let k = Intrinsics {
            width: 40,
            height: 30,
            fx: 40.0,
            fy: 40.0,
            cx: 19.5,
            cy: 14.5,
            ..Intrinsics::xtion()
        };
        // Looking straight down from 0.6 m: every pixel sees the table at 0.6 m.
        let pose = Isometry3::new(
            nalgebra::Vector3::new(0.0, 0.0, 0.6),
            nalgebra::Vector3::new(std::f64::consts::PI, 0.0, 0.0),
        );
        let mut depth = vec![0.6f32; 40 * 30];
        // An "object" in the middle, with a hole in it, and one hole on the table.
        let object = |i: usize| (i % 40).abs_diff(20) < 3 && (i / 40).abs_diff(15) < 3;
        depth[15 * 40 + 20] = f32::NAN;
        depth[8 * 40 + 6] = 0.0;
        let s = stats(&depth, &k, &pose, &object, [0.0, 0.0]);
        assert!(
            s.holes_at_objects > 0.0 && s.holes_at_objects < 0.05,
            "{s:?}"
        );
        assert!(s.table_holes > 0.0 && s.table_holes < 0.01, "{s:?}");
        assert_eq!(s.table_noise_mm[1], Some(0.0));
        assert_eq!(s.mixed_pixels, 0.0);
    }
}
