//! Thin objects kept whole: the table cut as a hysteresis. A point must stand more than
//! [`Ground::cut`] (three sigma of the depth noise at its range) above the table to start or
//! make an object, but a point only [`Ground::low_cut`] above it (two sigma) still belongs to an
//! object it touches on the depth image's pixel grid. A pair of scissors lying flat 6-10 mm
//! high, seen by an SR300 whose three-sigma cut is 8 mm at that range, would otherwise keep only
//! the few points that noise lifts above the cut; a box's foot, its last few millimetres, too.
//! The table's own noise rarely passes two sigma (2% of its points for Gaussian noise), so what
//! a segment gains of the table is a fringe, never a tail: each reached point must itself be
//! above the low cut, beside the segment, across no depth edge.
//!
//! [`Ground::cut`]: super::ground::Ground::cut
//! [`Ground::low_cut`]: super::ground::Ground::low_cut

use std::collections::VecDeque;

use super::{cloud::Cloud, ground::Level};

/// Neighbouring points farther apart than this (metres) lie across a depth edge (as
/// `segment::SurfaceSettings::jump`).
pub const JUMP: f32 = 0.008;

/// `segments` (point indices of `cloud`, largest first) grown, breadth first over the pixel
/// grid's 8 neighbours, into the points of `low` (those between the low cut and the cut, not on
/// the robot, no flying pixel) that touch them across no depth edge; a point two segments reach
/// goes to the one that reaches it first. Largest first again.
pub fn grow(cloud: &Cloud, mut segments: Vec<Vec<usize>>, low: &[usize]) -> Vec<Vec<usize>> {
    if segments.is_empty() || low.is_empty() || cloud.pixels.is_empty() {
        return segments;
    }
    let s = cloud.stride.max(1);
    let cell = |i: usize| {
        let (u, v) = cloud.pixels[i];
        ((u / s) as i64, (v / s) as i64)
    };
    let (mut gw, mut gh) = (0i64, 0i64);
    for &i in low.iter().chain(segments.iter().flatten()) {
        let (u, v) = cell(i);
        gw = gw.max(u + 1);
        gh = gh.max(v + 1);
    }
    // Per grid cell: a low point not yet taken (its index), else nothing.
    let mut free = vec![usize::MAX; (gw * gh) as usize];
    for &i in low {
        let (u, v) = cell(i);
        free[(v * gw + u) as usize] = i;
    }
    let mut queue: VecDeque<(usize, usize)> = VecDeque::new();
    for (k, seg) in segments.iter().enumerate() {
        queue.extend(seg.iter().map(|&i| (k, i)));
    }
    let near = |a: usize, b: usize| {
        let (p, q) = (cloud.points[a], cloud.points[b]);
        (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2) < JUMP * JUMP
    };
    while let Some((k, i)) = queue.pop_front() {
        let (u, v) = cell(i);
        for dv in -1..=1 {
            for du in -1..=1 {
                let (x, y) = (u + du, v + dv);
                if x < 0 || y < 0 || x >= gw || y >= gh {
                    continue;
                }
                let c = (y * gw + x) as usize;
                let j = free[c];
                if j != usize::MAX && near(i, j) {
                    free[c] = usize::MAX;
                    segments[k].push(j);
                    queue.push_back((k, j));
                }
            }
        }
    }
    for seg in &mut segments {
        seg.sort_unstable();
    }
    segments.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    segments
}

/// The side of the blocks of the pixel grid the local floor is measured over (metres, at the
/// band's median range); a point's floor is that of the 3x3 blocks around its own, a square of
/// three times this ([`keep_above_local_floor`]).
pub const FLOOR_BLOCK: f32 = 0.025;
/// The quantile of those blocks' table heights taken for the local floor: their lower quartile,
/// since a thin object's own points (below the cut, so among them) lift the median.
pub const FLOOR_QUANTILE: f32 = 0.25;

/// Those of `low` that stand their low cut above the local floor too (`levels[i]`, point `i`'s
/// height and cuts; `range(i)` its distance from the camera): the lower quartile of the heights
/// of the cloud's points below the cut in the 3x3 grid blocks of
/// [`FLOOR_BLOCK`] around theirs. A floor that bends or rises where the table's fit does not
/// follow it (a tote's floor near its walls) lifts its own points into the band, and they are
/// table; a flat object lies in blocks that are mostly table still.
pub fn keep_above_local_floor(
    cloud: &Cloud,
    low: Vec<usize>,
    levels: &[Level],
    range: &dyn Fn(usize) -> f32,
) -> Vec<usize> {
    if low.is_empty() || cloud.focal <= 0.0 {
        return low;
    }
    let s = cloud.stride.max(1);
    let mut ranges: Vec<f32> = low.iter().map(|&i| range(i)).collect();
    let m = ranges.len() / 2;
    let r = *ranges.select_nth_unstable_by(m, f32::total_cmp).1;
    let b = ((FLOOR_BLOCK * cloud.focal / (r.max(0.05) * s as f32)).ceil() as u32).max(1) * s;
    let bw = cloud.pixels.iter().map(|p| p.0 / b).max().unwrap_or(0) as i64 + 1;
    let bh = cloud.pixels.iter().map(|p| p.1 / b).max().unwrap_or(0) as i64 + 1;
    let mut heights: Vec<Vec<f32>> = vec![Vec::new(); (bw * bh) as usize];
    for (i, &(u, v)) in cloud.pixels.iter().enumerate() {
        if !levels[i].stands() {
            heights[((v / b) as i64 * bw + (u / b) as i64) as usize].push(levels[i].height);
        }
    }
    let mut floor: Vec<Option<f32>> = vec![None; heights.len()];
    let mut window = Vec::new();
    low.into_iter()
        .filter(|&i| {
            let (u, v) = cloud.pixels[i];
            let (x, y) = ((u / b) as i64, (v / b) as i64);
            let k = (y * bw + x) as usize;
            let f = *floor[k].get_or_insert_with(|| {
                window.clear();
                for yy in (y - 1).max(0)..=(y + 1).min(bh - 1) {
                    for xx in (x - 1).max(0)..=(x + 1).min(bw - 1) {
                        window.extend_from_slice(&heights[(yy * bw + xx) as usize]);
                    }
                }
                if window.is_empty() {
                    return f32::NEG_INFINITY;
                }
                let m = ((window.len() as f32 * FLOOR_QUANTILE) as usize).min(window.len() - 1);
                *window.select_nth_unstable_by(m, f32::total_cmp).1
            });
            levels[i].height - f > levels[i].low_cut
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of pixels 0..n (stride 1) at heights `z`, 1 mm apart.
    fn row(z: &[f32]) -> Cloud {
        Cloud {
            points: z
                .iter()
                .enumerate()
                .map(|(u, z)| [u as f32 * 0.001, 0.0, *z])
                .collect(),
            pixels: (0..z.len() as u32).map(|u| (u, 0)).collect(),
            stride: 1,
            focal: 600.0,
        }
    }

    #[test]
    fn a_segment_takes_the_low_points_it_touches_and_no_others() {
        // 0-2 the segment, 3-5 low and touching it, 6 table, 7-8 low but apart.
        let cloud = row(&[0.01, 0.01, 0.01, 0.006, 0.006, 0.006, 0.0, 0.006, 0.006]);
        let out = grow(&cloud, vec![vec![0, 1, 2]], &[3, 4, 5, 7, 8]);
        assert_eq!(out, vec![vec![0, 1, 2, 3, 4, 5]]);
    }

    #[test]
    fn growth_stops_at_a_depth_edge() {
        // The low point 3 lies 2 cm from its neighbour: across an edge.
        let cloud = row(&[0.01, 0.01, 0.01, 0.03, 0.03]);
        let out = grow(&cloud, vec![vec![0, 1, 2]], &[3, 4]);
        assert_eq!(out, vec![vec![0, 1, 2]]);
    }

    #[test]
    fn a_point_goes_to_the_segment_that_reaches_it_first_and_the_order_follows_size() {
        // Segments at 0 and 6; low points 1-5 between them, 3 equidistant.
        let cloud = row(&[0.01, 0.006, 0.006, 0.006, 0.006, 0.006, 0.01]);
        let out = grow(&cloud, vec![vec![0], vec![6]], &[1, 2, 3, 4, 5]);
        assert_eq!(out.iter().map(Vec::len).sum::<usize>(), 7);
        assert_eq!(out[0], vec![0, 1, 2, 3]);
        assert_eq!(out[1], vec![4, 5, 6]);
    }

    /// A 60x60 grid (stride 1, focal 600, 0.6 m away: 1 mm a pixel, blocks of 25) of table at
    /// height 0 but for `lifted` columns at 6 mm, and a strip 3 pixels wide at 6 mm across
    /// rows 28-30; the band points are those at 6 mm.
    fn floor(lifted: std::ops::Range<u32>) -> (Cloud, Vec<usize>, Vec<f32>) {
        let mut cloud = Cloud {
            stride: 1,
            focal: 600.0,
            ..Default::default()
        };
        let (mut low, mut h) = (Vec::new(), Vec::new());
        for v in 0..60 {
            for u in 0..60 {
                let z = if lifted.contains(&u) || (28..31).contains(&v) {
                    low.push(cloud.points.len());
                    0.006
                } else {
                    0.0
                };
                cloud.points.push([u as f32 * 0.001, v as f32 * 0.001, 0.6]);
                cloud.pixels.push((u, v));
                h.push(z);
            }
        }
        (cloud, low, h)
    }

    #[test]
    fn a_thin_strip_on_the_floor_is_kept_and_a_floor_that_rises_is_not() {
        let keep = |lifted| {
            let (cloud, low, h) = floor(lifted);
            // Every point below the cut (1 cm), so all are the table's heights.
            let levels: Vec<Level> = h
                .iter()
                .map(|&height| Level {
                    height,
                    low_cut: 0.004,
                    cut: 0.01,
                })
                .collect();
            let kept = keep_above_local_floor(&cloud, low.clone(), &levels, &|_| 0.6);
            (low, kept, cloud)
        };
        // The strip alone: every point of it stands on a floor of 0.
        let (low, kept, _) = keep(0..0);
        assert_eq!(kept, low);
        // Columns 0-49 lifted by 6 mm (a rise the fit missed): their points are floor. Where the
        // strip's blocks are flat enough (columns 50-59, beside 25-49) it still stands out.
        let (_, kept, cloud) = keep(0..50);
        assert!(kept.iter().all(|&i| cloud.pixels[i].0 >= 50), "{kept:?}");
        assert!(!kept.is_empty());
    }
}
