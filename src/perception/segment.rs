//! Separating touching objects, and scoring a segmentation against the truth.
//!
//! [`convex`] is a locally-convex connected patches segmentation (after LCCP, Stein et al.
//! 2014) on a voxel grid: each occupied voxel gets the centroid and the normal (PCA over its
//! neighbourhood, turned towards the camera) of its points; two neighbouring voxels are joined
//! when the surface between them bends outwards (convex: `(n1 - n2) . (c1 - c2) > 0`, within a
//! tolerance) or hardly bends at all (normals within `smooth_deg`). Where two objects touch, the
//! surface folds inwards and the objects fall apart; one object's faces, edges and curved sides
//! are convex and stay together. Segments below `min_points` are dropped.
//!
//! [`score`] compares segments with per-point object ids (the simulator's ray caster knows which
//! object every pixel hit): an object is *matched* when some segment overlaps it with IoU >= 0.5,
//! *over-segmented* when two or more segments each hold at least 20% of it, *under-segmented*
//! when its best segment holds at least 20% of another object too.

use std::collections::HashMap;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Tuning of [`convex`]. The defaults are the best of a small sweep on `benches/segmentation.rs`
/// (simulated piles, every 2nd pixel as replay uses): voxel 8 or 10 mm, smoothness 12-25 degrees,
/// tolerance 8-15 degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvexSettings {
    /// Voxel edge (metres).
    pub voxel: f32,
    /// Normals this close (degrees) join voxels whatever the bend.
    pub smooth_deg: f32,
    /// A concave bend up to this (degrees) still counts as convex (sensor noise).
    pub concave_tolerance_deg: f32,
    pub min_points: usize,
}

impl Default for ConvexSettings {
    fn default() -> Self {
        ConvexSettings {
            voxel: 0.01,
            smooth_deg: 25.0,
            concave_tolerance_deg: 15.0,
            min_points: 40,
        }
    }
}

struct Voxel {
    members: Vec<usize>,
    centroid: Vector3<f32>,
    normal: Vector3<f32>,
}

type Key = (i32, i32, i32);

/// Points a voxel needs for a normal of its own.
const MIN_VOXEL_POINTS: usize = 5;

/// Segments of `points[indices]`, seen from `eye` (the camera's position, same frame), largest
/// first, each a sorted list of point indices.
pub fn convex(
    points: &[[f32; 3]],
    indices: &[usize],
    eye: [f32; 3],
    s: &ConvexSettings,
) -> Vec<Vec<usize>> {
    let v3 = |p: &[f32; 3]| Vector3::new(p[0], p[1], p[2]);
    let key = |p: &[f32; 3]| -> Key {
        (
            (p[0] / s.voxel).floor() as i32,
            (p[1] / s.voxel).floor() as i32,
            (p[2] / s.voxel).floor() as i32,
        )
    };
    let mut cells: HashMap<Key, Vec<usize>> = HashMap::new();
    for &i in indices {
        cells.entry(key(&points[i])).or_default().push(i);
    }
    let keys: Vec<Key> = {
        let mut k: Vec<Key> = cells.keys().copied().collect();
        k.sort_unstable();
        k
    };
    let slot: HashMap<Key, usize> = keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    let neighbours = |k: Key| {
        (-1..=1).flat_map(move |dx| {
            (-1..=1).flat_map(move |dy| (-1..=1).map(move |dz| (k.0 + dx, k.1 + dy, k.2 + dz)))
        })
    };
    let eye = v3(&eye);
    let voxels: Vec<Voxel> = keys
        .iter()
        .map(|k| {
            let members = cells[k].clone();
            let centroid = members
                .iter()
                .map(|i| v3(&points[*i]))
                .sum::<Vector3<f32>>()
                / members.len() as f32;
            // The normal from the voxel's own points (a wider patch would round off the folds
            // between objects); a voxel with too few for one is attached afterwards.
            let around: Vec<Vector3<f32>> = members.iter().map(|i| v3(&points[*i])).collect();
            let mean = around.iter().sum::<Vector3<f32>>() / around.len() as f32;
            let cov = around.iter().fold(Matrix3::zeros(), |m, p| {
                m + (p - mean) * (p - mean).transpose()
            });
            let normal = if around.len() >= MIN_VOXEL_POINTS {
                let e = SymmetricEigen::new(cov);
                let n: Vector3<f32> = e.eigenvectors.column(e.eigenvalues.imin()).into_owned();
                if n.dot(&(eye - centroid)) < 0.0 {
                    -n
                } else {
                    n
                }
            } else {
                (eye - centroid).normalize()
            };
            Voxel {
                members,
                centroid,
                normal,
            }
        })
        .collect();
    let smooth = s.smooth_deg.to_radians().cos();
    let tolerance = s.concave_tolerance_deg.to_radians().sin();
    let mut parent: Vec<usize> = (0..voxels.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let strong = |i: usize| voxels[i].members.len() >= MIN_VOXEL_POINTS;
    for (i, k) in keys.iter().enumerate() {
        if !strong(i) {
            continue;
        }
        for n in neighbours(*k) {
            let Some(&j) = slot.get(&n) else { continue };
            if j <= i || !strong(j) {
                continue;
            }
            let (a, b) = (&voxels[i], &voxels[j]);
            let d = a.centroid - b.centroid;
            let dist = d.norm();
            if dist < 1e-6 {
                continue;
            }
            let d = d / dist;
            let cos = a.normal.dot(&b.normal).clamp(-1.0, 1.0);
            let joined = if (a.normal - b.normal).dot(&d) > -tolerance {
                // Convex, unless the step runs along the fold line of two surfaces that are
                // not even neighbours (LCCP's sanity criterion): the normals' cross product
                // nearly parallel to the step, by a margin that grows with the bend.
                let s = a.normal.cross(&b.normal);
                let bend = cos.acos().to_degrees();
                let along = if s.norm() > 1e-3 {
                    (s.normalize().dot(&d).abs().clamp(0.0, 1.0))
                        .acos()
                        .to_degrees()
                } else {
                    90.0
                };
                let threshold = 60.0 / (1.0 + (-0.25 * (bend - 25.0)).exp());
                cos >= smooth || along >= threshold
            } else {
                cos >= smooth
            };
            if joined {
                let (ra, rb) = (root(&mut parent, i), root(&mut parent, j));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    // A sparse voxel (an object's rim, a few stray points) joins its nearest strong neighbour.
    let mut group_of: Vec<Option<usize>> = (0..voxels.len())
        .map(|i| strong(i).then(|| root(&mut parent, i)))
        .collect();
    for (i, k) in keys.iter().enumerate() {
        if strong(i) {
            continue;
        }
        group_of[i] = neighbours(*k)
            .filter_map(|n| slot.get(&n).copied())
            .filter(|&j| strong(j))
            .min_by(|&x, &y| {
                let dx = (voxels[x].centroid - voxels[i].centroid).norm();
                let dy = (voxels[y].centroid - voxels[i].centroid).norm();
                dx.total_cmp(&dy)
            })
            .map(|j| root(&mut parent, j));
    }
    let mut groups: HashMap<usize, Vec<usize>> = HashMap::new();
    for (v, g) in voxels.iter().zip(&group_of) {
        if let Some(g) = g {
            groups.entry(*g).or_default().extend_from_slice(&v.members);
        }
    }
    let mut out: Vec<Vec<usize>> = groups
        .into_values()
        .filter(|g| g.len() >= s.min_points)
        .map(|mut g| {
            g.sort_unstable();
            g
        })
        .collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

/// How a segmentation compares with the truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    /// Objects with at least the minimum of visible points above the table.
    pub objects: usize,
    /// Objects some segment overlaps with IoU >= 0.5.
    pub matched: usize,
    pub over_segmented: usize,
    pub under_segmented: usize,
    /// Sum over objects of the best segment's IoU (divide by `objects` for the mean).
    pub iou_sum: f64,
}

impl Score {
    pub fn add(&mut self, o: &Score) {
        self.objects += o.objects;
        self.matched += o.matched;
        self.over_segmented += o.over_segmented;
        self.under_segmented += o.under_segmented;
        self.iou_sum += o.iou_sum;
    }
    pub fn mean_iou(&self) -> f64 {
        if self.objects == 0 {
            0.0
        } else {
            self.iou_sum / self.objects as f64
        }
    }
}

/// Scores `segments` (point indices) against `truth` (the object id of each point, negative for
/// none) over the points in `considered` (those above the table); objects with fewer than
/// `min_points` of them are not counted.
pub fn score(
    segments: &[Vec<usize>],
    truth: &[i32],
    considered: &[usize],
    min_points: usize,
) -> Score {
    let mut size: HashMap<i32, usize> = HashMap::new();
    for &i in considered {
        if truth[i] >= 0 {
            *size.entry(truth[i]).or_default() += 1;
        }
    }
    // Per segment: how many of its points belong to each object.
    let overlaps: Vec<HashMap<i32, usize>> = segments
        .iter()
        .map(|seg| {
            let mut m: HashMap<i32, usize> = HashMap::new();
            for &i in seg {
                if truth[i] >= 0 {
                    *m.entry(truth[i]).or_default() += 1;
                }
            }
            m
        })
        .collect();
    let mut s = Score::default();
    let mut ids: Vec<i32> = size.keys().copied().collect();
    ids.sort_unstable();
    for id in ids {
        let n = size[&id];
        if n < min_points {
            continue;
        }
        s.objects += 1;
        let mut best: Option<(f64, usize)> = None;
        let mut big_parts = 0;
        for (k, seg) in segments.iter().enumerate() {
            let inter = overlaps[k].get(&id).copied().unwrap_or(0);
            if inter == 0 {
                continue;
            }
            if inter as f64 >= 0.2 * n as f64 {
                big_parts += 1;
            }
            let iou = inter as f64 / (n + seg.len() - inter) as f64;
            if best.is_none_or(|(b, _)| iou > b) {
                best = Some((iou, k));
            }
        }
        if big_parts >= 2 {
            s.over_segmented += 1;
        }
        if let Some((iou, k)) = best {
            s.iou_sum += iou;
            if iou >= 0.5 {
                s.matched += 1;
            }
            let merged = overlaps[k].iter().any(|(other, c)| {
                *other != id
                    && size
                        .get(other)
                        .is_some_and(|m| *c as f64 >= 0.2 * *m as f64)
            });
            if merged {
                s.under_segmented += 1;
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The camera of the tests: above and to the side, as the rig looks at the table.
    const EYE: [f32; 3] = [-0.4, 0.03, 0.6];

    /// Points every `step` on the faces of an axis-aligned box that face [`EYE`] (the bottom
    /// never).
    fn box_points(min: [f32; 3], max: [f32; 3], step: f32, out: &mut Vec<[f32; 3]>) {
        let n = |a: f32, b: f32| ((b - a) / step).round() as i32;
        let centre: Vec<f32> = (0..3).map(|k| (min[k] + max[k]) / 2.0).collect();
        // Each face: the fixed axis, its value, its outward sign.
        for axis in 0..3 {
            for (value, sign) in [(min[axis], -1.0f32), (max[axis], 1.0)] {
                if axis == 2 && sign < 0.0 {
                    continue;
                }
                let mut face_centre = [centre[0], centre[1], centre[2]];
                face_centre[axis] = value;
                if (EYE[axis] - face_centre[axis]) * sign <= 0.0 {
                    continue;
                }
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                for i in 0..=n(min[a], max[a]) {
                    for j in 0..=n(min[b], max[b]) {
                        let mut p = [0.0; 3];
                        p[axis] = value;
                        p[a] = min[a] + i as f32 * step;
                        p[b] = min[b] + j as f32 * step;
                        out.push(p);
                    }
                }
            }
        }
    }

    /// A low box in front of a tall one, touching; the points and where the low box's begin.
    fn touching_boxes() -> (Vec<[f32; 3]>, usize) {
        // A low box in front of a tall one (seen from the camera's side), pushed against it
        // along x = 0.05: the low box's top meets the tall box's front face in a fold. Where they
        // touch no face is seen (points inside the other box dropped).
        let inside = |p: &[f32; 3], min: [f32; 3], max: [f32; 3]| {
            (0..3).all(|k| p[k] >= min[k] - 1e-4 && p[k] <= max[k] + 1e-4)
        };
        let (tall, low) = (
            ([0.05, 0.0, 0.0], [0.10, 0.06, 0.08]),
            ([0.0, 0.01, 0.0], [0.05, 0.05, 0.03]),
        );
        let mut a = Vec::new();
        box_points(tall.0, tall.1, 0.003, &mut a);
        let mut b = Vec::new();
        box_points(low.0, low.1, 0.003, &mut b);
        let mut pts: Vec<[f32; 3]> = a.into_iter().filter(|p| !inside(p, low.0, low.1)).collect();
        let first = pts.len();
        pts.extend(b.into_iter().filter(|p| !inside(p, tall.0, tall.1)));
        (pts, first)
    }

    #[test]
    fn touching_boxes_of_different_heights_come_apart_and_score_as_matched() {
        let (pts, first) = touching_boxes();
        let truth: Vec<i32> = (0..pts.len())
            .map(|i| if i < first { 0 } else { 1 })
            .collect();
        let all: Vec<usize> = (0..pts.len()).collect();
        let eye = EYE;
        let euclid = crate::perception::cloud::segment(&pts, &all, 0.01, 20);
        assert_eq!(euclid.len(), 1, "voxel connectivity merges them");
        let e = score(&euclid, &truth, &all, 20);
        assert_eq!((e.objects, e.under_segmented), (2, 2));
        assert_eq!(e.matched, 1, "the merged blob is mostly the tall box");

        let segs = convex(&pts, &all, eye, &ConvexSettings::default());
        let s = score(&segs, &truth, &all, 20);
        assert_eq!(
            (s.objects, s.matched, s.under_segmented),
            (2, 2, 0),
            "{s:?}"
        );
        assert!(s.mean_iou() > 0.8, "{s:?}");
    }

    #[test]
    fn every_convex_segment_lies_inside_one_voxel_cluster() {
        let (mut pts, _) = touching_boxes();
        box_points([0.3, 0.0, 0.0], [0.34, 0.04, 0.04], 0.003, &mut pts);
        let all: Vec<usize> = (0..pts.len()).collect();
        let clusters = crate::perception::cloud::segment(&pts, &all, 0.01, 1);
        let cluster_of: HashMap<usize, usize> = clusters
            .iter()
            .enumerate()
            .flat_map(|(k, c)| c.iter().map(move |i| (*i, k)))
            .collect();
        let segs = convex(&pts, &all, EYE, &ConvexSettings::default());
        assert!(
            segs.len() > clusters.len(),
            "{} {}",
            segs.len(),
            clusters.len()
        );
        for s in &segs {
            let k = cluster_of[&s[0]];
            assert!(s.iter().all(|i| cluster_of[i] == k));
        }
    }

    #[test]
    fn one_box_stays_one_segment() {
        let mut pts = Vec::new();
        box_points([0.0, 0.0, 0.0], [0.06, 0.04, 0.05], 0.003, &mut pts);
        let all: Vec<usize> = (0..pts.len()).collect();
        let segs = convex(&pts, &all, EYE, &ConvexSettings::default());
        let s = score(&segs, &vec![0; pts.len()], &all, 20);
        assert_eq!(
            (s.objects, s.matched, s.over_segmented),
            (1, 1, 0),
            "{s:?} {}",
            segs.len()
        );
    }
}
