//! Depth frame to object clouds: back-projection into the base frame, table removal by RANSAC
//! plane fitting, and Euclidean segmentation of what stands on the table (voxel connectivity).

use std::collections::{HashMap, VecDeque};

use nalgebra::{Isometry3, Matrix3, Point3, RealField, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::PerceptionError;
use crate::log::{DepthImage, Intrinsics};

/// Points in the base frame with the pixel each came from (every `stride`-th pixel of the
/// image, in both directions).
#[derive(Debug, Clone, Default)]
pub struct Cloud {
    pub points: Vec<[f32; 3]>,
    pub pixels: Vec<(u32, u32)>,
    pub stride: u32,
    /// The camera's focal length (pixels; the smaller of fx and fy), 0 where unknown.
    pub focal: f32,
}

/// Back-projects every `stride`-th pixel with a reading (pinhole, no undistortion) and moves it
/// into the base frame with `camera_pose` (base <- optical).
pub fn depth_to_cloud(
    depth: &DepthImage,
    k: &Intrinsics,
    camera_pose: &Isometry3<f64>,
    stride: u32,
) -> Result<Cloud, PerceptionError> {
    if depth.width != k.width || depth.height != k.height {
        return Err(PerceptionError::SizeMismatch {
            depth: (depth.width, depth.height),
            info: (k.width, k.height),
        });
    }
    let stride = stride.max(1);
    let mut cloud = Cloud {
        stride,
        focal: k.fx.min(k.fy) as f32,
        ..Cloud::default()
    };
    for v in (0..depth.height).step_by(stride as usize) {
        for u in (0..depth.width).step_by(stride as usize) {
            let z = depth.depth_m[(v * depth.width + u) as usize];
            if !z.is_finite() || z <= 0.0 {
                continue;
            }
            let z = z as f64;
            let c = Point3::new(
                (u as f64 - k.cx) / k.fx * z,
                (v as f64 - k.cy) / k.fy * z,
                z,
            );
            let p = camera_pose * c;
            cloud.points.push([p.x as f32, p.y as f32, p.z as f32]);
            cloud.pixels.push((u, v));
        }
    }
    if cloud.points.is_empty() {
        return Err(PerceptionError::NoReadings);
    }
    Ok(cloud)
}

/// A plane `n . p = d` with unit normal pointing up (towards +z of the base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub normal: [f32; 3],
    pub d: f32,
}

impl Plane {
    pub fn height(&self, p: &[f32; 3]) -> f32 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] - self.d
    }
}

/// Fits the table: the RANSAC plane (1 cm inlier band, `iterations` tries) with the most inliers
/// among planes within 30 degrees of horizontal, refined by least squares over its inliers.
pub fn fit_table(points: &[[f32; 3]], iterations: usize, seed: u64) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let v = |p: &[f32; 3]| Vector3::new(p[0], p[1], p[2]);
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..iterations {
        let (a, b, c) = (
            v(&points[rng.random_range(0..points.len())]),
            v(&points[rng.random_range(0..points.len())]),
            v(&points[rng.random_range(0..points.len())]),
        );
        let mut n = (b - a).cross(&(c - a));
        if n.norm() < 1e-9 {
            continue;
        }
        n.normalize_mut();
        if n.z < 0.0 {
            n = -n;
        }
        if n.z < 30f32.to_radians().cos() {
            continue;
        }
        let plane = Plane {
            normal: [n.x, n.y, n.z],
            d: n.dot(&a),
        };
        let inliers = points
            .iter()
            .step_by(4)
            .filter(|p| plane.height(p).abs() < 0.01)
            .count();
        if best.is_none_or(|(k, _)| inliers > k) {
            best = Some((inliers, plane));
        }
    }
    // Least-squares refinement over the points within 4 mm (objects standing on the table stay out):
    // the plane through their centroid normal to the
    // direction of least spread.
    let (_, plane) = best?;
    let inliers: Vec<Vector3<f32>> = points
        .iter()
        .filter(|p| plane.height(p).abs() < 0.004)
        .map(v)
        .collect();
    if inliers.len() < 3 {
        return Some(plane);
    }
    let (c, cov) = scatter(&inliers);
    let eig = nalgebra::SymmetricEigen::new(cov);
    let k = eig.eigenvalues.imin();
    let mut n: Vector3<f32> = eig.eigenvectors.column(k).into_owned();
    if n.z < 0.0 {
        n = -n;
    }
    Some(Plane {
        normal: [n.x, n.y, n.z],
        d: n.dot(&c),
    })
}

/// The centroid of `pts` and their scatter about it (the sum of the offsets' outer products;
/// divided by the count, their covariance): what every plane and principal axis fitted to
/// points in perception starts from. The centroid of no points is the origin.
pub fn scatter<T: RealField + Copy>(pts: &[Vector3<T>]) -> (Vector3<T>, Matrix3<T>) {
    let mean =
        pts.iter().sum::<Vector3<T>>() / nalgebra::convert::<f64, T>(pts.len().max(1) as f64);
    let m = pts.iter().fold(Matrix3::zeros(), |m, p| {
        m + (p - mean) * (p - mean).transpose()
    });
    (mean, m)
}

/// Indices of the points more than `above` metres over the plane.
pub fn above_table(points: &[[f32; 3]], plane: &Plane, above: f32) -> Vec<usize> {
    (0..points.len())
        .filter(|i| plane.height(&points[*i]) > above)
        .collect()
}

/// Euclidean clusters of the given points: voxels of `voxel` metres, connected through their 26
/// neighbours. Clusters smaller than `min_points` are dropped; the rest come largest first.
pub fn segment(
    points: &[[f32; 3]],
    indices: &[usize],
    voxel: f32,
    min_points: usize,
) -> Vec<Vec<usize>> {
    let key = |p: &[f32; 3]| {
        (
            (p[0] / voxel).floor() as i32,
            (p[1] / voxel).floor() as i32,
            (p[2] / voxel).floor() as i32,
        )
    };
    let mut cells: HashMap<(i32, i32, i32), Vec<usize>> = HashMap::new();
    for &i in indices {
        cells.entry(key(&points[i])).or_default().push(i);
    }
    let mut seen: HashMap<(i32, i32, i32), bool> = HashMap::new();
    let mut clusters = Vec::new();
    for &start in cells.keys() {
        if seen.contains_key(&start) {
            continue;
        }
        seen.insert(start, true);
        let mut queue = VecDeque::from([start]);
        let mut members = Vec::new();
        while let Some(c) = queue.pop_front() {
            members.extend_from_slice(&cells[&c]);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let n = (c.0 + dx, c.1 + dy, c.2 + dz);
                        if cells.contains_key(&n) && !seen.contains_key(&n) {
                            seen.insert(n, true);
                            queue.push_back(n);
                        }
                    }
                }
            }
        }
        if members.len() >= min_points {
            members.sort_unstable();
            clusters.push(members);
        }
    }
    clusters.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Vec<[f32; 3]> {
        let mut pts = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                pts.push([0.3 + i as f32 * 0.01, -0.3 + j as f32 * 0.01, 0.0]);
            }
        }
        // Two objects: a 4 cm cube at (0.5, 0) and a 3 cm one at (0.7, 0.2).
        for (cx, cy, s) in [(0.5f32, 0.0f32, 0.04f32), (0.7, 0.2, 0.03)] {
            for i in 0..8 {
                for j in 0..8 {
                    for k in 1..8 {
                        pts.push([
                            cx + s * (i as f32 / 7.0 - 0.5),
                            cy + s * (j as f32 / 7.0 - 0.5),
                            s * k as f32 / 7.0,
                        ]);
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn table_removed_and_objects_separated() {
        let pts = scene();
        let plane = fit_table(&pts, 200, 1).unwrap();
        assert!(plane.normal[2] > 0.999 && plane.d.abs() < 1e-3, "{plane:?}");
        let above = above_table(&pts, &plane, 0.003);
        assert_eq!(above.len(), 2 * 8 * 8 * 7);
        let clusters = segment(&pts, &above, 0.01, 20);
        assert_eq!(clusters.len(), 2);
        assert_eq!(clusters[0].len(), 448);
        let x = clusters[1].iter().map(|i| pts[*i][0]).sum::<f32>() / clusters[1].len() as f32;
        assert!((x - 0.7).abs() < 0.01);
    }

    #[test]
    fn nan_depth_is_skipped_and_all_nan_is_an_error() {
        let k = Intrinsics {
            width: 2,
            height: 2,
            fx: 1.0,
            fy: 1.0,
            cx: 0.5,
            cy: 0.5,
            distortion_model: String::new(),
            d: vec![],
            frame_id: String::new(),
        };
        let mut d = DepthImage {
            width: 2,
            height: 2,
            frame_id: String::new(),
            stamp_ns: 0,
            depth_m: vec![f32::NAN; 4],
        };
        let pose = Isometry3::identity();
        assert_eq!(
            depth_to_cloud(&d, &k, &pose, 1).unwrap_err(),
            PerceptionError::NoReadings
        );
        d.depth_m[3] = 1.0;
        let c = depth_to_cloud(&d, &k, &pose, 1).unwrap();
        assert_eq!(c.points, vec![[0.5, 0.5, 1.0]]);
        assert_eq!(c.pixels, vec![(1, 1)]);
    }
}
