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
//! [`surface`] works on the depth image's pixel grid instead of voxels: a normal and a bend per
//! pixel, seeds cut at concave folds and at depth edges between neighbouring pixels, grown into
//! the folds, and neighbouring segments joined where their seam is convex, where one long piece
//! continues another, where a piece lies inside another, or where one is seen inside the other's
//! round rim (an open container's inside). It separates more touching objects
//! than [`convex`] and keeps more thin ones whole (`docs/perception.md`).
//!
//! [`score`] compares segments with per-point object ids (the simulator's ray caster knows which
//! object every pixel hit): an object is *matched* when some segment overlaps it with IoU >= 0.5,
//! *over-segmented* when two or more segments each hold at least 20% of it, *under-segmented*
//! when its best segment holds at least 20% of another object too.

use std::collections::HashMap;

use nalgebra::{SymmetricEigen, Vector3};

use crate::sets::{join, root};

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

/// The centroid of `pts` and the normal of the plane through them (the direction of least
/// spread), of either sign.
fn fit_plane(pts: &[Vector3<f32>]) -> (Vector3<f32>, Vector3<f32>) {
    let (mean, cov) = super::cloud::scatter(pts);
    let e = SymmetricEigen::new(cov);
    (
        mean,
        e.eigenvectors.column(e.eigenvalues.imin()).into_owned(),
    )
}

/// `n` or `-n`, whichever points along `towards`.
fn facing(n: Vector3<f32>, towards: Vector3<f32>) -> Vector3<f32> {
    if n.dot(&towards) < 0.0 { -n } else { n }
}

/// Two segments' labels, the smaller first.
type Pair = (usize, usize);
/// The points either side of a seam between two segments: the first's, the second's.
type Seam = (Vec<usize>, Vec<usize>);

/// The groups of at least `min_points`, each sorted, largest first (ties by first point).
fn largest_first(groups: HashMap<usize, Vec<usize>>, min_points: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = groups
        .into_values()
        .filter(|g| g.len() >= min_points)
        .map(|mut g| {
            g.sort_unstable();
            g
        })
        .collect();
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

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
            let normal = if around.len() >= MIN_VOXEL_POINTS {
                facing(fit_plane(&around).1, eye - centroid)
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
                join(&mut parent, i, j);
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
    largest_first(groups, s.min_points)
}

/// Tuning of [`surface`]. The defaults are the best of a sweep on simulated piles other than
/// the benchmark's (`benches/segmentation.rs`, `docs/perception.md`), but for the fold
/// threshold, [`SurfaceSettings::concave`], and the wider seam fit,
/// [`SurfaceSettings::seam_wide`], which real frames set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSettings {
    /// Half-width (grid cells) of the window a point's normal is fitted over.
    pub normal_window: i32,
    /// Half-width (grid cells) of the window a point's bend is averaged over.
    pub concave_window: i32,
    /// Points farther apart than this (metres) are not in each other's window, whatever their
    /// pixels.
    pub radius: f32,
    /// Neighbouring pixels whose points lie farther apart than this (metres) are across a depth
    /// edge.
    pub jump: f32,
    /// A point whose mean bend towards its window, `(n_i - n_j) . (p_i - p_j) / |p_i - p_j|`, is
    /// below minus this lies on a concave fold. 0.04: real surfaces (painted glass, cases,
    /// fruit) bend more than simulated meshes, and at the simulated piles' best, 0.02, real
    /// objects fall apart; at 0.04 the simulated piles lose about 1% of their matched objects
    /// and their class and grasps do not fall (`docs/perception.md`).
    pub concave: f32,
    /// Patches smaller than this (points) do not seed a segment; their points are grown into.
    pub min_seed: usize,
    /// Join neighbouring segments whose sides meet without a concave fold (fitted over
    /// `seam_window` cells on either side of the seam).
    pub merge: bool,
    pub seam_window: i32,
    /// Sides whose normals are this close (degrees) are joined whatever the bend.
    pub seam_smooth_deg: f32,
    /// A bend across the seam down to minus this still counts as convex.
    pub seam_concave: f32,
    /// Upright sides (see `seam_wide_upright`) that meet neither convexly nor smoothly over
    /// `seam_window` are fitted again over this many cells (within `seam_wide_radius` of the
    /// seam) and joined when they are smooth there: a groove or a kink across one upright
    /// surface whose two sides lie in one plane beyond it (a stereo sensor's ripple across a
    /// standing bottle, a flashlight's groove). 0: not tried.
    pub seam_wide: i32,
    pub seam_wide_radius: f32,
    /// Sides whose normals' vertical part (z up: the base frame) is at most this are upright.
    /// Flat faces are left to the narrow fit: an object lying on another meets it across
    /// faces that are parallel a little farther out (a knife on a book, offset by the knife's
    /// few millimetres), which the wider fit would take for one surface.
    pub seam_wide_upright: f32,
    /// Seams shorter than this (pixel pairs) are not judged.
    pub seam_min: usize,
    /// A step: sides parallel (as `seam_smooth_deg`) whose centroids' line has a component
    /// along their normal of more than this (0.9: within 26 degrees of it), one face above the
    /// other. It is not joined as convex or smooth when the higher side's segment lies on the
    /// lower's, which reaches beyond it (more than `seam_step_tolerance`, metres, across the
    /// table): a box lying on a larger box. A lower side inside the higher one's extent is a
    /// recess (a plate's well in its rim) and is judged as any seam. Above 1: never.
    pub seam_step: f32,
    pub seam_step_tolerance: f32,
    /// Two elongated segments (the spread along their long axis at least `continue_elongation`
    /// times the next) whose long axes, and the line between their centroids, lie within this
    /// (degrees) of each other continue one long object across a step (a flashlight's head and
    /// body, a knife's handle and blade): joined whatever the bend at the seam. 0: never.
    pub continue_deg: f32,
    pub continue_elongation: f32,
    /// A segment at least this share of whose neighbouring grid cells (the 8 around each of its
    /// points, empty cells included) hold one other, larger segment, joined to it across no
    /// depth edge, lies inside that segment: joined to it (a geode's crystal hollow, a patch of a
    /// face cut off by a fold of noise). Above 1: never.
    pub enclosed: f32,
    /// An open container's inside and outside: a segment whose top (its points within this
    /// many metres of its highest) lies on a circle across the table (a rim), and a neighbour
    /// whose top lies on that rim, at its height, and whose points lie within it, within
    /// `rim_tolerance` (metres), are one object (a bowl, a pot or a cup, cut at its near rim
    /// into the outer wall and what is seen over it). 0: never.
    pub rim_band: f32,
    pub rim_tolerance: f32,
    /// One object seen in two pieces either side of what stands in front of it (a box behind
    /// a can): two segments whose nearest points lie at most this far apart (metres), whose
    /// cross-sections square to the line between those points agree (the highest point per
    /// centimetre across the table within `occluded_offset`, metres, on average), and the grid
    /// cells between which hold, besides cells with no point, only points nearer the camera
    /// than that line, at least `occluded_front` of the cells, are one object. 0: never.
    pub occluded_gap: f32,
    pub occluded_offset: f32,
    pub occluded_front: f32,
    pub min_points: usize,
}

impl Default for SurfaceSettings {
    fn default() -> Self {
        SurfaceSettings {
            normal_window: 2,
            concave_window: 2,
            radius: 0.02,
            jump: 0.008,
            concave: 0.04,
            min_seed: 30,
            merge: true,
            seam_window: 3,
            seam_smooth_deg: 15.0,
            seam_concave: 0.1,
            seam_wide: 10,
            seam_wide_radius: 0.04,
            seam_wide_upright: 0.5,
            seam_min: 3,
            seam_step: 0.9,
            seam_step_tolerance: 0.01,
            continue_deg: 20.0,
            continue_elongation: 2.5,
            enclosed: 0.5,
            rim_band: 0.01,
            rim_tolerance: 0.015,
            occluded_gap: 0.15,
            occluded_offset: 0.005,
            occluded_front: 0.6,
            min_points: 40,
        }
    }
}

/// Segments of `points[indices]` on the depth image's own pixel grid, largest first, each a
/// sorted list of point indices. `pixels[i]` is the pixel point `i` came from (every
/// `stride`-th of the image), `eye` the camera's position.
///
/// 1. Each point gets a normal (PCA over the points of its grid window, turned to the camera)
///    and its mean bend towards the window; a point bent inwards (a concave fold, where two
///    objects touch) is no seed.
/// 2. Seed points join their 8 grid neighbours unless a depth edge lies between them (their
///    points more than `jump` apart); patches of at least `min_seed` points become segments.
/// 3. The segments grow, breadth first, into the other points across no depth edge; what none
///    reaches makes pieces of its own (a low object of sparse, noisy points).
/// 4. Neighbouring segments whose sides along the seam meet convexly or smoothly (a flat object
///    cut by noise, a cylinder's side and top) unless one lies on the other a step above it (a
///    box on a larger box, `seam_step`), or smoothly a little farther from the seam (a
///    groove across one surface), or of which one long piece continues the other (a
///    flashlight's head and body), are joined, longest seam first.
/// 5. A segment most of whose surroundings on the grid are one larger segment, joined to it
///    across no depth edge, is joined to it (a hollow inside its rim).
/// 6. A segment whose top lies on a neighbour's round rim, at its height, and which lies inside
///    it, is joined to it (an open container's inside, seen over its near rim).
/// 7. Two segments of one cross-section, between which the grid holds only what stands in
///    front of them (and pixels without a reading), are joined (one object seen either side
///    of an occluder, `occluded_gap`).
///
/// Segments below `min_points` are dropped.
pub fn surface(
    points: &[[f32; 3]],
    pixels: &[(u32, u32)],
    indices: &[usize],
    eye: [f32; 3],
    stride: u32,
    s: &SurfaceSettings,
) -> Vec<Vec<usize>> {
    assert_eq!(points.len(), pixels.len(), "a pixel for every point");
    if indices.is_empty() {
        return Vec::new();
    }
    let g = Grid::new(points, pixels, indices, eye, stride, s);
    // 1. Normals and seeds.
    let normals = g.normals();
    let seed = g.seeds(&normals);
    // 2. Patches of seeds; 3. grown into the rest, and pieces of what none reaches.
    let mut label = g.patches(&seed);
    g.grow(&mut label);
    g.pieces(&mut label);
    // 4. Seams.
    if s.merge {
        g.merge_seams(&mut label);
    }
    // 5. Segments inside others; 6. open containers' insides.
    g.join_enclosed(&mut label);
    g.join_openings(&mut label);
    // 7. Pieces of one face either side of an occluder.
    g.join_occluded(&mut label);
    let mut groups: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, l) in label.iter().enumerate() {
        if let Some(l) = l {
            groups.entry(*l).or_default().push(indices[k]);
        }
    }
    largest_first(groups, s.min_points)
}

/// The points [`surface`] cuts, on the depth image's pixel grid: point `k` is `indices[k]`, at
/// `pos[k]` in cell `cells[k]`; labels are per point slot.
struct Grid<'a> {
    s: &'a SurfaceSettings,
    eye: Vector3<f32>,
    pos: Vec<Vector3<f32>>,
    cells: Vec<(i32, i32)>,
    /// Grid cell -> slot, `u32::MAX` where no point is.
    grid: Vec<u32>,
    w: i32,
    h: i32,
}

/// A point's label: a patch's root slot, or `len` + slot for a piece nothing reached.
type Labels = Vec<Option<usize>>;

/// The four neighbours of a cell ahead of it in row-major order (with the other four, looked
/// at from them, its eight).
const STEPS: [(i32, i32); 4] = [(1, 0), (0, 1), (1, 1), (1, -1)];

impl<'a> Grid<'a> {
    fn new(
        points: &[[f32; 3]],
        pixels: &[(u32, u32)],
        indices: &[usize],
        eye: [f32; 3],
        stride: u32,
        s: &'a SurfaceSettings,
    ) -> Self {
        let stride = stride.max(1);
        let v3 = |p: &[f32; 3]| Vector3::new(p[0], p[1], p[2]);
        let cell = |i: usize| ((pixels[i].0 / stride) as i32, (pixels[i].1 / stride) as i32);
        let cells: Vec<(i32, i32)> = indices.iter().map(|&i| cell(i)).collect();
        let (w, h) = cells
            .iter()
            .fold((0, 0), |(w, h), &(u, v)| (w.max(u + 1), h.max(v + 1)));
        let mut grid = vec![u32::MAX; (w as usize) * (h as usize)];
        for (k, &(u, v)) in cells.iter().enumerate() {
            grid[(v * w + u) as usize] = k as u32;
        }
        Grid {
            s,
            eye: v3(&eye),
            pos: indices.iter().map(|&i| v3(&points[i])).collect(),
            cells,
            grid,
            w,
            h,
        }
    }

    fn len(&self) -> usize {
        self.pos.len()
    }

    /// The point in cell `(u, v)`, if any.
    fn at(&self, u: i32, v: i32) -> Option<usize> {
        if u < 0 || v < 0 || u >= self.w || v >= self.h {
            return None;
        }
        let k = self.grid[(v * self.w + u) as usize];
        (k != u32::MAX).then_some(k as usize)
    }

    /// The points of the grid cells within `r` of point `k`'s (itself included).
    fn around(&self, k: usize, r: i32) -> impl Iterator<Item = usize> + '_ {
        let (u, v) = self.cells[k];
        (-r..=r)
            .flat_map(move |dv| (-r..=r).map(move |du| (u + du, v + dv)))
            .filter_map(move |(a, b)| self.at(a, b))
    }

    /// Those of them within [`SurfaceSettings::radius`] of it.
    fn window(&self, k: usize, r: i32) -> impl Iterator<Item = usize> + '_ {
        self.within(k, r, self.s.radius)
    }

    /// Those of them within `radius` of it.
    fn within(&self, k: usize, r: i32, radius: f32) -> impl Iterator<Item = usize> + '_ {
        self.around(k, r)
            .filter(move |&j| (self.pos[j] - self.pos[k]).norm() < radius)
    }

    /// Whether neighbouring points `a` and `b` lie on one side of a depth edge.
    fn linked(&self, a: usize, b: usize) -> bool {
        (self.pos[a] - self.pos[b]).norm() < self.s.jump
    }

    /// Each point's normal, turned to the camera (`None`: too few neighbours for one).
    fn normals(&self) -> Vec<Option<Vector3<f32>>> {
        (0..self.len())
            .map(|k| {
                let near: Vec<Vector3<f32>> = self
                    .window(k, self.s.normal_window)
                    .map(|j| self.pos[j])
                    .collect();
                (near.len() >= 6).then(|| facing(fit_plane(&near).1, self.eye - self.pos[k]))
            })
            .collect()
    }

    /// Whether each point is a seed: it has a normal and does not lie on a concave fold.
    fn seeds(&self, normals: &[Option<Vector3<f32>>]) -> Vec<bool> {
        let pos = &self.pos;
        (0..self.len())
            .map(|k| {
                let Some(nk) = normals[k] else { return false };
                let (mut sum, mut count) = (0.0f32, 0usize);
                for j in self.window(k, self.s.concave_window) {
                    if j == k {
                        continue;
                    }
                    let Some(nj) = normals[j] else { continue };
                    let d = pos[k] - pos[j];
                    let dist = d.norm();
                    if dist < 1e-6 {
                        continue;
                    }
                    sum += (nk - nj).dot(&d) / dist;
                    count += 1;
                }
                count > 0 && sum / (count as f32) > -self.s.concave
            })
            .collect()
    }

    /// Seeds joined to their neighbouring seeds across no depth edge; the labels of the patches
    /// of at least `min_seed` points, none elsewhere.
    fn patches(&self, seed: &[bool]) -> Labels {
        let mut parent: Vec<usize> = (0..self.len()).collect();
        for k in 0..self.len() {
            if !seed[k] {
                continue;
            }
            let (u, v) = self.cells[k];
            for (du, dv) in STEPS {
                let Some(j) = self.at(u + du, v + dv) else {
                    continue;
                };
                if seed[j] && self.linked(k, j) {
                    join(&mut parent, k, j);
                }
            }
        }
        let mut size = vec![0usize; self.len()];
        for (k, _) in seed.iter().enumerate().filter(|(_, s)| **s) {
            size[root(&mut parent, k)] += 1;
        }
        (0..self.len())
            .map(|k| {
                if !seed[k] {
                    return None;
                }
                let r = root(&mut parent, k);
                (size[r] >= self.s.min_seed).then_some(r)
            })
            .collect()
    }

    /// The patches grown, breadth first, into the unlabelled points across no depth edge.
    fn grow(&self, label: &mut Labels) {
        let mut frontier: Vec<usize> = (0..self.len()).filter(|&k| label[k].is_some()).collect();
        while !frontier.is_empty() {
            let mut next = Vec::new();
            for &k in &frontier {
                for j in self.around(k, 1) {
                    if label[j].is_none() && self.linked(k, j) {
                        label[j] = label[k];
                        next.push(j);
                    }
                }
            }
            frontier = next;
        }
    }

    /// What no patch reached (a low object of sparse, noisy points): pieces of their own.
    fn pieces(&self, label: &mut Labels) {
        for k in 0..self.len() {
            if label[k].is_some() {
                continue;
            }
            label[k] = Some(self.len() + k);
            let mut stack = vec![k];
            while let Some(a) = stack.pop() {
                for j in self.around(a, 2) {
                    if label[j].is_none() && self.linked(a, j) {
                        label[j] = label[k];
                        stack.push(j);
                    }
                }
            }
        }
    }

    /// Neighbouring segments whose sides along the seam between them meet without a concave
    /// fold (fitted over `seam_window` cells, wider than a point's normal), or smoothly, or
    /// smoothly when fitted over `seam_wide` cells, are one surface: joined, longest seam first.
    fn merge_seams(&self, label: &mut Labels) {
        let s = self.s;
        let mut seams: HashMap<Pair, Seam> = HashMap::new();
        for k in 0..self.len() {
            let (u, v) = self.cells[k];
            for (du, dv) in STEPS {
                let Some(j) = self.at(u + du, v + dv) else {
                    continue;
                };
                let (Some(a), Some(b)) = (label[k], label[j]) else {
                    continue;
                };
                if a == b || !self.linked(k, j) {
                    continue;
                }
                let (key, x, y) = if a < b {
                    ((a, b), k, j)
                } else {
                    ((b, a), j, k)
                };
                let e = seams.entry(key).or_default();
                e.0.push(x);
                e.1.push(y);
            }
        }
        // A side of a seam: the centroid and normal of segment `l`'s points within `cells` grid
        // cells and `radius` of the seam's points `edge`.
        let side = |edge: &[usize], l: usize, cells: i32, radius: f32| {
            let mut near: Vec<usize> = edge
                .iter()
                .flat_map(|&k| self.within(k, cells, radius))
                .filter(|&j| label[j] == Some(l))
                .collect();
            near.sort_unstable();
            near.dedup();
            if near.len() < 8 {
                return None;
            }
            let near: Vec<Vector3<f32>> = near.iter().map(|&j| self.pos[j]).collect();
            let (mean, n) = fit_plane(&near);
            Some((mean, facing(n, self.eye - mean)))
        };
        // Each segment's centroid and long axis, where it is elongated.
        let mut members: HashMap<usize, Vec<Vector3<f32>>> = HashMap::new();
        if s.continue_deg > 0.0 {
            for (k, l) in label.iter().enumerate() {
                if let Some(l) = l {
                    members.entry(*l).or_default().push(self.pos[k]);
                }
            }
        }
        let long: HashMap<usize, (Vector3<f32>, Vector3<f32>)> = members
            .into_iter()
            .filter_map(|(l, pts)| {
                let (mean, cov) = super::cloud::scatter(&pts);
                let e = SymmetricEigen::new(cov);
                let mut order = [0, 1, 2];
                order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
                let (first, second) = (e.eigenvalues[order[0]], e.eigenvalues[order[1]]);
                let ratio = s.continue_elongation * s.continue_elongation;
                (second > 0.0 && first >= ratio * second)
                    .then(|| (l, (mean, e.eigenvectors.column(order[0]).into_owned())))
            })
            .collect();
        let along = s.continue_deg.to_radians().cos();
        let continues = |a: usize, b: usize| match (long.get(&a), long.get(&b)) {
            (Some((ma, xa)), Some((mb, xb))) => {
                let d = ma - mb;
                let dist = d.norm();
                dist > 1e-6
                    && xa.dot(xb).abs() >= along
                    && (d / dist).dot(xa).abs() >= along
                    && (d / dist).dot(xb).abs() >= along
            }
            _ => false,
        };
        let mut pairs: Vec<(Pair, Seam)> = seams.into_iter().collect();
        pairs.sort_by(|a, b| b.1.0.len().cmp(&a.1.0.len()).then(a.0.cmp(&b.0)));
        // Labels are point slots (patches) or `len` + slot (pieces nothing reached).
        let mut merged: Vec<usize> = (0..2 * self.len()).collect();
        let smooth = s.seam_smooth_deg.to_radians().cos();
        // Each group's extent across the table (x, y: min and max), kept at its root.
        let mut extent: HashMap<usize, [f32; 4]> = HashMap::new();
        for (k, l) in label.iter().enumerate() {
            if let Some(l) = l {
                let p = self.pos[k];
                let e = extent
                    .entry(*l)
                    .or_insert([f32::MAX, f32::MAX, f32::MIN, f32::MIN]);
                *e = union(*e, [p.x, p.y, p.x, p.y]);
            }
        }
        for ((a, b), (ea, eb)) in pairs {
            if ea.len() < s.seam_min {
                continue;
            }
            let (w, r) = (s.seam_window, s.radius);
            let (Some((ca, na)), Some((cb, nb))) = (side(&ea, a, w, r), side(&eb, b, w, r)) else {
                continue;
            };
            let d = ca - cb;
            let dist = d.norm();
            if dist < 1e-6 {
                continue;
            }
            let convex = (na - nb).dot(&(d / dist)) > -s.seam_concave;
            let wide = || {
                let (w, r) = (s.seam_wide, s.seam_wide_radius);
                let upright = |n: &Vector3<f32>| n.z.abs() <= s.seam_wide_upright;
                w > 0
                    && upright(&na)
                    && upright(&nb)
                    && matches!(
                        (side(&ea, a, w, r), side(&eb, b, w, r)),
                        (Some((_, wa)), Some((_, wb)))
                            if upright(&wa) && upright(&wb) && wa.dot(&wb) >= smooth
                    )
            };
            // A step: parallel sides, one above the other. A stack (the higher lies on the
            // lower, which reaches out beyond it) is two objects; a recess (the lower inside the
            // higher's extent: a plate's well in its rim) is one.
            let (ra, rb) = (root(&mut merged, a), root(&mut merged, b));
            let stack = stacked((ca, na, extent[&ra]), (cb, nb, extent[&rb]), s);
            if (!stack && (convex || na.dot(&nb) >= smooth)) || wide() || continues(a, b) {
                join(&mut merged, a, b);
                if ra != rb {
                    let joined = union(extent[&ra], extent[&rb]);
                    extent.insert(root(&mut merged, a), joined);
                }
            }
        }
        for l in label.iter_mut().flatten() {
            *l = root(&mut merged, *l);
        }
    }

    /// Joins each segment that lies inside another ([`SurfaceSettings::enclosed`]), smallest
    /// first, to the segment around it.
    fn join_enclosed(&self, label: &mut Labels) {
        if self.s.enclosed > 1.0 {
            return;
        }
        let mut size: HashMap<usize, usize> = HashMap::new();
        for l in label.iter().flatten() {
            *size.entry(*l).or_default() += 1;
        }
        // Per segment: its neighbouring cells not its own, and those of each other segment
        // across no depth edge.
        let mut around: HashMap<usize, (usize, HashMap<usize, usize>)> = HashMap::new();
        for k in 0..self.len() {
            let Some(a) = label[k] else { continue };
            let (u, v) = self.cells[k];
            let e = around.entry(a).or_default();
            for dv in -1..=1 {
                for du in -1..=1 {
                    if (du, dv) == (0, 0) {
                        continue;
                    }
                    match self.at(u + du, v + dv) {
                        Some(j) if label[j] == Some(a) => {}
                        Some(j) => {
                            e.0 += 1;
                            if let Some(b) = label[j].filter(|_| self.linked(k, j)) {
                                *e.1.entry(b).or_default() += 1;
                            }
                        }
                        None => e.0 += 1,
                    }
                }
            }
        }
        let mut order: Vec<usize> = around.keys().copied().collect();
        order.sort_by_key(|l| (size[l], *l));
        let mut merged: Vec<usize> = (0..2 * self.len()).collect();
        for a in order {
            let (all, by) = &around[&a];
            let host = by
                .iter()
                .filter(|(b, _)| size[b] > size[&a])
                .max_by_key(|(b, n)| (**n, std::cmp::Reverse(**b)));
            if let Some((&b, &n)) = host
                && *all > 0
                && n as f32 >= self.s.enclosed * *all as f32
            {
                join(&mut merged, b, a);
            }
        }
        for l in label.iter_mut().flatten() {
            *l = root(&mut merged, *l);
        }
    }

    /// Joins the insides of open containers to their outsides ([`SurfaceSettings::rim_band`]),
    /// neighbours on the grid whether or not a depth edge lies between them (the near rim hides
    /// the inside's edge), in rounds until none joins.
    fn join_openings(&self, label: &mut Labels) {
        let s = self.s;
        if s.rim_band <= 0.0 {
            return;
        }
        let mut pairs: Vec<Pair> = Vec::new();
        for k in 0..self.len() {
            let (u, v) = self.cells[k];
            for (du, dv) in STEPS {
                let Some(j) = self.at(u + du, v + dv) else {
                    continue;
                };
                if let (Some(a), Some(b)) = (label[k], label[j])
                    && a != b
                {
                    pairs.push((a.min(b), a.max(b)));
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut merged: Vec<usize> = (0..2 * self.len()).collect();
        loop {
            let mut members: HashMap<usize, Vec<Vector3<f32>>> = HashMap::new();
            for (k, l) in label.iter().enumerate() {
                if let Some(l) = l {
                    members
                        .entry(root(&mut merged, *l))
                        .or_default()
                        .push(self.pos[k]);
                }
            }
            let rims: HashMap<usize, Rim> = members
                .iter()
                .filter_map(|(l, pts)| Rim::fit(pts, s.rim_band).map(|r| (*l, r)))
                .collect();
            let mut touched: Vec<usize> = Vec::new();
            let mut current: Vec<Pair> = pairs
                .iter()
                .map(|&(a, b)| {
                    let (ra, rb) = (root(&mut merged, a), root(&mut merged, b));
                    (ra.min(rb), ra.max(rb))
                })
                .filter(|(a, b)| a != b)
                .collect();
            current.sort_unstable();
            current.dedup();
            for (a, b) in current {
                if touched.contains(&a) || touched.contains(&b) {
                    continue;
                }
                let inside = |outer: usize, inner: usize| {
                    rims.get(&outer)
                        .is_some_and(|r| r.holds(&members[&inner], s.rim_band, s.rim_tolerance))
                };
                if inside(a, b) || inside(b, a) {
                    join(&mut merged, a, b);
                    touched.extend([a, b]);
                }
            }
            if touched.is_empty() {
                break;
            }
        }
        for l in label.iter_mut().flatten() {
            *l = root(&mut merged, *l);
        }
    }

    /// Joins the pieces of one object seen either side of what stands in front of it
    /// ([`SurfaceSettings::occluded_gap`]): segments of at least `min_points`, each pair whose
    /// nearest points (of at most [`OCCLUDED_SAMPLE`] of each) lie within the gap, when their
    /// cross-sections agree ([`Grid::same_profile`]) and the grid cells on the line between
    /// those points hold, besides the two segments' own and cells without a point, only points
    /// nearer the camera than that line (by more than `jump`), at least `occluded_front` of the
    /// cells ([`Grid::occluder_between`]).
    fn join_occluded(&self, label: &mut Labels) {
        let s = self.s;
        if s.occluded_gap <= 0.0 {
            return;
        }
        let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
        for (k, l) in label.iter().enumerate() {
            if let Some(l) = l {
                members.entry(*l).or_default().push(k);
            }
        }
        let mut segs: Vec<(usize, Vec<usize>)> = members
            .into_iter()
            .filter(|(_, m)| m.len() >= s.min_points)
            .collect();
        segs.sort_unstable_by_key(|(l, _)| *l);
        let sample = |m: &[usize]| -> Vec<usize> {
            let step = m.len().div_ceil(OCCLUDED_SAMPLE).max(1);
            m.iter().step_by(step).copied().collect()
        };
        let samples: Vec<Vec<usize>> = segs.iter().map(|(_, m)| sample(m)).collect();
        // Each segment's box, so that pairs farther apart than the gap are passed over.
        let boxes: Vec<(Vector3<f32>, Vector3<f32>)> = segs
            .iter()
            .map(|(_, m)| {
                m.iter().fold(
                    (Vector3::repeat(f32::MAX), Vector3::repeat(f32::MIN)),
                    |(lo, hi), k| (lo.inf(&self.pos[*k]), hi.sup(&self.pos[*k])),
                )
            })
            .collect();
        let apart = |i: usize, j: usize| {
            let ((lo_a, hi_a), (lo_b, hi_b)) = (boxes[i], boxes[j]);
            let d = (lo_b - hi_a).sup(&(lo_a - hi_b)).sup(&Vector3::zeros());
            d.norm() > s.occluded_gap
        };
        let mut merged: Vec<usize> = (0..2 * self.len()).collect();
        for i in 0..segs.len() {
            for j in i + 1..segs.len() {
                if apart(i, j) {
                    continue;
                }
                let nearest = samples[i]
                    .iter()
                    .flat_map(|a| samples[j].iter().map(move |b| (*a, *b)))
                    .min_by(|x, y| {
                        let d = |(a, b): &(usize, usize)| (self.pos[*a] - self.pos[*b]).norm();
                        d(x).total_cmp(&d(y))
                    });
                let Some((a, b)) = nearest else { continue };
                let gap = self.pos[b] - self.pos[a];
                if gap.norm() > s.occluded_gap {
                    continue;
                }
                let (la, lb) = (segs[i].0, segs[j].0);
                if self.same_profile(&segs[i].1, &segs[j].1, gap)
                    && self.occluder_between(label, a, b, la, lb)
                {
                    join(&mut merged, la, lb);
                }
            }
        }
        for l in label.iter_mut().flatten() {
            *l = root(&mut merged, *l);
        }
    }

    /// Whether two segments are pieces of one object that runs across the table along `gap`
    /// (from the one to the other): their cross-sections across it (the highest point per
    /// [`PROFILE_BIN`] across the table, square to `gap`) overlap on at least half of the
    /// smaller's and lie within `occluded_offset` of each other there on average (a box's face
    /// and top, a lying can's side, an upright face's edge).
    fn same_profile(&self, a: &[usize], b: &[usize], gap: Vector3<f32>) -> bool {
        let along = Vector3::new(gap.x, gap.y, 0.0);
        if along.norm() < 0.5 * gap.norm() || along.norm() < 1e-6 {
            return false;
        }
        let across = Vector3::new(-along.y, along.x, 0.0) / along.norm();
        let profile = |m: &[usize]| -> HashMap<i32, f32> {
            let mut top: HashMap<i32, f32> = HashMap::new();
            for k in m {
                let p = self.pos[*k];
                let bin = (p.dot(&across) / PROFILE_BIN).floor() as i32;
                let t = top.entry(bin).or_insert(f32::MIN);
                *t = t.max(p.z);
            }
            top
        };
        let (pa, pb) = (profile(a), profile(b));
        let shared: Vec<f32> = pa
            .iter()
            .filter_map(|(bin, za)| pb.get(bin).map(|zb| (za - zb).abs()))
            .collect();
        let smaller = pa.len().min(pb.len());
        shared.len() >= 3
            && 2 * shared.len() >= smaller
            && shared.iter().sum::<f32>() / (shared.len() as f32) <= self.s.occluded_offset
    }

    /// Whether the cells on the grid line from slot `a` to slot `b` hold, besides points of
    /// segments `la` and `lb` and cells without a point, only points nearer the camera than the
    /// line from `a`'s point to `b`'s (by more than `jump`), at least `occluded_front` of them.
    fn occluder_between(&self, label: &Labels, a: usize, b: usize, la: usize, lb: usize) -> bool {
        let ((u0, v0), (u1, v1)) = (self.cells[a], self.cells[b]);
        let n = (u1 - u0).abs().max((v1 - v0).abs());
        if n < 2 {
            return false;
        }
        let (mut front, mut cells) = (0, 0);
        for t in 1..n {
            let f = t as f32 / n as f32;
            let u = u0 + ((u1 - u0) as f32 * f).round() as i32;
            let v = v0 + ((v1 - v0) as f32 * f).round() as i32;
            cells += 1;
            let Some(k) = self.at(u, v) else { continue };
            if label[k] == Some(la) || label[k] == Some(lb) {
                continue;
            }
            let behind = self.pos[a] + (self.pos[b] - self.pos[a]) * f;
            if (self.pos[k] - self.eye).norm() < (behind - self.eye).norm() - self.s.jump {
                front += 1;
            } else {
                return false;
            }
        }
        front as f32 >= self.s.occluded_front * cells as f32
    }
}

/// Points of each segment [`Grid::join_occluded`] looks for the nearest pair among.
const OCCLUDED_SAMPLE: usize = 200;
/// Bins of a segment's cross-section ([`Grid::same_profile`], metres).
const PROFILE_BIN: f32 = 0.01;

/// A round rim across the table: the circle (base frame x, y) through a segment's top.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rim {
    centre: [f64; 2],
    radius: f64,
    /// The height of the segment's highest point.
    top: f32,
}

impl Rim {
    /// The circle through the points of `pts` within `band` of the highest (a least-squares
    /// circle, Kasa's), when it is one: at least 12 points, a radius of 2-30 cm, points within
    /// 4 mm (or 5% of the radius) of it on average, and around at least 100 degrees of it.
    fn fit(pts: &[Vector3<f32>], band: f32) -> Option<Rim> {
        let top = pts.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let ring: Vec<[f64; 2]> = pts
            .iter()
            .filter(|p| p.z >= top - band)
            .map(|p| [p.x as f64, p.y as f64])
            .collect();
        if ring.len() < 12 {
            return None;
        }
        let n = ring.len() as f64;
        let m = ring
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        // About the mean: x^2 + y^2 + D x + E y + F = 0 in least squares.
        let ring: Vec<[f64; 2]> = ring.iter().map(|p| [p[0] - m[0], p[1] - m[1]]).collect();
        let (mut a, mut b) = (
            nalgebra::Matrix3::<f64>::zeros(),
            nalgebra::Vector3::<f64>::zeros(),
        );
        for &[x, y] in &ring {
            let row = nalgebra::Vector3::new(x, y, 1.0);
            a += row * row.transpose();
            b -= row * (x * x + y * y);
        }
        let sol = a.lu().solve(&b)?;
        let (cx, cy) = (-sol[0] / 2.0, -sol[1] / 2.0);
        let r2 = cx * cx + cy * cy - sol[2];
        if r2.is_nan() || r2 <= 0.0 {
            return None;
        }
        let radius = r2.sqrt();
        if !(0.02..=0.3).contains(&radius) {
            return None;
        }
        let rms = (ring
            .iter()
            .map(|&[x, y]| (((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - radius).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        if rms > 0.004f64.max(0.05 * radius) {
            return None;
        }
        let mut angles: Vec<f64> = ring.iter().map(|&[x, y]| (y - cy).atan2(x - cx)).collect();
        angles.sort_by(f64::total_cmp);
        let gap = angles.windows(2).map(|w| w[1] - w[0]).fold(
            angles[0] + std::f64::consts::TAU - angles[angles.len() - 1],
            f64::max,
        );
        if std::f64::consts::TAU - gap < 100f64.to_radians() {
            return None;
        }
        Some(Rim {
            centre: [m[0] + cx, m[1] + cy],
            radius,
            top,
        })
    }

    /// Whether the segment of `pts` is seen inside this rim: its highest point at the rim's
    /// height, its top (its points within `band` of the highest) on the rim, and at least 95%
    /// of its points within it, each within `tolerance`.
    fn holds(&self, pts: &[Vector3<f32>], band: f32, tolerance: f32) -> bool {
        let top = pts.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        if (top - self.top).abs() > tolerance {
            return false;
        }
        let r = |p: &Vector3<f32>| {
            ((p.x as f64 - self.centre[0]).powi(2) + (p.y as f64 - self.centre[1]).powi(2)).sqrt()
        };
        let mut off: Vec<f64> = pts
            .iter()
            .filter(|p| p.z >= top - band)
            .map(|p| (r(p) - self.radius).abs())
            .collect();
        off.sort_by(f64::total_cmp);
        let tol = tolerance as f64;
        let within = pts.iter().filter(|p| r(p) <= self.radius + tol).count();
        off[off.len() / 2] <= tol && within as f64 >= 0.95 * pts.len() as f64
    }
}

/// The smallest extent `[x0, y0, x1, y1]` holding both `a` and `b`.
fn union(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    [
        a[0].min(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].max(b[3]),
    ]
}

/// Whether two sides of a seam, each `(centroid, normal, extent across the table of its
/// segment: [x0, y0, x1, y1])`, are a step where one object lies on another
/// ([`SurfaceSettings::seam_step`]): parallel, one above the other, and the lower segment reaching
/// out beyond the higher (a box on a larger box), not lying inside it (a plate's well in its rim).
fn stacked(
    (ca, na, ea): (Vector3<f32>, Vector3<f32>, [f32; 4]),
    (cb, nb, eb): (Vector3<f32>, Vector3<f32>, [f32; 4]),
    s: &SurfaceSettings,
) -> bool {
    let d = ca - cb;
    let dist = d.norm();
    if dist < 1e-6 || na.dot(&nb) < s.seam_smooth_deg.to_radians().cos() {
        return false;
    }
    if (d / dist).dot(&(na + nb).normalize()).abs() <= s.seam_step {
        return false;
    }
    let (h, l) = if ca.z > cb.z { (ea, eb) } else { (eb, ea) };
    let t = s.seam_step_tolerance;
    !(l[0] >= h[0] - t && l[1] >= h[1] - t && l[2] <= h[2] + t && l[3] <= h[3] + t)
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

    /// A surface on a grid of `step` (metres) cells: the point `at(x, y)` in cell `(u, v)`, with
    /// `(x, y) = (u, v) * step`, wherever it gives one, for `w` x `h` cells.
    fn grid_surface(
        w: u32,
        h: u32,
        step: f32,
        at: impl Fn(f32, f32) -> Option<[f32; 3]>,
    ) -> (Vec<[f32; 3]>, Vec<(u32, u32)>) {
        let mut points = Vec::new();
        let mut pixels = Vec::new();
        for v in 0..h {
            for u in 0..w {
                if let Some(p) = at(u as f32 * step, v as f32 * step) {
                    points.push(p);
                    pixels.push((u, v));
                }
            }
        }
        (points, pixels)
    }

    /// How many segments [`surface`] cuts the points into, seen from `eye`.
    fn surfaces(
        (points, pixels): &(Vec<[f32; 3]>, Vec<(u32, u32)>),
        eye: [f32; 3],
        s: &SurfaceSettings,
    ) -> usize {
        let all: Vec<usize> = (0..points.len()).collect();
        surface(points, pixels, &all, eye, 1, s).len()
    }

    /// A V-groove 2.5 mm deep and 1 cm wide across the middle of an 8 cm face.
    fn groove(t: f32) -> f32 {
        0.0025 * (1.0 - (t - 0.04).abs() / 0.005).max(0.0)
    }

    #[test]
    fn a_groove_across_an_upright_face_is_joined_where_its_sides_lie_in_one_plane() {
        // A face 10 x 8 cm standing upright, seen from in front, with a groove across it: the
        // groove's walls fold inwards, so the face falls in two at the groove; a little farther
        // from the seam both sides are the one plane.
        let wall = grid_surface(50, 40, 0.002, |x, z| Some([x, 0.04 + groove(z), z]));
        let eye = [0.05, -0.6, 0.04];
        let s = SurfaceSettings::default();
        let narrow = SurfaceSettings { seam_wide: 0, ..s };
        assert_eq!(surfaces(&wall, eye, &narrow), 2, "the groove cuts the face");
        assert_eq!(surfaces(&wall, eye, &s), 1);
    }

    #[test]
    fn a_groove_across_a_flat_face_is_left_to_the_narrow_fit() {
        // The same face lying flat, seen from above: flat faces parallel across a fold are as
        // often a thin object lying on another as one surface, so it stays cut.
        let top = grid_surface(50, 40, 0.002, |x, y| Some([x, y, 0.03 - groove(y)]));
        assert_eq!(
            surfaces(&top, [0.05, 0.04, 0.6], &SurfaceSettings::default()),
            2
        );
    }

    #[test]
    fn a_step_is_a_stack_when_the_lower_segment_reaches_beyond_the_higher() {
        let s = SurfaceSettings::default();
        let up = Vector3::new(0.0, 0.0, 1.0);
        let v = |x: f32, y: f32, z: f32| Vector3::new(x, y, z);
        // A Kinect frame of a box lying on a larger one (the Object Segmentation Database's
        // learn17, seen by replay): the two sides' centroids 1 cm apart in height, 2 mm across;
        // the upper box 10 x 8 cm, the lower 16 x 12 cm reaching out beyond it.
        let upper = (v(0.522, -0.011, 0.066), up, [0.47, -0.05, 0.57, 0.03]);
        let lower = (v(0.522, -0.013, 0.056), up, [0.45, -0.07, 0.61, 0.05]);
        assert!(stacked(upper, lower, &s));
        assert!(stacked(lower, upper, &s), "either order");
        // A plate's well 1 cm below its rim, inside the rim's extent: a recess, one object.
        let rim = (v(0.50, 0.0, 0.03), up, [0.40, -0.10, 0.60, 0.10]);
        let well = (v(0.50, 0.002, 0.02), up, [0.42, -0.08, 0.58, 0.08]);
        assert!(!stacked(rim, well, &s));
        // One face cut by noise: the centroids' line lies in the face.
        let left = (v(0.50, 0.0, 0.05), up, [0.45, -0.05, 0.50, 0.05]);
        let right = (v(0.51, 0.0, 0.0502), up, [0.50, -0.05, 0.56, 0.05]);
        assert!(!stacked(left, right, &s));
        // A box's top and side meet at a convex edge: not parallel.
        let side = (
            v(0.52, -0.05, 0.03),
            v(0.0, -1.0, 0.0),
            [0.47, -0.05, 0.57, -0.05],
        );
        assert!(!stacked(upper, side, &s));
        // Above 1, never.
        let never = SurfaceSettings {
            seam_step: 2.0,
            ..s
        };
        assert!(!stacked(upper, lower, &never));
    }

    #[test]
    fn an_open_cup_is_one_object_with_what_is_seen_over_its_rim() {
        let (band, tol) = (0.01, 0.015);
        let v = |x: f32, y: f32, z: f32| Vector3::new(x, y, z);
        // A cup 10 cm high and 10 cm across at (0.5, 0), seen from the front (-y) and above:
        // its outer wall's near half, and over the near rim its far wall's inside and its floor.
        let arc = |r: f32, from: f32, to: f32, z0: f32, z1: f32| -> Vec<Vector3<f32>> {
            let mut out = Vec::new();
            for i in 0..=36 {
                let a = (from + (to - from) * i as f32 / 36.0).to_radians();
                for j in 0..=10 {
                    out.push(v(
                        0.5 + r * a.cos(),
                        r * a.sin(),
                        z0 + (z1 - z0) * j as f32 / 10.0,
                    ));
                }
            }
            out
        };
        let outer = arc(0.05, 180.0, 360.0, 0.0, 0.10);
        let rim = Rim::fit(&outer, band).expect("the near rim is round");
        assert!((rim.radius - 0.05).abs() < 0.002, "{rim:?}");
        assert!((rim.centre[0] - 0.5).abs() < 0.002 && rim.centre[1].abs() < 0.002);
        let mut inside = arc(0.047, 0.0, 180.0, 0.005, 0.10);
        for i in 0..20 {
            for j in 0..20 {
                let (x, y) = (-0.04 + 0.004 * i as f32, -0.01 + 0.0025 * j as f32);
                if x * x + y * y < 0.045 * 0.045 {
                    inside.push(v(0.5 + x, y, 0.005));
                }
            }
        }
        assert!(rim.holds(&inside, band, tol));
        // A cup of the same height beside it is not inside; nor is a ball in it below the rim.
        let beside: Vec<Vector3<f32>> = outer.iter().map(|p| p + v(0.11, 0.0, 0.0)).collect();
        assert!(!rim.holds(&beside, band, tol));
        let ball: Vec<Vector3<f32>> = inside.iter().map(|p| v(p.x, p.y, p.z.min(0.06))).collect();
        assert!(!rim.holds(&ball, band, tol));
        // A box's top edges are no rim, nor is a short arc.
        let mut square = Vec::new();
        for i in 0..=20 {
            let t = -0.05 + 0.005 * i as f32;
            square.extend([v(0.45, t, 0.1), v(0.55, t, 0.1), v(0.5 + t, -0.05, 0.1)]);
        }
        assert_eq!(Rim::fit(&square, band), None);
        assert_eq!(Rim::fit(&arc(0.05, 250.0, 320.0, 0.09, 0.10), band), None);
    }

    /// A box 10 cm long, 4 cm deep and `height` high along x, seen from above and in front (-y):
    /// grid rows `t` over its top (far to near) and down its front face; with `pole`, an upright
    /// can of 1.2 cm radius at x = 5 cm in front of it hides the middle, with the 4 mm shadows
    /// of a structured-light sensor either side; `right_height`: the half beyond the can (x >
    /// 5 cm) is another box of that height.
    fn box_behind_a_can(pole: bool, right_height: f32) -> (Vec<[f32; 3]>, Vec<(u32, u32)>) {
        grid_surface(50, 50, 0.002, |x, t| {
            let r = 0.012;
            if (x - 0.05).abs() < r {
                return pole.then(|| [x, -(r * r - (x - 0.05).powi(2)).sqrt(), 0.12 - t]);
            }
            if (x - 0.05).abs() < r + 0.004 {
                return None;
            }
            let h = if x > 0.05 { right_height } else { 0.06 };
            Some(if t < 0.04 {
                [x, 0.09 - t, h]
            } else {
                [x, 0.05, (h - (t - 0.04)).max(0.0)]
            })
        })
    }

    #[test]
    fn a_box_seen_either_side_of_a_can_in_front_is_one_object() {
        let eye = [0.05, -0.5, 0.4];
        let s = SurfaceSettings::default();
        // The box and the can.
        assert_eq!(surfaces(&box_behind_a_can(true, 0.06), eye, &s), 2);
        let never = SurfaceSettings {
            occluded_gap: 0.0,
            ..s
        };
        assert_eq!(surfaces(&box_behind_a_can(true, 0.06), eye, &never), 3);
        // Nothing in front: two boxes with a gap between them, not one behind something.
        assert_eq!(surfaces(&box_behind_a_can(false, 0.06), eye, &s), 2);
        assert_eq!(surfaces(&box_behind_a_can(false, 0.06), eye, &never), 2);
        // Beyond the can a box 2 cm lower: another object.
        assert_eq!(surfaces(&box_behind_a_can(true, 0.04), eye, &s), 3);
    }

    #[test]
    fn two_balls_touching_stay_apart_with_the_wider_fit() {
        // Two spheres of 3.2 cm radius 6 cm apart, seen from above: their caps meet in a valley
        // between steep sides, and beyond it each side bends away from the other.
        let balls = grid_surface(60, 40, 0.002, |x, y| {
            let cap = |cx: f32| {
                let d2 = (x - cx).powi(2) + (y - 0.04).powi(2);
                (d2 < 0.032f32.powi(2)).then(|| (0.032f32.powi(2) - d2).sqrt())
            };
            let z = match (cap(0.03), cap(0.09)) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
            z.map(|z| [x, y, z])
        });
        let s = SurfaceSettings::default();
        assert_eq!(surfaces(&balls, [0.06, 0.04, 0.6], &s), 2);
    }

    /// The top of a cylinder lying along x from `x0`, seen from above: radius 1.2 cm up to
    /// 10 cm along it, then 1.5 cm up to its end at 18 cm (a flashlight's body and head),
    /// centred on `y0`.
    fn flashlight(x: f32, y: f32, x0: f32, y0: f32) -> Option<f32> {
        let t = x - x0;
        let r = match t {
            t if !(0.0..=0.18).contains(&t) => return None,
            t if t < 0.10 => 0.012,
            _ => 0.015,
        };
        let d = y - y0;
        (d.abs() < r).then(|| r + (r * r - d * d).sqrt())
    }

    #[test]
    fn two_tools_side_by_side_stay_apart() {
        // Two of them touching along their length: elongated and parallel, but side by side,
        // not one continuing the other (`SurfaceSettings::continue_deg`).
        let tools = grid_surface(100, 40, 0.002, |x, y| {
            let z = match (flashlight(x, y, 0.01, 0.02), flashlight(x, y, 0.01, 0.05)) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
            z.map(|z| [x, y, z])
        });
        let (points, pixels) = &tools;
        let all: Vec<usize> = (0..points.len()).collect();
        let segs = surface(
            points,
            pixels,
            &all,
            [0.1, 0.035, 0.6],
            1,
            &Default::default(),
        );
        assert_eq!(segs.len(), 2);
        let side = |seg: &Vec<usize>| {
            seg.iter().map(|&i| points[i][1]).sum::<f32>() / (seg.len() as f32) < 0.035
        };
        assert_ne!(side(&segs[0]), side(&segs[1]), "one tool each");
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
