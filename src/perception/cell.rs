//! The work cell around the table: the workspace that bounds what can be a target, and the
//! robot's own body, whose points are taken out before segmentation.
//!
//! The workspace is the topic map's `[workspace]` box; without one, [`default_workspace`]: the
//! table's extent as the frame shows it (the region its points were seen in, a little wider) and
//! from just below its top to half a metre above. A segment is a target only when at least
//! [`INSIDE`] of its points lie inside and it has a graspable shape ([`graspable`]): no longer
//! than [`MAX_LENGTH`] across the table, and not a wall (a bin's side, a board standing at the
//! table's edge: a flat, upright patch, [`wall`]).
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
/// The longest a target may be across the table, along its own longest horizontal axis
/// (metres): the longest object of the simulator's families is under 0.3 m, and a bin's side, a
/// box's wall or a stretch of table left standing is longer than anything a gripper picks.
pub const MAX_LENGTH: f64 = 0.35;
/// A wall: a patch whose points lie within this (metres, their spread off their best plane) of
/// an upright plane ...
pub const WALL_FLATNESS: f64 = 0.005;
/// ... whose normal is within this of horizontal (its vertical component at most) ...
pub const WALL_TILT: f64 = 0.25;
/// ... and that stands at least this tall and reaches at least this far along the table
/// (metres). A box shows its top as well as a side to a camera above the table, and a standing
/// cylinder bends; a bin's walls and a board stand flat and upright.
pub const WALL_HEIGHT: f64 = 0.07;
pub const WALL_LENGTH: f64 = 0.1;

/// The shape of a segment that decides whether it can be a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// Extent along its longest horizontal axis (metres).
    pub length: f64,
    /// Extent along z (metres).
    pub height: f64,
    /// Spread (standard deviation) off its best plane (metres).
    pub flatness: f64,
    /// The vertical component of that plane's normal (0: upright, 1: lying flat).
    pub normal_z: f64,
}

/// [`Shape`] of `points` (base frame, z up); none for fewer than 3.
pub fn shape(points: impl Iterator<Item = [f32; 3]>) -> Option<Shape> {
    let pts: Vec<nalgebra::Vector3<f64>> = points
        .map(|p| nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let (c, scatter) = super::cloud::scatter(&pts);
    let cov = scatter / pts.len() as f64;
    let eig = nalgebra::SymmetricEigen::new(cov);
    let (i, _) = eig.eigenvalues.argmin();
    let normal = eig.eigenvectors.column(i);
    // The longest horizontal axis: the principal axis of the points' x and y.
    let horizontal = nalgebra::SymmetricEigen::new(cov.fixed_view::<2, 2>(0, 0).into_owned());
    let (j, _) = horizontal.eigenvalues.argmax();
    let axis = horizontal.eigenvectors.column(j);
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    let (mut zlo, mut zhi) = (f64::MAX, f64::MIN);
    for p in &pts {
        let t = (p[0] - c[0]) * axis[0] + (p[1] - c[1]) * axis[1];
        lo = lo.min(t);
        hi = hi.max(t);
        zlo = zlo.min(p[2]);
        zhi = zhi.max(p[2]);
    }
    Some(Shape {
        length: hi - lo,
        height: zhi - zlo,
        flatness: eig.eigenvalues[i].max(0.0).sqrt(),
        normal_z: normal[2].abs(),
    })
}

/// Whether `s` is a wall: flat, upright, tall and long ([`WALL_FLATNESS`], [`WALL_TILT`],
/// [`WALL_HEIGHT`], [`WALL_LENGTH`]).
pub fn wall(s: &Shape) -> bool {
    s.flatness <= WALL_FLATNESS
        && s.normal_z <= WALL_TILT
        && s.height >= WALL_HEIGHT
        && s.length >= WALL_LENGTH
}

/// Whether `points` have a shape a gripper could take as a target: no longer than
/// [`MAX_LENGTH`] and not a [`wall`].
pub fn graspable(points: impl Iterator<Item = [f32; 3]>) -> bool {
    shape(points).is_some_and(|s| s.length <= MAX_LENGTH && !wall(&s))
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
    }

    /// Points on a grid over `f(u, v)` for u, v in [0, 1], with a 1 mm ripple.
    fn surface(f: impl Fn(f32, f32) -> [f32; 3]) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for i in 0..=30 {
            for j in 0..=30 {
                let (u, v) = (i as f32 / 30.0, j as f32 / 30.0);
                let mut p = f(u, v);
                p[2] += 0.001 * ((i * 7 + j * 13) % 5) as f32 / 4.0;
                out.push(p);
            }
        }
        out
    }

    #[test]
    fn walls_and_long_stretches_are_no_target_and_objects_are() {
        // A bin's side: 30 cm along the table, 10 cm tall, leaning 10 degrees out.
        let side = surface(|u, v| [0.3 * u, 0.02 * v, 0.1 * v]);
        let s = shape(side.iter().copied()).unwrap();
        assert!(wall(&s), "{s:?}");
        assert!(!graspable(side.into_iter()));
        // A piece of it, 12 cm long, is a wall too.
        assert!(!graspable(
            surface(|u, v| [0.12 * u, 0.0, 0.08 * v]).into_iter()
        ));
        // A standing can's seen half bends: not flat.
        let can = surface(|u, v| {
            let a = std::f32::consts::PI * u;
            [0.03 * a.cos(), -0.03 * a.sin(), 0.12 * v]
        });
        assert!(graspable(can.into_iter()));
        // A standing box seen with its top: a side 12 x 15 cm and the top 12 x 6 cm.
        let mut boxed = surface(|u, v| [0.12 * u, 0.0, 0.15 * v]);
        boxed.extend(surface(|u, v| [0.12 * u, 0.06 * v, 0.15]));
        assert!(graspable(boxed.into_iter()));
        // A book lying flat, 25 x 18 cm: flat but not upright.
        assert!(graspable(
            surface(|u, v| [0.25 * u, 0.18 * v, 0.03]).into_iter()
        ));
        // A stretch 40 cm long lying on the table, diagonal to the axes: too long.
        let stretch = surface(|u, v| [0.28 * u + 0.02 * v, 0.28 * u - 0.02 * v, 0.01 * v]);
        assert!(shape(stretch.iter().copied()).unwrap().length > MAX_LENGTH);
        assert!(!graspable(stretch.into_iter()));
        assert!(shape(std::iter::empty()).is_none());
        assert!(!graspable(std::iter::empty()));
    }
}
