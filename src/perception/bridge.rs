//! Objects kept whole across holes in the depth image. A glossy rim, a dark band or a
//! transparent part gives no reading, and the object falls into pieces either side of the hole;
//! [`bridge`] joins two segments when a gap of pixels without a reading (or with a flying one)
//! separates them, at most [`GAP`] wide at their range, and the surfaces either side of it meet:
//! the nearest points across the gap are within [`REACH`] of each other in space. Segments that
//! touch without a gap stay as the segmentation cut them.

use std::collections::{HashMap, VecDeque};

use super::cloud::Cloud;
use crate::sets::{join, root};

/// The widest hole bridged (metres across, at the segment's range).
pub const GAP: f32 = 0.03;
/// Points either side of a bridged hole are at most this far apart (metres).
pub const REACH: f32 = 0.035;

/// `segments` (point indices of `cloud`) with those a hole separates joined, largest first;
/// `gapish[i]` marks points that count as no reading (flying pixels), `eye` is the camera's
/// position. A cloud without a focal length is returned as it is.
pub fn bridge(
    cloud: &Cloud,
    segments: Vec<Vec<usize>>,
    gapish: &[bool],
    eye: [f32; 3],
) -> Vec<Vec<usize>> {
    if segments.len() < 2 || cloud.focal <= 0.0 || cloud.pixels.is_empty() {
        return segments;
    }
    let s = cloud.stride.max(1);
    let gw = cloud.pixels.iter().map(|p| p.0 / s).max().unwrap_or(0) as i64 + 1;
    let gh = cloud.pixels.iter().map(|p| p.1 / s).max().unwrap_or(0) as i64 + 1;
    // Per grid cell: the point there, if any.
    let mut point = vec![usize::MAX; (gw * gh) as usize];
    for (i, &(u, v)) in cloud.pixels.iter().enumerate() {
        point[((v / s) as i64 * gw + (u / s) as i64) as usize] = i;
    }
    let gap = |cell: usize| {
        let i = point[cell];
        i == usize::MAX || gapish.get(i).copied().unwrap_or(false)
    };
    let range = |i: usize| {
        let p = cloud.points[i];
        ((p[0] - eye[0]).powi(2) + (p[1] - eye[1]).powi(2) + (p[2] - eye[2]).powi(2)).sqrt()
    };
    // Breadth-first from every segment's cells into the gaps: per reached gap cell, the segment
    // and the point it was reached from, and how many cells out.
    let mut reached: Vec<Option<(usize, usize, u32)>> = vec![None; point.len()];
    let mut queue = VecDeque::new();
    for (k, seg) in segments.iter().enumerate() {
        for &i in seg {
            let (u, v) = cloud.pixels[i];
            let cell = ((v / s) as i64 * gw + (u / s) as i64) as usize;
            reached[cell] = Some((k, i, 0));
            queue.push_back(cell);
        }
    }
    let mut pairs: HashMap<(usize, usize), f32> = HashMap::new();
    let consider = |a: (usize, usize), b: (usize, usize), pairs: &mut HashMap<_, f32>| {
        let (ka, ia) = a;
        let (kb, ib) = b;
        if ka == kb {
            return;
        }
        let (p, q) = (cloud.points[ia], cloud.points[ib]);
        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        let key = (ka.min(kb), ka.max(kb));
        let e = pairs.entry(key).or_insert(f32::MAX);
        *e = e.min(d);
    };
    while let Some(cell) = queue.pop_front() {
        let (k, from, steps) = reached[cell].expect("queued cells are reached");
        let limit = (GAP * cloud.focal / (range(from).max(0.05) * s as f32)).ceil() as u32;
        let (x, y) = (cell as i64 % gw, cell as i64 / gw);
        for (dx, dy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= gw || ny >= gh {
                continue;
            }
            let n = (ny * gw + nx) as usize;
            match reached[n] {
                // Fronts of two segments meet; across a gap only (not where they touch).
                Some((kn, i_n, sn)) if kn != k && steps + sn >= 1 => {
                    consider((k, from), (kn, i_n), &mut pairs);
                }
                Some(_) => {}
                None if gap(n) && steps < limit => {
                    reached[n] = Some((k, from, steps + 1));
                    queue.push_back(n);
                }
                // Table or background, or the gap too wide: the front stops.
                None => {}
            }
        }
    }
    let mut parent: Vec<usize> = (0..segments.len()).collect();
    let mut joined: Vec<((usize, usize), f32)> = pairs.into_iter().collect();
    joined.sort_by_key(|j| j.0);
    for ((a, b), d) in joined {
        if d <= REACH {
            join(&mut parent, a, b);
        }
    }
    let mut groups: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, seg) in segments.into_iter().enumerate() {
        groups.entry(root(&mut parent, k)).or_default().extend(seg);
    }
    let mut out: Vec<Vec<usize>> = groups
        .into_values()
        .map(|mut g| {
            g.sort_unstable();
            g
        })
        .collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of 40 pixels (stride 1, focal 600) at 0.6 m: two pieces of one surface, columns
    /// 0-14 and 21-39, with no reading in 15-20 (6 pixels: 6 mm at that range); `far` moves the
    /// right piece back.
    fn two_pieces(far: f32) -> (Cloud, Vec<Vec<usize>>) {
        let mut cloud = Cloud {
            stride: 1,
            focal: 600.0,
            ..Default::default()
        };
        let mut left = Vec::new();
        let mut right = Vec::new();
        for u in (0..15).chain(21..40) {
            let x = (u as f32 - 20.0) * 0.001;
            let z = if u < 15 { 0.6 } else { 0.6 + far };
            if u < 15 {
                left.push(cloud.points.len());
            } else {
                right.push(cloud.points.len());
            }
            cloud.points.push([x, 0.0, z]);
            cloud.pixels.push((u, 0));
        }
        (cloud, vec![right, left])
    }

    #[test]
    fn pieces_either_side_of_a_hole_are_one_object() {
        let (cloud, segs) = two_pieces(0.0);
        let out = bridge(&cloud, segs, &[], [0.0, 0.0, 0.0]);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].len(), 34);
    }

    #[test]
    fn a_hole_between_surfaces_far_apart_is_not_bridged() {
        let (cloud, segs) = two_pieces(0.1);
        let out = bridge(&cloud, segs, &[], [0.0, 0.0, 0.0]);
        assert_eq!(out.len(), 2);
    }

    #[test]
    fn segments_that_touch_stay_apart_and_no_focal_changes_nothing() {
        let (mut cloud, _) = two_pieces(0.0);
        // Both pieces as one row without the hole: columns 0-14 and 15-33 touching.
        cloud.pixels = (0..34).map(|u| (u, 0)).collect();
        let segs = vec![(15..34).collect(), (0..15).collect()];
        assert_eq!(bridge(&cloud, segs.clone(), &[], [0.0; 3]).len(), 2);
        cloud.focal = 0.0;
        assert_eq!(bridge(&cloud, segs, &[], [0.0; 3]).len(), 2);
    }
}
