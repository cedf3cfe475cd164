//! The work cell around the table: the workspace that bounds what can be a target, and the
//! robot's own body, whose points are taken out before segmentation.
//!
//! The workspace is the topic map's `[workspace]` box; without one, [`default_workspace`]: the
//! table's extent as the frame shows it (the region its points were seen in, a little wider) and
//! from just below its top to half a metre above. A segment is a target only when at least
//! [`INSIDE`] of its points lie inside, and it is no wider than [`MAX_EXTENT`].
//!
//! The robot is its links at the frame's time ([`RobotLink`]: from the log's TF tree): a point
//! within a link's radius of the link's origin, or of the line from it to the link before it, is
//! the robot's ([`on_robot`]).

use crate::log::{RobotLink, rig::topics::Workspace};

use super::ground::Ground;

/// Share of a segment's points inside the workspace for it to be a target.
pub const INSIDE: f64 = 0.5;
/// How much wider than the table's seen extent the default workspace is (metres a side).
pub const MARGIN: f64 = 0.02;
/// How high above the table the default workspace reaches (metres).
pub const HEIGHT: f64 = 0.5;
/// The widest a target may be across, horizontally (metres): a wall, a box's side or a stretch
/// of table left standing is wider than anything a gripper picks.
pub const MAX_EXTENT: f32 = 0.4;

/// Whether `points` are no wider than [`MAX_EXTENT`] along the base frame's x and y.
pub fn graspable_size(points: impl Iterator<Item = [f32; 3]>) -> bool {
    let mut lo = [f32::MAX; 2];
    let mut hi = [f32::MIN; 2];
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (0..2).all(|k| hi[k] - lo[k] <= MAX_EXTENT)
}

/// What perception knows of the cell beyond the frame: the workspace the user set, and the
/// robot's links.
#[derive(Debug, Clone, Default)]
pub struct Cell {
    pub workspace: Option<Workspace>,
    pub robot: Vec<RobotLink>,
}

/// The table's extent in `ground`'s fit, from [`MARGIN`] below its top to [`HEIGHT`] above; none
/// where the fit saw no extent (too few table points).
pub fn default_workspace(ground: &Ground) -> Option<Workspace> {
    if ground.lo == ground.hi {
        return None;
    }
    let (c, lo, hi) = (ground.centre, ground.lo, ground.hi);
    let n = ground.plane.normal;
    let top = if n[2].abs() > 1e-6 {
        ((ground.plane.d - n[0] * c[0] - n[1] * c[1]) / n[2]) as f64
    } else {
        0.0
    };
    let top = top + ground.correction(&[c[0], c[1], 0.0]) as f64;
    Some(Workspace {
        min: [
            (c[0] + lo[0]) as f64 - MARGIN,
            (c[1] + lo[1]) as f64 - MARGIN,
            top - MARGIN,
        ],
        max: [
            (c[0] + hi[0]) as f64 + MARGIN,
            (c[1] + hi[1]) as f64 + MARGIN,
            top + HEIGHT,
        ],
    })
}

/// Whether at least [`INSIDE`] of `points` lie inside `w`.
pub fn inside(w: &Workspace, points: impl Iterator<Item = [f32; 3]>) -> bool {
    let (mut n, mut k) = (0usize, 0usize);
    for p in points {
        n += 1;
        if w.contains([p[0] as f64, p[1] as f64, p[2] as f64]) {
            k += 1;
        }
    }
    n > 0 && k as f64 >= INSIDE * n as f64
}

/// Distance from `p` to the segment `a`-`b`.
fn to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if len2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = [ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// Whether `p` is on the robot's body.
pub fn on_robot(p: &[f32; 3], links: &[RobotLink]) -> bool {
    let p = [p[0] as f64, p[1] as f64, p[2] as f64];
    links.iter().any(|l| {
        let to = l
            .parent
            .and_then(|i| links.get(i))
            .map_or(l.position, |q| q.position);
        to_segment(p, l.position, to) <= l.radius
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::cloud::Plane;

    fn link(name: &str, position: [f64; 3], parent: Option<usize>) -> RobotLink {
        RobotLink {
            name: name.into(),
            position,
            parent,
            radius: 0.05,
        }
    }

    #[test]
    fn points_along_a_link_are_the_robots() {
        let arm = vec![
            link("base", [0.0, 0.0, 0.0], None),
            link("elbow", [0.0, 0.0, 0.4], Some(0)),
            link("tool", [0.3, 0.0, 0.4], Some(1)),
        ];
        assert!(on_robot(&[0.02, 0.0, 0.2], &arm));
        assert!(on_robot(&[0.15, 0.03, 0.41], &arm));
        assert!(!on_robot(&[0.15, 0.0, 0.3], &arm));
        assert!(!on_robot(&[0.5, 0.0, 0.0], &arm));
        assert!(!on_robot(&[0.0; 3], &[]));
    }

    #[test]
    fn the_default_workspace_spans_the_seen_table() {
        let mut g = Ground::flat(
            Plane {
                normal: [0.0, 0.0, 1.0],
                d: 0.1,
            },
            [0.0; 3],
        );
        assert!(default_workspace(&g).is_none());
        g.centre = [0.5, 0.0];
        g.lo = [-0.3, -0.4];
        g.hi = [0.3, 0.4];
        let w = default_workspace(&g).unwrap();
        assert!((w.min[0] - 0.18).abs() < 1e-6 && (w.max[1] - 0.42).abs() < 1e-6);
        assert!((w.min[2] - 0.08).abs() < 1e-6 && (w.max[2] - 0.6).abs() < 1e-6);
        assert!(inside(
            &w,
            [[0.5, 0.0, 0.15], [0.6, 0.1, 0.2], [2.0, 0.0, 0.1]].into_iter()
        ));
        assert!(!inside(
            &w,
            [[0.5, 0.0, 0.15], [2.0, 0.0, 0.1]]
                .into_iter()
                .chain([[3.0, 0.0, 0.1]])
        ));
        assert!(!inside(&w, std::iter::empty()));
        assert!(graspable_size(
            [[0.0, 0.0, 0.0], [0.1, 0.39, 0.5]].into_iter()
        ));
        assert!(!graspable_size(
            [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0]].into_iter()
        ));
    }
}
