//! Grasps judged on what the camera saw: the scene as points (no meshes), the table as a plane,
//! and the gripper's three boxes of the execution test ([`Gripper`]).
//!
//! [`Observed::place`] puts a grasp (a surface point, a rotation, an opening) at its deepest
//! insertion along the approach at which neither the final pose nor the straight approach to it
//! from [`APPROACH_BACK`] back meets an obstacle or comes within [`TABLE_CLEARANCE`] of the
//! table. What the camera did not see below a seen point is taken as solid: every obstacle point
//! stands for the column from it down to the table (so a tilted finger cannot slip under the
//! hidden lower half of a lying cylinder). [`Observed::judge`] then predicts the execution test
//! from the target's points: each finger closes until it meets a point, the two must stop on
//! points either side of the centre plane, and the surface each pad meets (a plane fitted to the
//! points within [`BAND`] of the pad) must face it within the friction cone. A surface seen only
//! as an edge is taken to run straight along the approach from it (a top-down grasp meets the
//! hidden side of a box as a wall below its top face's far edge).
//!
//! A grasp's depth is then chosen by [`Observed::best`]: the fittest of the free depths from the
//! deepest to [`DEPTH_SEARCH`] above it (a bowl's rim holds only where the pads stay on its
//! straight top, not deep where its wall curves in).
//!
//! Everything here sees only the observed cloud: planners and the model's grasp selection use it;
//! only the simulator's execution test sees the true meshes.

use parry3d::math::{Pose, Rotation, Vector};

use super::{
    bounded,
    gripper::{APPROACH_BACK, FRICTION, Gripper, corner},
    wrench::{self, GRAVITY, LIFT_FACTOR, PATCH_DEPTH, PadContact},
};
use crate::{
    classes::{BULK_DENSITY, BULK_DENSITY_ANY, class_index},
    geom,
    perception::{DepthView, cloud::Plane},
};

/// The friction coefficient the judge's wrench test assumes: below the pads' ([`FRICTION`]),
/// since a surface's slant fitted to noisy points errs towards facing the pad (a lying cylinder
/// seen from above looks less curved than it is).
pub const JUDGE_FRICTION: f32 = 0.35;

/// Points of each pad's seen contact band the judge's wrench test uses
/// ([`wrench::patch_extremes`]).
pub const BAND_POINTS: usize = 5;

/// The centre and the box on the table of a target's seen points ([`Observed::centre`]): across
/// the table the middle of their extent, up from it half their highest point's height; the box's
/// volume is that extent times that height (world axes across the table). Without a table, the
/// lowest point stands for it.
fn extent(target: &[Vector], table: Option<&Plane>) -> (Vector, f32) {
    if target.is_empty() {
        return (Vector::ZERO, 0.0);
    }
    let (normal, d) = match table {
        Some(p) => (Vector::from(p.normal).normalize_or(Vector::Z), p.d),
        None => (
            Vector::Z,
            target.iter().map(|p| p.z).fold(f32::MAX, f32::min),
        ),
    };
    let (lo, hi) = geom::bounds(target.iter().copied());
    let top = target
        .iter()
        .map(|p| p.dot(normal) - d)
        .fold(0.0f32, f32::max);
    let middle = (lo + hi) / 2.0;
    // The middle moved along the table's normal to half the top's height.
    let centre = middle - normal * (middle.dot(normal) - d - top / 2.0);
    let across = hi - lo;
    // The extent across the table: the box's sides other than the one nearest the normal.
    let k = normal.abs().max_position();
    let sides: Vec<f32> = (0..3).filter(|i| *i != k).map(|i| across[i]).collect();
    (centre, sides[0] * sides[1] * top)
}

/// Step of the insertion-depth search (metres).
pub const DEPTH_STEP: f32 = 0.0025;
/// Least height of any gripper corner above the table (metres).
pub const TABLE_CLEARANCE: f32 = 0.002;
/// Points this close to a finger's stopping point form the surface it meets (metres).
pub const BAND: f32 = 0.004;
/// Margin below the friction cone's half-angle a predicted contact must keep (radians).
pub const CONE_MARGIN: f32 = 0.05;
/// A finger must stop at least this far from the centre plane (metres), or it touched nothing.
pub const MIN_OFFSET: f32 = 0.001;
/// Fewest points a surface met by a pad must show to count as a contact.
pub const MIN_SUPPORT: usize = 3;
/// Points a contact's surface must show for its full score (fewer scale it down).
pub const FULL_SUPPORT: usize = 12;
/// Points within this distance of a pad's front or back edge (along the approach) do not count
/// as touching it (metres): a surface the pad only grazes with its tip does not hold.
pub const PAD_EDGE: f32 = 0.003;

/// Only this close to a pad's tip (along the approach) does a pad meet a surface it rests on
/// (metres; see [`Observed::judge_placed`]).
pub const TIP_BAND: f32 = 0.008;

/// A grasp placed on the observed scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Gripper frame in the world at the deepest free insertion.
    pub pose: Pose,
    /// A seen point, not the table or the finger length, kept it from going deeper.
    pub held_up: bool,
    /// The free shallower depths, deepest first.
    pub shallower: Vec<Pose>,
}

/// The observed scene a grasp is judged against.
#[derive(Debug, Clone)]
pub struct Observed {
    pub gripper: Gripper,
    /// The target's points at full resolution, world frame (what the fingers close on), found
    /// by where they are ([`Cubes`]).
    target: Vec<Vector>,
    target_cubes: Cubes,
    /// Every point seen above the table (the target included), thinned, world frame, found by
    /// where it stands on the table ([`Columns`]).
    obstacles: Columns,
    /// The table plane (height 0 on it, positive above), if one is known.
    pub table: Option<Plane>,
    /// The depth image, if known: fingers in space hidden behind a seen surface are counted
    /// ([`Judged::hidden`]).
    pub view: Option<DepthView>,
    /// The target's estimated centre of mass (world): the middle of its seen points across the
    /// table, half its seen height above the table.
    pub centre: Vector,
    /// The target's box on the table (cubic metres): the seen points' extent across the table
    /// times their height.
    volume: f32,
    /// The bulk density it is weighed by (kg/m^3): [`BULK_DENSITY_ANY`], or the class's
    /// ([`Observed::weighed_as`]).
    bulk_density: f32,
}

/// What a finger is predicted to meet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Distance of the pad from the centre plane when it stops (metres).
    pub offset: f32,
    /// Angle between the closing axis and the normal of the surface it meets (radians).
    pub angle: f32,
    /// Points that surface was fitted to.
    pub support: usize,
}

/// A grasp placed and judged on the observed scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// Gripper frame in the world at the chosen insertion depth.
    pub pose: Pose,
    pub width: f32,
    /// Left (-y) and right (+y) finger.
    pub contacts: [Option<Contact>; 2],
    /// Predicted to pass the execution test.
    pub pass: bool,
    /// Share of the fingers' volume in space hidden behind a seen surface
    /// ([`Observed::hidden`]): what the fingers may meet there was not seen.
    pub hidden: f32,
    /// The smaller of the two contacts' margins inside the friction cone, as a share of the
    /// cone's half-angle, each scaled down when its surface shows fewer than [`FULL_SUPPORT`]
    /// points, and at most 1 - the grip the lift needs over the gripper's
    /// ([`Observed::grip_needed`]): 1 = well-seen surfaces face the pads squarely and the weight
    /// is light. At most 0 when predicted to fail, ranked by how near it comes to holding:
    /// -0.25 to 0 needs more grip than the gripper has, -0.4 to -0.3 cannot balance the weight,
    /// -1 to -0.5 outside the friction cone, -1 closes on nothing.
    pub score: f32,
    pub reason: &'static str,
}

/// A grasp judged up to the wrench test ([`Observed::judge_unweighed`]), which
/// [`Observed::weigh`] runs: its [`Judged`] as it stands scores the grasp as if its grip held
/// the weight (the cone margin), the most the wrench test leaves it, so [`fitness`] of it bounds
/// the finished grasp's; where the grasp already failed, it is the finished judgement.
#[derive(Debug, Clone)]
pub struct Unweighed {
    pub judged: Judged,
    /// The cone margin.
    margin: f32,
    /// Each pad's contact band (gripper frame) where the wrench test is still to run.
    bands: Option<[Vec<Vector>; 2]>,
}

/// The friction cone's half-angle.
pub fn cone_angle() -> f32 {
    FRICTION.atan()
}

/// How far above its deepest free depth a grasp is tried ([`Observed::best`], metres).
pub const DEPTH_SEARCH: f32 = 0.02;
/// A judged score at or below which no [`fitness`] is positive: centring adds at most 0.1.
const UNFIT: f32 = -0.1;
/// Fitness lost per share of the fingers in hidden space ([`fitness`]).
pub const HIDDEN_WEIGHT: f32 = 5.0;

/// How good a judged grasp looks: its margin inside the friction cone ([`Judged::score`]), plus
/// up to 0.1 for fingers that stop at equal distances from the centre plane (a grasp centred on
/// what it holds keeps its margin when the object sits a little elsewhere than seen), less
/// [`HIDDEN_WEIGHT`] per share of the fingers in space the camera could not see
/// ([`Judged::hidden`]).
pub fn fitness(j: &Judged) -> f32 {
    let centring = match j.contacts {
        [Some(a), Some(b)] => 1.0 - (a.offset - b.offset).abs() / j.width.max(1e-3),
        _ => 0.0,
    };
    j.score + 0.1 * centring - HIDDEN_WEIGHT * j.hidden
}

impl Observed {
    pub fn new(
        gripper: Gripper,
        target: Vec<Vector>,
        obstacles: Vec<Vector>,
        table: Option<Plane>,
    ) -> Self {
        let obstacles = Columns::new(obstacles, table.as_ref());
        let target_cubes = Cubes::new(&target);
        let (centre, volume) = extent(&target, table.as_ref());
        Observed {
            gripper,
            target,
            target_cubes,
            obstacles,
            table,
            view: None,
            centre,
            volume,
            bulk_density: BULK_DENSITY_ANY,
        }
    }

    /// The same scene, the gripper squeezing with `force_n` newtons ([`Gripper::force_n`]).
    pub fn with_grip(mut self, force_n: f32) -> Self {
        self.gripper.force_n = force_n;
        self
    }

    /// The same scene, the target weighed as an object of `class` ([`BULK_DENSITY`]; unknown
    /// classes keep [`BULK_DENSITY_ANY`]).
    pub fn weighed_as(mut self, class: &str) -> Self {
        if let Some(i) = class_index(class) {
            self.bulk_density = BULK_DENSITY[i];
        }
        self
    }

    /// The target's estimated weight (newtons): its box on the table times its bulk density.
    pub fn weight_n(&self) -> f32 {
        self.volume * self.bulk_density * GRAVITY
    }

    /// The grip (newtons) the seen contact bands (gripper-frame points of each pad, left and
    /// right) need to lift the target's estimated weight at its estimated centre, times
    /// [`LIFT_FACTOR`] ([`wrench::grip_needed`]): each band thinned to [`BAND_POINTS`], every
    /// point pushed along the normal of the plane fitted to its band ([`plane_fit`]). `None` when
    /// no grip holds it.
    pub fn grip_needed(&self, pose: &Pose, bands: [&[Vector]; 2]) -> Option<f32> {
        let mut contacts = Vec::new();
        for (i, (side, band)) in [-1.0f32, 1.0].into_iter().zip(bands).enumerate() {
            if band.is_empty() {
                return None;
            }
            let refs: Vec<&Vector> = band.iter().collect();
            let prior_c = self.hidden_slope(pose);
            let (b, c, d) = curved_fit_of(&refs, prior_c);
            // The fitted surface touches the pad where it comes within PATCH_DEPTH of the pad's
            // nearest reach (a surface tilted against the pad touches it along one edge; one
            // curved across the pad, along its crest or its two edges).
            let reach: Vec<f32> = band
                .iter()
                .map(|l| side * (b * l.x + c * l.z + d * l.x * l.x))
                .collect();
            let top = reach.iter().copied().fold(f32::MIN, f32::max);
            let patch: Vec<usize> = (0..band.len())
                .filter(|k| reach[*k] >= top - PATCH_DEPTH)
                .collect();
            let coords: Vec<(f32, f32)> = patch.iter().map(|k| (band[*k].x, band[*k].z)).collect();
            for k in wrench::patch_extremes(&coords, BAND_POINTS) {
                let l = band[patch[k]];
                // The pad on `side` pushes towards -side along y; the surface's normal there
                // tilts by the fitted slopes.
                let inward =
                    pose.rotation * (Vector::new(b + 2.0 * d * l.x, -1.0, c) * side).normalize();
                contacts.push(PadContact {
                    pad: i,
                    point: pose.transform_point(l),
                    normal: inward,
                });
            }
        }
        let closing = pose.rotation * Vector::Y;
        let per_newton = wrench::grip_needed(
            &contacts,
            [closing, -closing],
            self.centre,
            Vector::new(0.0, 0.0, -1.0),
            JUDGE_FRICTION,
        )?;
        Some(per_newton * self.weight_n().max(1e-3) * LIFT_FACTOR)
    }

    /// The slope `c` (along the approach) of the surface a pad at `pose` is taken to meet where
    /// its band shows no slant ([`plane_fit`]): a wall straight down from the edge seen, along
    /// the table's normal (what the camera did not see below a seen point is solid). With the
    /// closing axis level, that wall runs along the approach (0); pitched, it leans against it.
    /// 0 for an approach within 0.3 of level (the wall would be nearly along the pad), and
    /// for a lean under 1e-4.
    pub fn hidden_slope(&self, pose: &Pose) -> f32 {
        let up = self.table.map_or(Vector::Z, |p| {
            Vector::from(p.normal).normalize_or(Vector::Z)
        });
        let u = pose.rotation.inverse() * up;
        let c = if u.z.abs() < 0.3 { 0.0 } else { u.y / u.z };
        // A level closing axis's rounding error is no lean.
        if c.abs() < 1e-4 { 0.0 } else { c }
    }

    /// The target's points, as given to [`Observed::new`].
    pub fn target(&self) -> &[Vector] {
        &self.target
    }

    /// Every point seen above the table, as given to [`Observed::new`].
    pub fn obstacles(&self) -> &[Vector] {
        &self.obstacles.points
    }

    /// The same scene, seen in `view`.
    pub fn with_view(mut self, view: DepthView) -> Self {
        self.view = Some(view);
        self
    }

    /// The share of sample points of the two fingers that lie in space hidden behind a seen
    /// surface (0 without a depth view): each finger's volume open at `pose`, and its pad face
    /// swept from there to where it is predicted to stop (`stops`: distance from the centre plane
    /// per finger, `None` = to the centre plane).
    pub fn hidden(&self, pose: &Pose, width: f32, stops: [Option<f32>; 2]) -> f32 {
        let Some(view) = &self.view else {
            return 0.0;
        };
        let g = &self.gripper;
        let (mut hidden, mut n) = (0usize, 0usize);
        let mut sample = |l: Vector| {
            n += 1;
            hidden += (view.seen_free(pose.transform_point(l)) == Some(false)) as usize;
        };
        let (hx, ht, hz) = (
            g.finger_width / 2.0,
            g.finger_thickness / 2.0,
            g.finger_depth / 2.0,
        );
        for (side, stop) in [-1.0f32, 1.0].into_iter().zip(stops) {
            let stop = stop.unwrap_or(0.0).min(width / 2.0);
            for step in 0..4 {
                // The pad face from the open position (step 0, with the finger's back face) to
                // the stop.
                let y = width / 2.0 - (width / 2.0 - stop) * step as f32 / 3.0;
                for i in 0..3 {
                    for k in 0..6 {
                        let x = (i as f32 - 1.0) * hx;
                        let z = (k as f32 / 5.0 * 2.0 - 1.0) * hz;
                        sample(Vector::new(x, side * y, z));
                        if step == 0 {
                            sample(Vector::new(x, side * (y + 2.0 * ht), z));
                        }
                    }
                }
            }
        }
        hidden as f32 / n.max(1) as f32
    }

    /// The deepest insertion of a grasp at surface point `point` with `rotation` and opening
    /// `width` (see the module doc), or `None` when every depth from `+finger_depth/2` (the
    /// gripper origin that far beyond the point along the approach) to `-finger_depth/2` is
    /// blocked.
    pub fn place(&self, point: Vector, rotation: Rotation, width: f32) -> Option<Pose> {
        self.placement(point, rotation, width).map(|p| p.pose)
    }

    /// [`Observed::place`], with whether a seen point (not the table or the finger length) kept
    /// the gripper from going deeper.
    pub fn placement(&self, point: Vector, rotation: Rotation, width: f32) -> Option<Placement> {
        self.placement_among(point, rotation, width, false)
    }

    /// [`Observed::placement`] visiting the points whose columns can reach the sweep, or, with
    /// `every`, every obstacle point (the same answer, the tests' check of [`Columns`]).
    fn placement_among(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        every: bool,
    ) -> Option<Placement> {
        let g = &self.gripper;
        let approach = rotation * Vector::Z;
        let steps = (g.finger_depth / DEPTH_STEP).round() as usize;
        let depth = |k: usize| g.finger_depth / 2.0 - k as f32 * DEPTH_STEP;
        // blocked[k]: depth k is forbidden; by_points[k]: by a seen point.
        let mut blocked = vec![false; steps + 1];
        let mut by_points = vec![false; steps + 1];
        let depths: Vec<f32> = (0..=steps).map(depth).collect();
        let boxes = g.boxes(width);
        if let Some(plane) = &self.table {
            let n = Vector::new(plane.normal[0], plane.normal[1], plane.normal[2]);
            let base = n.dot(point) - plane.d;
            // Lowest corner of any box at depth 0, relative to the point.
            let lowest = boxes
                .iter()
                .flat_map(|(local, cuboid)| {
                    (0..8).map(move |i| {
                        let c = local.transform_point(corner(cuboid.half_extents, i));
                        n.dot(rotation * c)
                    })
                })
                .fold(f32::MAX, f32::min);
            let rate = n.dot(approach);
            for (k, b) in blocked.iter_mut().enumerate() {
                let d = depth(k);
                let h = |d: f32| base + lowest + rate * d;
                *b = h(d) < TABLE_CLEARANCE || h(d - APPROACH_BACK) < TABLE_CLEARANCE;
            }
        }
        let inv = rotation.inverse();
        // The column below an obstacle point runs along `down` (gripper frame) for `height`.
        let (down, floor) = match &self.table {
            Some(plane) => {
                let n = Vector::new(plane.normal[0], plane.normal[1], plane.normal[2]);
                (inv * -n, Some((n, plane.d)))
            }
            None => (Vector::ZERO, None),
        };
        // Only the columns standing inside the box one swept part spans can meet that part.
        for part in &boxes {
            let reach = self.obstacles.reach(
                point,
                rotation,
                std::slice::from_ref(part),
                depth(steps),
                depth(0),
            );
            let among: Box<dyn Iterator<Item = &Vector>> = if every {
                Box::new(self.obstacles.points.iter())
            } else {
                Box::new(self.obstacles.within(reach))
            };
            for q in among {
                let l = inv * (*q - point);
                let height = floor.map_or(0.0, |(n, d)| (n.dot(*q) - d).max(0.0));
                let (local, cuboid) = part;
                let (c, h) = (local.translation, cuboid.half_extents);
                // The part s in [s0, s1] of the column l + s down (s in [0, height]) inside the
                // box's x and y extents.
                let (mut s0, mut s1) = (0.0f32, height);
                for (p, u, c, h) in [(l.x, down.x, c.x, h.x), (l.y, down.y, c.y, h.y)] {
                    if u.abs() < 1e-6 {
                        if (p - c).abs() > h {
                            s1 = -1.0;
                        }
                    } else {
                        let (a, b) = ((c - h - p) / u, (c + h - p) / u);
                        s0 = s0.max(a.min(b));
                        s1 = s1.min(a.max(b));
                    }
                }
                if s0 > s1 {
                    continue;
                }
                let (za, zb) = (l.z + s0 * down.z, l.z + s1 * down.z);
                // Inside this box at depth d' when |z - d' - c.z| <= h.z for some z in
                // [za, zb]; the approach sweeps d' over [d - back, d].
                let (lo, hi) = (
                    za.min(zb) - c.z - h.z,
                    za.max(zb) - c.z + h.z + APPROACH_BACK,
                );
                // The depths fall with k: those in [lo, hi] are one run.
                let from = depths.partition_point(|d| *d > hi);
                let to = depths.partition_point(|d| *d >= lo);
                if from < to {
                    by_points[from..to].fill(true);
                }
            }
        }
        let free: Vec<usize> = (0..=steps)
            .filter(|k| !blocked[*k] && !by_points[*k])
            .collect();
        let k = *free.first()?;
        Some(Placement {
            pose: Pose::from_parts(point + approach * depth(k), rotation),
            held_up: k > 0 && by_points[k - 1],
            shallower: free[1..]
                .iter()
                .map(|k| Pose::from_parts(point + approach * depth(*k), rotation))
                .collect(),
        })
    }

    /// Places a grasp ([`Observed::place`]) and predicts the execution test (module doc). `None`
    /// when it cannot be placed.
    pub fn judge(&self, point: Vector, rotation: Rotation, width: f32) -> Option<Judged> {
        let p = self.placement(point, rotation, width)?;
        Some(self.judge_placed(&p, width))
    }

    /// The grasp at its fittest free depth ([`fitness`]) from the deepest to [`DEPTH_SEARCH`]
    /// above it (the deeper on a tie); `None` when it cannot be placed. The one placement rule
    /// of planners, the model's grasp selection and the dataset's labels. Only the depths that
    /// could still be the fittest are weighed ([`bounded::top_k`]).
    pub fn best(&self, point: Vector, rotation: Rotation, width: f32) -> Option<Judged> {
        self.best_on(point, rotation, width, 1)
    }

    /// [`Observed::best`], the depths judged and weighed `at_once` at a time on all cores when
    /// `at_once` > 1: the same answer, sooner where the cores would otherwise wait (one chain of
    /// annealing), for a few more linear programs (a depth weighed beside the one that wins).
    pub fn best_on(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        at_once: usize,
    ) -> Option<Judged> {
        let depths =
            self.unweighed_depths_on(point, rotation, width, DEPTH_SEARCH, at_once > 1, true);
        self.best_of_on(&depths, at_once)
    }

    /// The fittest of `depths` ([`Observed::unweighed_depths`]) once weighed, the first on a
    /// tie, weighing only those whose fitness before weighing could still beat it
    /// ([`bounded::top_k`]). `None` when there are none.
    pub fn best_of(&self, depths: &[Unweighed]) -> Option<Judged> {
        self.best_of_on(depths, 1)
    }

    /// [`Observed::best_of`], weighing `at_once` depths at a time (on all cores when more than 1).
    fn best_of_on(&self, depths: &[Unweighed], at_once: usize) -> Option<Judged> {
        let bounds: Vec<f32> = depths.iter().map(|u| fitness(&u.judged)).collect();
        bounded::top_k(&bounds, 1, at_once, |i| {
            let j = self.weigh(depths[i].clone());
            Some((fitness(&j), j))
        })
        .pop()
        .map(|(_, _, j)| j)
    }

    /// The grasp judged at its deepest free depth and at every free depth up to `up` metres
    /// shallower, deepest first: a rim may hold only where the pads stay on its straight top.
    pub fn judge_depths(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        up: f32,
    ) -> Vec<Judged> {
        self.unweighed_depths(point, rotation, width, up)
            .into_iter()
            .map(|u| self.weigh(u))
            .collect()
    }

    /// [`Observed::judge_depths`] up to the wrench test.
    pub fn unweighed_depths(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        up: f32,
    ) -> Vec<Unweighed> {
        self.unweighed_depths_on(point, rotation, width, up, false, true)
    }

    /// [`Observed::unweighed_depths`] where some depth could have a positive [`fitness`] (a score
    /// above -0.1: centring adds at most 0.1, hidden space only takes away), and `true`; else the
    /// depths short of the hidden-space test (their hidden shares left at 0, every fitness at or
    /// below 0 whatever they are), and `false`. What a bound on the fitness needs: most grasps
    /// tried on a cloud miss or meet a surface outside the friction cone at every depth.
    pub fn unweighed_depths_if_fit(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        up: f32,
    ) -> (Vec<Unweighed>, bool) {
        let mut depths = self.unweighed_depths_on(point, rotation, width, up, false, false);
        let fit = depths.iter().any(|u| u.judged.score > UNFIT);
        if fit {
            for u in &mut depths {
                u.judged.hidden = self.hidden_of(&u.judged);
            }
        }
        (depths, fit)
    }

    /// [`Observed::unweighed_depths`], the depths judged on all cores with `parallel`, and short of
    /// the hidden-space test unless `seen` ([`Observed::unweighed_unseen`]).
    fn unweighed_depths_on(
        &self,
        point: Vector,
        rotation: Rotation,
        width: f32,
        up: f32,
        parallel: bool,
        seen: bool,
    ) -> Vec<Unweighed> {
        use rayon::prelude::*;
        let Some(p) = self.placement(point, rotation, width) else {
            return Vec::new();
        };
        let deepest = p.pose.translation;
        // What lies below a shallower pad could have been reached: a pad meeting it only with
        // its tip rests on it, as if held up.
        let shallower: Vec<Placement> = p
            .shallower
            .iter()
            .take_while(|pose| (pose.translation - deepest).length() <= up + 1e-6)
            .map(|pose| Placement {
                pose: *pose,
                held_up: true,
                shallower: Vec::new(),
            })
            .collect();
        let placements: Vec<&Placement> = std::iter::once(&p).chain(&shallower).collect();
        // The target's points that may lie between the fingers at any of these depths, turned
        // into the gripper's axes once: the depths share the rotation, so each depth's gripper-frame
        // points are these moved by its own translation, the very coordinates turning and moving
        // each point gives (a pose maps a point as rotation * point + translation). The points of
        // the box spanning every depth, and of a slab a little wider than the fingers across x and
        // y (the same at every depth), stand in for each depth's cubes ([`Cubes::within`]); each
        // depth then keeps exactly its own ([`Observed::between`]).
        let (hx, hz, hw) = self.finger_region(width);
        let last = placements[placements.len() - 1].pose.translation;
        let span = (last - deepest).length();
        let slack = Vector::splat(0.002);
        let spanning = Pose::from_parts((deepest + last) * 0.5, rotation);
        let near = self.target_cubes.within(
            &spanning,
            Vector::new(hx, hw, hz + span / 2.0) + slack,
            self.target.len(),
        );
        let inv0 = p.pose.inverse();
        let turned: Vec<Vector> = near
            .iter()
            .map(|i| inv0.rotation * self.target[*i as usize])
            .filter(|r| {
                let l = *r + inv0.translation;
                l.x.abs() <= hx + 1e-4 && l.y.abs() < hw + 1e-4
            })
            .collect();
        let judge = |q: &&Placement| {
            let inv = q.pose.inverse();
            let between = turned
                .iter()
                .map(|r| *r + inv.translation)
                .filter(|l| within_fingers(*l, hx, hz, hw))
                .collect();
            if seen {
                self.unweighed_between(q, width, between)
            } else {
                self.unweighed_unseen(q, width, between)
            }
        };
        if parallel {
            placements.par_iter().map(judge).collect()
        } else {
            placements.iter().map(judge).collect()
        }
    }

    /// Half the finger region's extents: across the pad (x), along the approach (z, less the pad's
    /// rounded edge) and half the opening (y).
    fn finger_region(&self, width: f32) -> (f32, f32, f32) {
        let g = &self.gripper;
        (
            g.finger_width / 2.0,
            g.finger_depth / 2.0 - PAD_EDGE,
            width / 2.0,
        )
    }

    /// The target's points between the fingers of a grasp at `pose` opened `width` (gripper
    /// frame), in the order of the target: from the cubes around the finger region, or, with
    /// `every`, from all of them (the same points: the tests' check of [`Cubes`]).
    fn between(&self, pose: &Pose, width: f32, every: bool) -> Vec<Vector> {
        let inv = pose.inverse();
        let (hx, hz, hw) = self.finger_region(width);
        let near: Vec<u32> = if every {
            (0..self.target.len() as u32).collect()
        } else {
            let slack = Vector::splat(0.001);
            self.target_cubes
                .within(pose, Vector::new(hx, hw, hz) + slack, self.target.len())
        };
        near.iter()
            .map(|i| inv.transform_point(self.target[*i as usize]))
            .filter(|l| within_fingers(*l, hx, hz, hw))
            .collect()
    }

    /// Predicts the execution test for a grasp already at `pose` (as if nothing held it up).
    pub fn judge_at(&self, pose: Pose, width: f32) -> Judged {
        self.judge_placed(
            &Placement {
                pose,
                held_up: false,
                shallower: Vec::new(),
            },
            width,
        )
    }

    /// Predicts the execution test for a placed grasp. A pad that the target itself keeps from
    /// going deeper and that meets it only within [`TIP_BAND`] of its tip is taken to slip: it
    /// rests on a surface that widens below it (the upper half of a sphere or a lying cylinder).
    pub fn judge_placed(&self, placement: &Placement, width: f32) -> Judged {
        self.weigh(self.unweighed(placement, width, false))
    }

    /// [`Observed::judge_placed`] up to the wrench test ([`Unweighed`]).
    pub fn judge_unweighed(&self, placement: &Placement, width: f32) -> Unweighed {
        self.unweighed(placement, width, false)
    }

    /// Finishes a judgement with the wrench test: whether the grip holds the target's
    /// estimated weight ([`Observed::grip_needed`]).
    pub fn weigh(&self, u: Unweighed) -> Judged {
        let Unweighed {
            mut judged,
            bands,
            margin,
        } = u;
        let Some(bands) = bands else {
            return judged;
        };
        let m = margin;
        // Failures rank by how near they come to holding, so that a search (the annealing
        // planner) climbs from outside the cone, through contacts that cannot balance the
        // weight, to those that need less grip than the gripper has.
        let (score, reason) = match self.grip_needed(&judged.pose, [&bands[0], &bands[1]]) {
            None => (
                0.1 * m - 0.4,
                "predicted to twist out (the contacts do not oppose)",
            ),
            Some(grip) if grip > self.gripper.force_n => (
                -0.25 * (grip / self.gripper.force_n - 1.0).min(1.0),
                "predicted to slip under its weight",
            ),
            Some(grip) => (
                m.min(1.0 - grip / self.gripper.force_n),
                "predicted to hold",
            ),
        };
        judged.score = score;
        judged.reason = reason;
        judged.pass = score > 0.0;
        judged
    }

    /// [`Observed::judge_unweighed`] visiting the target's points in the cubes around the region
    /// between the fingers, or, with `every`, all of them (the same answer: the same points in
    /// the same order; the tests' check of [`Cubes`]).
    fn unweighed(&self, placement: &Placement, width: f32, every: bool) -> Unweighed {
        let between = self.between(&placement.pose, width, every);
        self.unweighed_between(placement, width, between)
    }

    /// [`Observed::unweighed`] of the target's points `between` the fingers
    /// ([`Observed::between`]).
    fn unweighed_between(
        &self,
        placement: &Placement,
        width: f32,
        between: Vec<Vector>,
    ) -> Unweighed {
        let mut u = self.unweighed_unseen(placement, width, between);
        u.judged.hidden = self.hidden_of(&u.judged);
        u
    }

    /// The share of the fingers of a judged grasp in hidden space ([`Observed::hidden`], to where
    /// its contacts stop them).
    fn hidden_of(&self, j: &Judged) -> f32 {
        self.hidden(&j.pose, j.width, j.contacts.map(|c| c.map(|c| c.offset)))
    }

    /// [`Observed::unweighed_between`] short of the hidden-space test (the hidden share left at 0).
    fn unweighed_unseen(
        &self,
        placement: &Placement,
        width: f32,
        between: Vec<Vector>,
    ) -> Unweighed {
        let pose = placement.pose;
        let prior_c = self.hidden_slope(&pose);
        let (_, hz, _) = self.finger_region(width);
        let contact = |side: f32| -> Option<(Contact, Vec<Vector>)> {
            // The finger on `side` stops at the point nearest it; fewer than MIN_SUPPORT points
            // near that one are noise, not a surface.
            let nearest = between.iter().map(|l| side * l.y).fold(f32::MIN, f32::max);
            if nearest == f32::MIN || nearest < MIN_OFFSET {
                return None;
            }
            let band: Vec<&Vector> = between
                .iter()
                .filter(|l| side * l.y >= nearest - BAND)
                .collect();
            if band.len() < MIN_SUPPORT {
                return None;
            }
            let extreme = band
                .iter()
                .max_by(|a, b| (side * a.y).total_cmp(&(side * b.y)))
                .map_or(0.0, |l| l.x);
            let at_tip = band.iter().all(|l| l.z >= hz - TIP_BAND);
            Some((
                Contact {
                    offset: nearest,
                    angle: if placement.held_up && at_tip {
                        std::f32::consts::FRAC_PI_2
                    } else {
                        facing_angle(&band, extreme, prior_c)
                    },
                    support: band.len(),
                },
                band.into_iter().copied().collect(),
            ))
        };
        let found = [contact(-1.0), contact(1.0)];
        let contacts = [0, 1].map(|i| found[i].as_ref().map(|c| c.0));
        let cone = cone_angle();
        let mut bands = None;
        let (score, reason) = match contacts {
            [None, None] => (-1.0, "closes on nothing seen"),
            [None, _] | [_, None] => (-1.0, "one finger meets nothing seen"),
            [Some(a), Some(b)] => {
                let margin = |c: Contact| {
                    let m = (cone - CONE_MARGIN - c.angle) / cone;
                    let support = (c.support as f32 / FULL_SUPPORT as f32).min(1.0);
                    if m > 0.0 { m * support } else { m }
                };
                let m = margin(a).min(margin(b));
                if m <= 0.0 {
                    (0.5 * m - 0.5, "a surface is outside the friction cone")
                } else {
                    // Inside the cone: the wrench test decides ([`Observed::weigh`]); until
                    // then the score is the margin, the most it can be.
                    let [l, r] = found;
                    bands = Some([l, r].map(|c| c.map_or_else(Vec::new, |c| c.1)));
                    (m, "predicted to hold")
                }
            }
        };
        Unweighed {
            judged: Judged {
                pose,
                width,
                contacts,
                pass: score > 0.0,
                hidden: 0.0,
                score,
                reason,
            },
            margin: score,
            bands,
        }
    }
}

/// Whether a gripper-frame point lies in the finger region of half-extents `hx` (across the pad),
/// `hz` (along the approach) and `hw` (half the opening, open at its ends).
fn within_fingers(l: Vector, hx: f32, hz: f32, hw: f32) -> bool {
    l.x.abs() <= hx && l.z.abs() <= hz && l.y.abs() < hw
}

/// Spreads (metres) below which the band's extent across the pad (x) and along the approach (z)
/// says nothing about the surface's slant: the fit of [`plane_slant`] is pulled towards a surface
/// straight along that direction. Along the approach it is wider: a top face's edge seen through
/// depth noise is spread along the camera's rays, which would read as a slant.
const FIT_SPREAD_X: f64 = 0.0005;
const FIT_SPREAD_Z: f64 = 0.0015;

/// Angle between the closing axis (gripper y) and the surface a pad meets, from `band`
/// (gripper-frame points within [`BAND`] of the pad's stopping point, `extreme_x` the x of the
/// point it stops at). The band is split at the stopping point across the pad's width, and each
/// half fitted with a plane ([`plane_slant`]): a pad stopping on a corner meets two faces, and
/// it holds if either faces it (a flat face gives both halves its slant, a rounded surface two
/// small ones). A half of fewer than 3 points or under 2 mm wide is left out, unless both are.
pub fn facing_angle(band: &[&Vector], extreme_x: f32, prior_c: f32) -> f32 {
    let half = |left: bool| -> Vec<&Vector> {
        band.iter()
            .copied()
            .filter(|l| {
                if left {
                    l.x <= extreme_x
                } else {
                    l.x >= extreme_x
                }
            })
            .collect()
    };
    let usable = |h: &[&Vector]| {
        let (lo, hi) = h
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), l| (a.min(l.x), b.max(l.x)));
        h.len() >= 3 && hi - lo >= 0.002
    };
    let halves: Vec<f32> = [half(true), half(false)]
        .iter()
        .filter(|h| usable(h))
        .map(|h| plane_slant(h, prior_c))
        .collect();
    halves
        .into_iter()
        .reduce(f32::min)
        .unwrap_or_else(|| plane_slant(band, prior_c))
}

/// Angle between the closing axis (gripper y) and the normal of the plane `y = a + b x + c z`
/// fitted to `band` (gripper-frame points) by ridge least squares: a band that is one row of
/// points (a top face's edge) is taken as a wall straight along the approach below it.
pub fn plane_slant(band: &[&Vector], prior_c: f32) -> f32 {
    if band.is_empty() {
        return std::f32::consts::FRAC_PI_2;
    }
    let (b, c) = plane_fit(band, prior_c);
    (b * b + c * c).sqrt().atan()
}

/// The slopes `(b, c)` of the plane `y = a + b x + c z` fitted to `band` (gripper-frame points,
/// at least one) by the ridge least squares of [`plane_slant`], the ridge pulling the slopes
/// towards `(0, prior_c)`: a band too narrow to show its slant is taken as the surface `prior_c`
/// says ([`Observed::hidden_slope`]: a wall straight down from the edge seen).
pub fn plane_fit(band: &[&Vector], prior_c: f32) -> (f32, f32) {
    let n = band.len() as f64;
    let mean = band.iter().fold(Vector::ZERO, |s, l| s + **l) / n as f32;
    let (mut sxx, mut szz, mut sxz, mut sxy, mut szy) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    let c0 = prior_c as f64;
    for l in band {
        let d = **l - mean;
        // Fitted as the residual from the prior's plane, so that the ridge pulls towards it.
        let (x, y, z) = (d.x as f64, d.y as f64 - c0 * d.z as f64, d.z as f64);
        sxx += x * x;
        szz += z * z;
        sxz += x * z;
        sxy += x * y;
        szy += z * y;
    }
    let (a11, a22, a12) = (
        sxx + n * FIT_SPREAD_X * FIT_SPREAD_X,
        szz + n * FIT_SPREAD_Z * FIT_SPREAD_Z,
        sxz,
    );
    // The ridge keeps the system positive definite: det > 0.
    let det = a11 * a22 - a12 * a12;
    let b = (a22 * sxy - a12 * szy) / det;
    let c = (a11 * szy - a12 * sxy) / det;
    (b as f32, (c + c0) as f32)
}

/// Spread (square metres) of `x^2` below which a band says nothing about its curvature across the
/// pad: [`curved_fit_of`]'s ridge on it.
const FIT_SPREAD_XX: f64 = 1e-5;

/// The slopes `(b, c)` and curvature `d` of the surface `y = a + b x + c z + d x^2` fitted to
/// `band` as [`plane_fit`] fits its plane (the same ridges, and one pulling `d` to 0): a wall
/// curved across the pad (a mug's or a bowl's) meets a flat pad along a line, not all over it.
pub fn curved_fit_of(band: &[&Vector], prior_c: f32) -> (f32, f32, f32) {
    let n = band.len() as f64;
    let mean = band.iter().fold(Vector::ZERO, |s, l| s + **l) / n as f32;
    let xx_mean = band.iter().map(|l| (l.x as f64).powi(2)).sum::<f64>() / n;
    let c0 = prior_c as f64;
    // Normal equations of (b, c, d) on the centred variables, with the ridges on the diagonal.
    let mut a = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for l in band {
        let v = [
            (l.x - mean.x) as f64,
            (l.z - mean.z) as f64,
            (l.x as f64).powi(2) - xx_mean,
        ];
        let y = (l.y - mean.y) as f64 - c0 * (l.z - mean.z) as f64;
        for i in 0..3 {
            r[i] += v[i] * y;
            for j in 0..3 {
                a[i][j] += v[i] * v[j];
            }
        }
    }
    a[0][0] += n * FIT_SPREAD_X * FIT_SPREAD_X;
    a[1][1] += n * FIT_SPREAD_Z * FIT_SPREAD_Z;
    a[2][2] += n * FIT_SPREAD_XX * FIT_SPREAD_XX;
    let m = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
    let sol = m
        .cholesky()
        .map(|ch| ch.solve(&nalgebra::Vector3::new(r[0], r[1], r[2])))
        .unwrap_or_else(nalgebra::Vector3::zeros);
    (sol[0] as f32, (sol[1] + c0) as f32, sol[2] as f32)
}

/// Side of the cells `Columns` sorts points into (metres).
pub const COLUMN_CELL: f32 = 0.02;
/// The most cells [`Columns`] makes (a scene spread wider gets larger cells).
const MAX_CELLS: usize = 1 << 20;

/// The obstacle points sorted into square cells of where they stand on the table (their
/// coordinates across the table's normal; any two axes square to the world's z without a table),
/// so that a grasp's placement visits only the points whose column (the point and what is hidden
/// below it, down along the normal) can enter the box the gripper sweeps, not the whole scene.
#[derive(Debug, Clone)]
struct Columns {
    points: Vec<Vector>,
    /// Across the table (e1, e2) and up its normal (n), with the plane's offset.
    axes: [Vector; 3],
    /// The table plane's offset along n (none without a table: no column below a point).
    offset: Option<f32>,
    cell: f32,
    /// Lowest cell coordinates and the number of cells along e1 and e2.
    origin: [i64; 2],
    dims: [usize; 2],
    /// The points by cell, with their coordinates along e1 and e2 and their height above the
    /// table (0 without one): cell c holds `sorted[start[c]..start[c + 1]]`, and the cells of a
    /// row along e1 follow each other.
    start: Vec<u32>,
    sorted: Vec<(Vector, [f32; 3])>,
}

/// What a swept gripper can reach: coordinates along e1 and e2, and its lowest height above the
/// table (none without one).
#[derive(Debug, Clone, Copy)]
struct Reach {
    min: [f32; 2],
    max: [f32; 2],
    floor: Option<f32>,
}

impl Columns {
    fn new(points: Vec<Vector>, table: Option<&Plane>) -> Self {
        let (n, offset) = match table {
            Some(p) => (
                Vector::new(p.normal[0], p.normal[1], p.normal[2]),
                Some(p.d),
            ),
            None => (Vector::Z, None),
        };
        let e1 = n.any_orthonormal_vector();
        let axes = [e1, n.cross(e1), n];
        let coords: Vec<[f32; 2]> = points
            .iter()
            .map(|q| [axes[0].dot(*q), axes[1].dot(*q)])
            .collect();
        let finite = coords
            .iter()
            .filter(|c| c[0].is_finite() && c[1].is_finite());
        let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
        for c in finite {
            for i in 0..2 {
                lo[i] = lo[i].min(c[i]);
                hi[i] = hi[i].max(c[i]);
            }
        }
        let mut cell = COLUMN_CELL;
        let span = |i: usize| if hi[i] >= lo[i] { hi[i] - lo[i] } else { 0.0 };
        while ((span(0) / cell) as usize + 1).saturating_mul((span(1) / cell) as usize + 1)
            > MAX_CELLS
        {
            cell *= 2.0;
        }
        let origin = [0, 1].map(|i| {
            if hi[i] >= lo[i] {
                (lo[i] / cell).floor() as i64
            } else {
                0
            }
        });
        let dims = [0, 1].map(|i| {
            if hi[i] >= lo[i] {
                ((hi[i] / cell).floor() as i64 - origin[i] + 1) as usize
            } else {
                0
            }
        });
        let index = |c: &[f32; 2]| -> Option<usize> {
            let k = [0, 1].map(|i| (c[i] / cell).floor() as i64 - origin[i]);
            (c[0].is_finite()
                && c[1].is_finite()
                && (0..2).all(|i| k[i] >= 0 && (k[i] as usize) < dims[i]))
            .then(|| k[1] as usize * dims[0] + k[0] as usize)
        };
        let keys: Vec<Option<usize>> = coords.iter().map(index).collect();
        let (start, order) = bucket(&keys, dims[0] * dims[1]);
        let sorted = order
            .iter()
            .map(|i| {
                let (q, c) = (points[*i as usize], coords[*i as usize]);
                let h = offset.map_or(0.0, |d| axes[2].dot(q) - d);
                (q, [c[0], c[1], h])
            })
            .collect();
        Columns {
            points,
            axes,
            offset,
            cell,
            origin,
            dims,
            start,
            sorted,
        }
    }

    /// The box (across the table, and the lowest height) that the gripper's `boxes` sweep when
    /// its origin runs along the approach from `lowest - APPROACH_BACK` to `highest` past
    /// `point` (the sweep of a box is the hull of the box at its two ends), 1 mm to spare.
    fn reach(
        &self,
        point: Vector,
        rotation: Rotation,
        boxes: &[(Pose, parry3d::shape::Cuboid)],
        lowest: f32,
        highest: f32,
    ) -> Reach {
        let (mut min, mut max, mut floor) = ([f32::MAX; 2], [f32::MIN; 2], f32::MAX);
        for along in [lowest - APPROACH_BACK, highest] {
            for (local, cuboid) in boxes {
                for i in 0..8 {
                    let c = local.transform_point(corner(cuboid.half_extents, i));
                    let w = point + rotation * (c + Vector::Z * along);
                    for a in 0..2 {
                        let x = self.axes[a].dot(w);
                        min[a] = min[a].min(x);
                        max[a] = max[a].max(x);
                    }
                    floor = floor.min(self.axes[2].dot(w));
                }
            }
        }
        const SPARE: f32 = 0.001;
        Reach {
            min: min.map(|m| m - SPARE),
            max: max.map(|m| m + SPARE),
            floor: self.offset.map(|d| floor - d - SPARE),
        }
    }

    /// The points whose column can enter `reach`: standing inside it across the table, their top
    /// not below its floor (a column runs from its point down to the table, or is the point
    /// alone below the table or without one). The rest cannot touch the sweep.
    fn within(&self, reach: Reach) -> impl Iterator<Item = &Vector> + '_ {
        let range = |i: usize| {
            let lo = ((reach.min[i] / self.cell).floor() as i64 - self.origin[i]).max(0);
            let hi = ((reach.max[i] / self.cell).floor() as i64 - self.origin[i])
                .min(self.dims[i] as i64 - 1);
            (lo, hi)
        };
        let ((lo0, hi0), (lo1, hi1)) = (range(0), range(1));
        // One run of `sorted` per row along e1: its cells lo0..=hi0 follow each other.
        (lo1..=hi1)
            .filter(move |_| lo0 <= hi0)
            .flat_map(move |k1| {
                let row = k1 as usize * self.dims[0];
                let (a, b) = (
                    self.start[row + lo0 as usize],
                    self.start[row + hi0 as usize + 1],
                );
                self.sorted[a as usize..b as usize].iter()
            })
            .filter(move |(_, c)| {
                c[0] >= reach.min[0]
                    && c[0] <= reach.max[0]
                    && c[1] >= reach.min[1]
                    && c[1] <= reach.max[1]
                    && reach.floor.is_none_or(|floor| c[2] >= floor)
            })
            .map(|(q, _)| q)
    }
}

/// Point indices sorted by cell (a counting sort): `keys[i]` is point i's cell among `cells`
/// (none: left out); cell c holds `order[start[c]..start[c + 1]]`, ascending.
pub(super) fn bucket(keys: &[Option<usize>], cells: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; cells + 1];
    for k in keys.iter().flatten() {
        start[k + 1] += 1;
    }
    for c in 0..cells {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; start[cells] as usize];
    for (i, k) in keys.iter().enumerate() {
        if let Some(k) = k {
            order[next[*k] as usize] = i as u32;
            next[*k] += 1;
        }
    }
    (start, order)
}

/// Side of the cubes `Cubes` sorts the target's points into (metres).
pub const TARGET_CELL: f32 = 0.01;

/// Point indices sorted into cubes of [`TARGET_CELL`] (larger for a target spread wider than
/// [`MAX_CELLS`] of them), so that judging a grasp visits only the points near its fingers.
#[derive(Debug, Clone)]
struct Cubes {
    cell: f32,
    origin: [i64; 3],
    dims: [usize; 3],
    /// Cube c holds `order[start[c]..start[c + 1]]`, ascending.
    start: Vec<u32>,
    order: Vec<u32>,
}

impl Cubes {
    fn new(points: &[Vector]) -> Self {
        let finite = |p: &Vector| p.is_finite();
        let (lo, hi) = geom::bounds(points.iter().copied().filter(finite));
        let any = lo.x <= hi.x;
        let mut cell = TARGET_CELL;
        let count = |cell: f32| -> [usize; 3] {
            if !any {
                return [0; 3];
            }
            [0, 1, 2].map(|a| ((hi[a] / cell).floor() - (lo[a] / cell).floor()) as usize + 1)
        };
        while count(cell).iter().fold(1usize, |n, d| n.saturating_mul(*d)) > MAX_CELLS {
            cell *= 2.0;
        }
        let dims = count(cell);
        let origin = [0, 1, 2].map(|a| {
            if any {
                (lo[a] / cell).floor() as i64
            } else {
                0
            }
        });
        let key = |p: &Vector| -> Option<usize> {
            if !finite(p) {
                return None;
            }
            let k = [0, 1, 2].map(|a| (p[a] / cell).floor() as i64 - origin[a]);
            (0..3)
                .all(|a| k[a] >= 0 && (k[a] as usize) < dims[a])
                .then(|| (k[2] as usize * dims[1] + k[1] as usize) * dims[0] + k[0] as usize)
        };
        let keys: Vec<Option<usize>> = points.iter().map(key).collect();
        let (start, order) = bucket(&keys, dims[0] * dims[1] * dims[2]);
        Cubes {
            cell,
            origin,
            dims,
            start,
            order,
        }
    }

    /// The indices of the points in the cubes that may meet the box of half-extents `half`
    /// turned and placed by `pose`, ascending (marked in a bitmap over all `n` points and read
    /// back in order: no sort): the cubes of the box's axis-aligned bounds whose centre lies no
    /// farther from it along any of its axes than the half-extent and the cube's half-diagonal
    /// (one farther holds no point inside it).
    fn within(&self, pose: &Pose, half: Vector, n: usize) -> Vec<u32> {
        let (lo, hi) = geom::bounds((0..8).map(|i| pose.transform_point(corner(half, i))));
        let axes = [Vector::X, Vector::Y, Vector::Z].map(|a| pose.rotation * a);
        // sqrt(3) / 2, rounded up.
        let spare = self.cell * 0.867;
        let reach = [half.x, half.y, half.z].map(|h| h + spare);
        let outside = |k: [i64; 3]| {
            let c = Vector::new(
                (k[0] + self.origin[0]) as f32 + 0.5,
                (k[1] + self.origin[1]) as f32 + 0.5,
                (k[2] + self.origin[2]) as f32 + 0.5,
            ) * self.cell
                - pose.translation;
            (0..3).any(|a| axes[a].dot(c).abs() > reach[a])
        };
        let range = |a: usize| {
            let from = ((lo[a] / self.cell).floor() as i64 - self.origin[a]).max(0);
            let to =
                ((hi[a] / self.cell).floor() as i64 - self.origin[a]).min(self.dims[a] as i64 - 1);
            from..=to
        };
        let mut marked = vec![0u64; n.div_ceil(64)];
        let mut count = 0;
        for k2 in range(2) {
            for k1 in range(1) {
                for k0 in range(0) {
                    if outside([k0, k1, k2]) {
                        continue;
                    }
                    let c = (k2 as usize * self.dims[1] + k1 as usize) * self.dims[0] + k0 as usize;
                    for i in &self.order[self.start[c] as usize..self.start[c + 1] as usize] {
                        marked[*i as usize / 64] |= 1 << (*i % 64);
                        count += 1;
                    }
                }
            }
        }
        let mut out = Vec::with_capacity(count);
        out.extend(drain_marked(&mut marked).map(|i| i as u32));
        out
    }
}

/// The indices marked in `marked` (bit `i % 64` of word `i / 64`), ascending, each word cleared
/// as it is read.
pub(super) fn drain_marked(marked: &mut [u64]) -> impl Iterator<Item = usize> + '_ {
    marked.iter_mut().enumerate().flat_map(|(w, bits)| {
        let mut b = std::mem::take(bits);
        std::iter::from_fn(move || {
            (b != 0).then(|| {
                let i = w * 64 + b.trailing_zeros() as usize;
                b &= b - 1;
                i
            })
        })
    })
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub(crate) fn down(yaw: f32) -> Rotation {
        Rotation::from_rotation_z(yaw) * Rotation::from_rotation_x(std::f32::consts::PI)
    }

    /// The visible surface of a box (top face and the face towards -x), sampled every 2 mm.
    /// The points a camera above sees of a box of half-extents `half` standing at x = 0.5.
    pub(crate) fn seen_box(half: Vector, yaw: f32) -> Vec<Vector> {
        let r = Rotation::from_rotation_z(yaw);
        let mut pts = Vec::new();
        let step = 0.002;
        let (nx, ny, nz) = (
            (2.0 * half.x / step) as i32,
            (2.0 * half.y / step) as i32,
            (2.0 * half.z / step) as i32,
        );
        for i in 0..=nx {
            for j in 0..=ny {
                let p = Vector::new(
                    -half.x + i as f32 * step,
                    -half.y + j as f32 * step,
                    2.0 * half.z,
                );
                pts.push(r * p);
            }
        }
        for j in 0..=ny {
            for k in 0..=nz {
                let p = Vector::new(-half.x, -half.y + j as f32 * step, k as f32 * step);
                pts.push(r * p);
            }
        }
        pts.into_iter()
            .map(|p| p + Vector::new(0.5, 0.0, 0.0))
            .collect()
    }

    /// Half-extents of the boxes of [`noisy_box`]'s tests: one tall, one flat.
    const NOISY_BOXES: [Vector; 2] = [
        Vector::new(0.03, 0.02, 0.04),
        Vector::new(0.02, 0.04, 0.015),
    ];

    /// [`seen_box`] at a random yaw, each point moved up or down by up to 2 mm.
    fn noisy_box(half: Vector, rng: &mut impl rand::Rng) -> Vec<Vector> {
        seen_box(half, rng.random_range(0.0..3.0))
            .into_iter()
            .map(|p| p + Vector::new(0.0, 0.0, rng.random_range(-0.002..0.002)))
            .collect()
    }

    pub(crate) fn table() -> Option<Plane> {
        Some(Plane {
            normal: [0.0, 0.0, 1.0],
            d: 0.0,
        })
    }

    #[test]
    fn an_edge_seen_alone_is_a_wall_straight_down_for_a_pitched_grasp() {
        let o = Observed::new(Gripper::default(), vec![], vec![], table());
        let at = Vector::new(0.5, 0.0, 0.1);
        let level = down(0.3);
        assert_eq!(o.hidden_slope(&Pose::from_parts(at, level)), 0.0);
        let p = 0.4f32;
        let r = (level * Rotation::from_rotation_x(p)).normalize();
        let c = o.hidden_slope(&Pose::from_parts(at, r));
        // The plane y = c z of the gripper frame holds the world's vertical.
        let up = r.inverse() * Vector::Z;
        assert!((up.y - c * up.z).abs() < 1e-5, "{up:?} {c}");
        assert!((c.abs() - p.tan()).abs() < 1e-4, "{c}");
        // One row of points across the pad (a top face's edge): level it faces the pad; pitched,
        // the wall below it leans against the pad by the pitch.
        let edge: Vec<Vector> = (0..10)
            .map(|i| Vector::new(i as f32 * 0.002 - 0.01, 0.0, 0.0))
            .collect();
        let refs: Vec<&Vector> = edge.iter().collect();
        assert!(plane_slant(&refs, 0.0) < 0.01);
        assert!((plane_slant(&refs, c) - p).abs() < 0.02);
        // A band that shows its slant keeps it whatever the prior.
        let wall: Vec<Vector> = (0..50)
            .map(|i| Vector::new((i % 10) as f32 * 0.002 - 0.01, 0.0, (i / 10) as f32 * 0.004))
            .collect();
        let refs: Vec<&Vector> = wall.iter().collect();
        assert!(plane_slant(&refs, c) < 0.05, "{}", plane_slant(&refs, c));
    }

    #[test]
    fn a_band_curved_across_the_pad_is_fitted_with_its_curvature() {
        // A cylinder wall of radius 4 cm (axis along the approach) bulging towards +y, and a flat
        // one, sampled every 1 mm across the pad and 4 mm along it.
        let radius = 0.04f32;
        let band = |curved: bool| -> Vec<Vector> {
            (0..19)
                .flat_map(|i| {
                    let x = i as f32 * 0.001 - 0.009;
                    let y = if curved {
                        (radius * radius - x * x).sqrt() - radius
                    } else {
                        0.0
                    };
                    (0..5).map(move |k| Vector::new(x, y, k as f32 * 0.004))
                })
                .collect()
        };
        let bulge = band(true);
        let (b, c, d) = curved_fit_of(&bulge.iter().collect::<Vec<_>>(), 0.0);
        // The ridge pulls the curvature a little towards flat.
        assert!((d + 0.5 / radius).abs() < 0.3 * 0.5 / radius, "{d}");
        assert!(b.abs() < 0.01 && c.abs() < 0.01, "{b} {c}");
        let flat = band(false);
        let (_, _, d) = curved_fit_of(&flat.iter().collect::<Vec<_>>(), 0.0);
        assert!(d.abs() < 0.1, "{d}");
    }

    #[test]
    fn a_square_top_down_grasp_across_a_box_is_predicted_to_hold() {
        let pts = seen_box(Vector::new(0.025, 0.045, 0.04), 0.0);
        let o = Observed::new(Gripper::default(), pts.clone(), pts, table());
        let top = Vector::new(0.5, 0.0, 0.08);
        // Closing along world x (across the 5 cm side): the gripper's y is world -x at yaw pi/2.
        let j = o
            .best(top, down(std::f32::consts::FRAC_PI_2), 0.075)
            .expect("placed");
        assert!(j.pass, "{j:?}");
        assert!(j.score > 0.5, "{j:?}");
        // Fingertips above the table, pads reaching down the sides.
        assert!(
            j.pose.translation.z < 0.08 && j.pose.translation.z > 0.025,
            "{:?}",
            j.pose
        );
        // Across the 9 cm side the fingers do not fit around the box at any depth above it.
        let wide = o.judge(top, down(0.0), 0.08);
        assert!(wide.is_none_or(|j| j.pose.translation.z > 0.08), "{wide:?}");
    }

    #[test]
    fn the_judge_weighs_the_target_and_a_weak_grip_lets_it_slip() {
        let pts = seen_box(Vector::new(0.025, 0.045, 0.04), 0.0);
        let o = Observed::new(Gripper::default(), pts.clone(), pts, table());
        // Its box on the table: 5 x 9 cm (the seen extent) by 8 cm high, centre half way up.
        let volume = 0.05 * 0.09 * 0.08;
        assert!((o.weight_n() - volume * BULK_DENSITY_ANY * GRAVITY).abs() < 0.03 * o.weight_n());
        assert!(
            (o.centre - Vector::new(0.5, 0.0, 0.04)).length() < 0.002,
            "{:?}",
            o.centre
        );
        let top = Vector::new(0.5, 0.0, 0.08);
        let grasp = |o: &Observed| {
            o.best(top, down(std::f32::consts::FRAC_PI_2), 0.075)
                .unwrap()
        };
        let strong = grasp(&o);
        assert!(strong.pass, "{strong:?}");
        let bands = bands_of(&o, &strong);
        let needed = o
            .grip_needed(&strong.pose, [&bands[0], &bands[1]])
            .expect("the two faces oppose");
        // Two pads' friction at the judge's mu carry 1.5 times the weight.
        let least = LIFT_FACTOR * o.weight_n() / (2.0 * JUDGE_FRICTION);
        assert!(
            needed >= 0.999 * least && needed < 3.0 * least,
            "{needed} against {least}"
        );
        let weak = o.clone().with_grip(needed * 0.5);
        let j = grasp(&weak);
        assert!(
            !j.pass && j.reason == "predicted to slip under its weight",
            "{j:?}"
        );
        // Weighed as cutlery (steel), the same box needs ten times the grip.
        let steel = o.clone().weighed_as("cutlery");
        assert!(steel.weight_n() > 9.0 * o.weight_n());
    }

    /// The target's points between the pads of a judged grasp, per pad, as the judge takes them
    /// (gripper frame, within BAND of each pad's stop).
    fn bands_of(o: &Observed, j: &Judged) -> [Vec<Vector>; 2] {
        let inv = j.pose.inverse();
        let g = &o.gripper;
        let local: Vec<Vector> = o
            .target()
            .iter()
            .map(|p| inv.transform_point(*p))
            .filter(|l| {
                l.x.abs() <= g.finger_width / 2.0
                    && l.z.abs() <= g.finger_depth / 2.0 - PAD_EDGE
                    && l.y.abs() < j.width / 2.0
            })
            .collect();
        [-1.0f32, 1.0].map(|side| {
            let nearest = local.iter().map(|l| side * l.y).fold(f32::MIN, f32::max);
            local
                .iter()
                .copied()
                .filter(|l| side * l.y >= nearest - BAND)
                .collect()
        })
    }

    #[test]
    fn a_grasp_turned_away_from_the_faces_is_predicted_to_slip() {
        let pts = seen_box(Vector::new(0.02, 0.04, 0.04), 0.0);
        let o = Observed::new(Gripper::default(), pts.clone(), pts, table());
        let top = Vector::new(0.5, 0.0, 0.08);
        let j = o
            .judge(top, down(std::f32::consts::FRAC_PI_2 + 0.6), 0.08)
            .expect("placed");
        assert!(!j.pass, "{j:?}");
    }

    #[test]
    fn off_centre_grasps_close_on_nothing_on_one_side() {
        let pts = seen_box(Vector::new(0.025, 0.04, 0.04), 0.0);
        let o = Observed::new(Gripper::default(), pts.clone(), pts, table());
        // A grasp centred 4 cm beside the box: only one finger's side has points.
        let pose = Pose::from_parts(
            Vector::new(0.5 - 0.055, 0.0, 0.06),
            down(std::f32::consts::FRAC_PI_2),
        );
        let j = o.judge_at(pose, 0.08);
        assert!(!j.pass);
        assert!(j.contacts.iter().any(|c| c.is_none()), "{j:?}");
    }

    #[test]
    fn placement_among_the_nearby_columns_is_placement_among_every_point() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // A tilted table, a level one and none; a scene wider than the gripper's reach, with
        // points below the table too, and grasps from every direction.
        let tilted = Vector::new(0.2, -0.1, 1.0).normalize();
        let tables = [
            Some(Plane {
                normal: [tilted.x, tilted.y, tilted.z],
                d: 0.03,
            }),
            table(),
            None,
        ];
        let (mut blocked, mut judged_contacts) = (0, 0);
        for table in tables {
            let points: Vec<Vector> = (0..3000)
                .map(|_| {
                    Vector::new(
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.5..0.5),
                        rng.random_range(-0.02..0.3),
                    )
                })
                .collect();
            // The target a box's seen faces; the obstacles it and the scattered points.
            let target = seen_box(Vector::new(0.03, 0.04, 0.05), rng.random_range(0.0..3.0));
            let obstacles: Vec<Vector> = target.iter().chain(&points).copied().collect();
            let o = Observed::new(Gripper::default(), target.clone(), obstacles, table);
            for k in 0..300 {
                let point = if k % 2 == 0 {
                    target[rng.random_range(0..target.len())]
                } else {
                    points[rng.random_range(0..points.len())]
                };
                let axis = Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize_or(Vector::X);
                let rotation = Rotation::from_axis_angle(axis, rng.random_range(0.0..6.3));
                let width = rng.random_range(0.0..0.08);
                let grid = o.placement_among(point, rotation, width, false);
                let every = o.placement_among(point, rotation, width, true);
                blocked += every.as_ref().is_none_or(|p| p.held_up) as usize;
                assert_eq!(grid, every, "{point:?} {rotation:?} {width}");
                // And judged on the target's points near the fingers as on all of them, at
                // the placement and at the grasp point itself.
                let poses = every
                    .iter()
                    .map(|p| p.pose)
                    .chain([Pose::from_parts(point, rotation)]);
                for pose in poses {
                    let p = Placement {
                        pose,
                        held_up: false,
                        shallower: Vec::new(),
                    };
                    let (near, all) = (
                        o.weigh(o.unweighed(&p, width, false)),
                        o.weigh(o.unweighed(&p, width, true)),
                    );
                    judged_contacts += all.contacts.iter().flatten().count();
                    assert_eq!(near, all, "{pose:?} {width}");
                }
            }
        }
        // The scenes do hold the gripper up or keep it out, and fingers do meet points (the
        // checks are not vacuous).
        assert!(blocked > 100, "{blocked}");
        assert!(judged_contacts > 100, "{judged_contacts}");
    }

    /// A grasp at a random point of `target`, from above tilted by up to 0.6 rad, opened 3-8 cm.
    fn random_grasp(rng: &mut impl rand::Rng, target: &[Vector]) -> (Vector, Rotation, f32) {
        let point = target[rng.random_range(0..target.len())];
        let tilt = Rotation::from_axis_angle(
            Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                0.0,
            )
            .normalize_or(Vector::X),
            rng.random_range(0.0..0.6),
        );
        let rotation = tilt * down(rng.random_range(0.0..3.2));
        (point, rotation, rng.random_range(0.03..0.08))
    }

    #[test]
    fn best_weighs_only_what_could_win_and_gives_the_full_answer() {
        use rand::{Rng, SeedableRng};
        // Boxes light and heavy (a dense one makes the wrench test fail grasps the cone
        // passes), grasped from above and tilted: the lazy search picks the depth the full one
        // does, the same judgement.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut several, mut weighed_down) = (0, 0);
        for (half, class) in [
            (Vector::new(0.03, 0.02, 0.04), "box"),
            (Vector::new(0.05, 0.03, 0.02), "bowl"),
            (Vector::new(0.02, 0.02, 0.06), "cutlery"),
        ] {
            let target = seen_box(half, rng.random_range(0.0..3.0));
            let o = Observed::new(Gripper::default(), target.clone(), target.clone(), table())
                .weighed_as(class);
            for _ in 0..150 {
                let (point, rotation, width) = random_grasp(&mut rng, &target);
                let all = o.judge_depths(point, rotation, width, DEPTH_SEARCH);
                let full = all
                    .iter()
                    .copied()
                    .reduce(|b, d| if fitness(&d) > fitness(&b) { d } else { b });
                assert_eq!(
                    o.best(point, rotation, width),
                    full,
                    "{point:?} {rotation:?}"
                );
                several += (all.len() > 1) as usize;
                let unweighed = o.unweighed_depths(point, rotation, width, DEPTH_SEARCH);
                weighed_down += unweighed
                    .iter()
                    .zip(&all)
                    .filter(|(u, j)| u.judged.pass && !j.pass)
                    .count();
            }
        }
        // Not vacuous: depths to choose from, and grasps the wrench test turns down.
        assert!(several > 50, "{several}");
        assert!(weighed_down > 10, "{weighed_down}");
    }

    #[test]
    fn depths_left_short_of_the_hidden_space_test_are_those_that_cannot_be_fit() {
        use rand::SeedableRng;
        // Noisy boxes seen from 0.6 m straight above, as if a surface at their top hid all
        // below it: where some depth of a grasp could be fit, its depths are those judged in
        // full; where none could, the same but for the hidden shares, and no fitness is positive.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (mut fit, mut unfit, mut hidden) = (0, 0, 0);
        for half in NOISY_BOXES {
            let target = noisy_box(half, &mut rng);
            let view = DepthView {
                depth: vec![0.6 - 2.0 * half.z; 640 * 480],
                width: 640,
                height: 480,
                origin: (0, 0),
                fx: 570.0,
                fy: 570.0,
                cx: 320.0,
                cy: 240.0,
                camera: Pose::from_parts(
                    Vector::new(0.5, 0.0, 0.6),
                    Rotation::from_rotation_x(std::f32::consts::PI),
                ),
            };
            let o = Observed::new(Gripper::default(), target.clone(), target.clone(), table())
                .with_view(view);
            for _ in 0..200 {
                let (point, rotation, width) = random_grasp(&mut rng, &target);
                let full = o.unweighed_depths(point, rotation, width, DEPTH_SEARCH);
                let (short, could) =
                    o.unweighed_depths_if_fit(point, rotation, width, DEPTH_SEARCH);
                assert_eq!(full.len(), short.len());
                hidden += full.iter().any(|u| u.judged.hidden > 0.0) as usize;
                for (a, b) in full.iter().zip(&short) {
                    let seen = if could {
                        b.judged
                    } else {
                        assert!(fitness(&a.judged) <= 0.0 && b.judged.hidden == 0.0);
                        Judged {
                            hidden: a.judged.hidden,
                            ..b.judged
                        }
                    };
                    assert_eq!(a.judged, seen);
                    assert_eq!(a.bands, b.bands);
                }
                if !full.is_empty() {
                    if could {
                        fit += 1;
                    } else {
                        unfit += 1;
                    }
                }
            }
        }
        assert!(
            fit > 20 && unfit > 20 && hidden > 20,
            "{fit} {unfit} {hidden}"
        );
    }

    #[test]
    fn depths_judged_from_one_turn_are_each_depth_judged_on_every_point() {
        use rand::SeedableRng;
        // Noisy boxes grasped from above and tilted: the depths of a grasp, judged from the
        // target's points turned once (`unweighed_depths`), are exactly each depth judged on its
        // own from every point; and weighing them on all cores picks the same grasp.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut depths = 0;
        for half in NOISY_BOXES {
            let target = noisy_box(half, &mut rng);
            let o = Observed::new(Gripper::default(), target.clone(), target.clone(), table());
            for _ in 0..120 {
                let (point, rotation, width) = random_grasp(&mut rng, &target);
                let shared = o.unweighed_depths(point, rotation, width, DEPTH_SEARCH);
                let Some(p) = o.placement(point, rotation, width) else {
                    assert!(shared.is_empty());
                    continue;
                };
                let mut each = vec![o.unweighed(&p, width, true)];
                for pose in &p.shallower {
                    if (pose.translation - p.pose.translation).length() > DEPTH_SEARCH + 1e-6 {
                        break;
                    }
                    let held = Placement {
                        pose: *pose,
                        held_up: true,
                        shallower: Vec::new(),
                    };
                    each.push(o.unweighed(&held, width, true));
                }
                assert_eq!(shared.len(), each.len());
                for (a, b) in shared.iter().zip(&each) {
                    assert_eq!(a.judged, b.judged);
                    assert_eq!(a.bands, b.bands);
                }
                depths += each.len();
                assert_eq!(
                    o.best_on(point, rotation, width, 3),
                    o.best(point, rotation, width)
                );
            }
        }
        assert!(depths > 300, "{depths}");
    }

    #[test]
    fn placement_keeps_off_the_table_and_out_of_the_points() {
        let o = Observed::new(Gripper::default(), vec![], vec![], table());
        // A point 5 mm above the table, approached straight down: the fingertips stop 2 mm up.
        let p = o
            .place(Vector::new(0.5, 0.0, 0.005), down(0.0), 0.08)
            .expect("placed");
        let tip = p.translation.z - Gripper::default().finger_depth / 2.0;
        assert!(
            (TABLE_CLEARANCE..TABLE_CLEARANCE + DEPTH_STEP + 1e-4).contains(&tip),
            "{tip}"
        );
        // A point sitting in the swept path of a finger blocks the deeper depths.
        let o = Observed::new(
            Gripper::default(),
            vec![],
            vec![Vector::new(0.5, 0.045, 0.05)],
            table(),
        );
        let p = o
            .place(Vector::new(0.5, 0.0, 0.1), down(0.0), 0.08)
            .unwrap();
        let tip = p.translation.z - Gripper::default().finger_depth / 2.0;
        assert!(tip > 0.05, "fingertip {tip} above the point");
        // Tilted about the gripper's x, a finger at its deepest sits 3 cm below a point that is
        // outside its swept path; the column below the point (hidden, taken as solid) stops it.
        let tilted = down(0.0) * Rotation::from_rotation_x(0.5);
        let p = Vector::new(0.5, 0.0, 0.12);
        let free = Observed::new(Gripper::default(), vec![], vec![], table());
        let deepest = free.place(p, tilted, 0.08).unwrap();
        assert!(((deepest.translation - p).length() - 0.025).abs() < 1e-5);
        let finger = deepest.translation + tilted * Vector::new(0.0, 0.046, 0.0);
        let q = finger + Vector::new(0.0, 0.0, 0.03);
        let o = Observed::new(Gripper::default(), vec![], vec![q], table());
        let placed = o.place(p, tilted, 0.08).unwrap();
        assert!((placed.translation - p).length() < 0.02, "{placed:?}");
    }

    #[test]
    fn facing_angle_reads_the_slant_of_the_band() {
        let flat: Vec<Vector> = (0..20)
            .map(|i| Vector::new(i as f32 * 0.001 - 0.01, 0.0, (i % 5) as f32 * 0.004))
            .collect();
        let refs: Vec<&Vector> = flat.iter().collect();
        assert!(facing_angle(&refs, 0.0, 0.0) < 0.01);
        let slanted: Vec<Vector> = flat
            .iter()
            .map(|p| Vector::new(p.x, p.x * 0.577, p.z))
            .collect();
        let refs: Vec<&Vector> = slanted.iter().collect();
        let a = facing_angle(&refs, -0.01, 0.0);
        assert!((a - std::f32::consts::FRAC_PI_6).abs() < 0.05, "{a}");
        // A corner: two faces at +-50 degrees meeting at x = 0. Neither faces the pad, though
        // one plane through the whole band would.
        let corner: Vec<Vector> = flat
            .iter()
            .map(|p| Vector::new(p.x, -p.x.abs() * 1.19, p.z))
            .collect();
        let refs: Vec<&Vector> = corner.iter().collect();
        assert!(plane_slant(&refs, 0.0) < 0.3);
        let a = facing_angle(&refs, 0.0, 0.0);
        assert!((a - 0.87).abs() < 0.05, "{a}");
    }
}
