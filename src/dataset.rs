//! The grasp dataset the model is trained on (paper sections 4 and 5.1): isolated views of the
//! catalog's objects, each with its normalised 1024-point cloud in canonical order, its class,
//! and grasp labels from the execution test: candidate grasps on the view's observed cloud
//! ([`crate::grasp::candidates`]), each placed on the observed scene as the replay would place it
//! ([`crate::grasp::observed`]) and executed against the true scene
//! ([`crate::sim::execution::execute`]),
//! plus perturbed copies of some passing ones (hard negatives where they fail). A point's quality
//! target is the local share of executed grasps that held; its rotation and width targets are the
//! set of passing grasps near it. Written as one safetensors file whose layout `docs/dataset.md`
//! documents.
//!
//! Every sample has its own random stream (seed and sample index), so the file is the same for a
//! seed however many threads, or shards ([`Shard`]), write it.

use std::{
    collections::HashMap,
    path::{Path, PathBuf},
    sync::Arc,
};

use parry3d::math::{Rotation, Vector};
use rand::{Rng, SeedableRng, seq::SliceRandom};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use safetensors::tensor::{Dtype, TensorView};

use crate::{
    classes::{CLASSES, class_index},
    geom,
    grasp::{
        candidates::{self, Candidate},
        gripper::{Grasp, Gripper},
        observed::Observed,
        planner::Observation,
    },
    log::Outcome,
    perception::{
        DepthView, PerceptionError, Segmentation,
        prepare::{self, POINTS},
    },
    sim::{
        SimError,
        camera::{self, Camera},
        execution,
        objects::ObjectModel,
        scene,
        sensor::CameraChoice,
        trial,
    },
};

/// What went wrong making, writing or reading a dataset.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error("object {0}: no view with enough points in {VIEW_TRIES} tries")]
    NoView(String),
    #[error("class {class} needs objects in both splits (has {train} train, {test} test)")]
    Split {
        class: &'static str,
        train: usize,
        test: usize,
    },
    #[error("object {id} has unknown class {class}")]
    UnknownClass { id: String, class: String },
    #[error("--shard {0}: expected K/N with 0 <= K < N, e.g. 0/4")]
    Shard(String),
    #[error(
        "dataset format {0}, but this graspcaps reads and writes {FORMAT}; regenerate it with `graspcaps dataset`"
    )]
    OtherFormat(String),
    #[error("no format in the metadata: not a graspcaps dataset")]
    NoFormat,
    #[error("safetensors: {0}")]
    Safetensors(String),
    #[error("no shard files to merge")]
    NoShards,
    #[error("shard {index}/{count} is missing")]
    MissingShard { index: usize, count: usize },
    /// A file that cannot be read, written or merged: the file, and what.
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
}

impl DatasetError {
    fn file(path: &Path, problem: impl ToString) -> Self {
        DatasetError::File {
            path: path.to_path_buf(),
            problem: problem.to_string(),
        }
    }
}

/// The file format this module writes and reads: 4 since the execution test lets the object turn
/// in the squeeze (`sim::execution`'s settling); format 3's labels are the weighed test's without
/// it (mass, grip and wrench, `docs/simulation.md`), format 2's the geometric test's.
pub const FORMAT: &str = "graspcaps-dataset-4";
/// Passing grasps kept per view (the most robust first).
pub const GRASPS_PER_VIEW: usize = 64;
/// An executed grasp labels the points within this distance of its surface point (metres).
pub const ASSOC_RADIUS: f32 = 0.01;
/// Weight of an executed grasp in a point's quality target: Gaussian in the distance from its
/// surface point (sigma, metres).
pub const TARGET_SIGMA: f32 = 0.005;

/// Share of the views taken inside piles by default (`--pile-share`).
pub const PILE_SHARE: f64 = 0.5;

/// What to generate.
#[derive(Debug, Clone)]
pub struct Spec {
    pub samples_per_class: usize,
    pub seed: u64,
    /// Share of each class's objects (and samples) in the training split.
    pub train_share: f64,
    /// Candidates per view.
    pub candidates: candidates::Spec,
    /// Passing candidates per view (drawn at random) of which a perturbed copy is executed.
    pub perturbations: usize,
    /// Share of the views whose object lies in a pile of [`trial::PILE_SIZE`] ([`is_pile`]).
    pub pile_share: f64,
    /// How a pile view's frame is cut into segments ([`Segmentation::Auto`]: as replay cuts a
    /// pile attempt).
    pub pile_segmentation: Segmentation,
    /// Share of the pile views cut as a grasp may meet the object rather than as most of it is
    /// seen: one of the segments that are mostly the object's (a small piece of a mug cut off
    /// where its surface folds inwards), drawn uniformly, instead of the segment holding most of
    /// it. Replay classifies the segment the executed grasp took, which is such a piece when
    /// segmentation split the object. 0 keeps the largest, as files written before 2026-12-15 did.
    pub pile_pieces: f64,
    /// Whether grasps are executed for each view's labels. Without (`--no-labels`) the file holds
    /// the views and their classes only: a classification set, made in a fraction of the time.
    pub labels: bool,
    /// The camera each view is rendered with (`--camera`): drawn per view from the rig
    /// distribution, or the fixed `xtion-rig` every file before 2026-12-17 had.
    pub camera: CameraChoice,
}

impl Spec {
    /// The segmentation pile views are cut with, `Auto` resolved as for a pile attempt.
    pub fn pile_cut(&self) -> Segmentation {
        self.pile_segmentation.for_scenario(Some("pile"))
    }
}

impl Default for Spec {
    /// The paper's size: 4,576 samples, 572 per class.
    fn default() -> Self {
        Spec {
            samples_per_class: 572,
            seed: 1,
            train_share: 0.7,
            candidates: candidates::Spec {
                seeds: 16,
                yaws: 8,
                ..candidates::Spec::default()
            },
            perturbations: 48,
            pile_share: PILE_SHARE,
            pile_segmentation: Segmentation::Auto,
            pile_pieces: 0.0,
            labels: true,
            camera: CameraChoice::Any,
        }
    }
}

/// A grasp executed for a view's labels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Labelled {
    /// Index into the sample's 1024 points of the surface point the approach passes through.
    pub point: usize,
    /// Gripper frame as `[x, y, z, w]`, `w >= 0`.
    pub quaternion: [f32; 4],
    pub width: f32,
    pub pass: bool,
    /// A perturbed copy of a passing grasp.
    pub perturbed: bool,
}

/// One sample.
#[derive(Debug, Clone)]
pub struct Sample {
    pub points: Vec<[f32; 3]>,
    pub label: usize,
    pub object: usize,
    pub test: bool,
    /// A view inside a pile ([`is_pile`]).
    pub pile: bool,
    /// Per point: the most robust passing grasp at the point (identity and 0 where none).
    pub quaternion: Vec<[f32; 4]>,
    pub quality: Vec<f32>,
    pub width: Vec<f32>,
    pub centre: [f32; 3],
    pub scale: f32,
    /// Every grasp executed for the labels.
    pub executed: Vec<Labelled>,
    /// The passing grasps kept for the file (at most [`GRASPS_PER_VIEW`], those at the points of
    /// highest quality first).
    pub kept: Vec<Labelled>,
}

impl Sample {
    pub fn passing(&self) -> usize {
        self.executed.iter().filter(|l| l.pass).count()
    }
}

/// The deterministic 70/30 split of a catalog's objects, per class: `true` = test.
pub fn object_split(objects: &[Arc<ObjectModel>], train_share: f64, seed: u64) -> Vec<bool> {
    let mut test = vec![false; objects.len()];
    // The families' objects are split apart from the rest (the built-in and a catalogue's), so
    // adding them moves no built-in object between the splits: a model trained on the built-in
    // split and fine-tuned with the families has still never seen a held-out built-in object.
    let family = |i: usize| objects[i].source.starts_with("family ");
    for (class, families) in CLASSES.iter().flat_map(|c| [(*c, false), (*c, true)]) {
        let mut idx: Vec<usize> = (0..objects.len())
            .filter(|i| objects[*i].class == class && family(*i) == families)
            .collect();
        idx.sort_by(|a, b| objects[*a].id.cmp(&objects[*b].id));
        idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5111));
        let n_train = ((idx.len() as f64) * train_share).round() as usize;
        for i in &idx[n_train.min(idx.len())..] {
            test[*i] = true;
        }
    }
    test
}

/// A rotation as the dataset stores it: `[x, y, z, w]` with `w >= 0`.
pub(crate) fn xyzw(r: Rotation) -> [f32; 4] {
    let q = geom::xyzw(r);
    if q[3] < 0.0 { q.map(|v| -v) } else { q }
}

/// Per-point targets from a view's executed grasps: a point's quality is the share of the
/// executed grasps whose surface point lies within [`ASSOC_RADIUS`] that held, each weighted by a
/// Gaussian in that distance ([`TARGET_SIGMA`]; 0 with none there); its quaternion and width are
/// those of the nearest passing one.
pub fn point_targets(
    points_m: &[Vector],
    executed: &[Labelled],
) -> (Vec<[f32; 4]>, Vec<f32>, Vec<f32>) {
    let mut quats = vec![[0.0, 0.0, 0.0, 1.0]; points_m.len()];
    let mut quality = vec![0.0f32; points_m.len()];
    let mut width = vec![0.0f32; points_m.len()];
    for (i, p) in points_m.iter().enumerate() {
        let (mut held, mut all, mut nearest) = (0.0f32, 0.0f32, f32::MAX);
        for l in executed {
            let d = (points_m[l.point] - *p).length();
            if d > ASSOC_RADIUS {
                continue;
            }
            let w = (-d * d / (2.0 * TARGET_SIGMA * TARGET_SIGMA)).exp();
            all += w;
            if l.pass {
                held += w;
                if d < nearest {
                    nearest = d;
                    quats[i] = l.quaternion;
                    width[i] = l.width;
                }
            }
        }
        if all > 0.0 {
            quality[i] = held / all;
        }
    }
    (quats, quality, width)
}

/// One rendered view of an object, alone on the table or inside a pile: the scene, and the
/// object's points as perception gives them (base frame).
pub struct View {
    pub scene: scene::Scene,
    /// The object's index in `scene`.
    pub target: usize,
    /// Whether the object lies in a pile.
    pub pile: bool,
    /// The object's points: alone, every pixel that saw it; in a pile, the segment replay's
    /// perception cuts out for it (occluded, with whatever of the neighbours it took along).
    pub points: Vec<Vector>,
    /// Every point seen above the table (the scene grasps are judged against).
    pub scene_points: Vec<Vector>,
    /// The rendered depth (alone, the rectangle around the object; in a pile, the frame).
    pub depth: DepthView,
}

impl View {
    /// The object's class as it lies in the view ([`scene::Placed::class`]).
    pub fn class(&self) -> &str {
        self.scene.objects[self.target].class()
    }
}

/// The random stream of sample `index`.
pub fn sample_rng(spec: &Spec, index: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(spec.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index as u64)
}

/// Whether sample `index` is a pile view: drawn with probability `spec.pile_share` from a
/// stream of its own, so the isolated samples are the same whatever the share.
pub fn is_pile(spec: &Spec, index: usize) -> bool {
    let mut r = ChaCha8Rng::seed_from_u64(
        spec.seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ 0x9113 ^ ((index as u64) << 17),
    );
    r.random_bool(spec.pile_share.clamp(0.0, 1.0))
}

/// Drops `object` on the table and renders it with the rig camera; `None` when the camera sees
/// fewer than 30 of its points (the sample then tries again from where the stream is).
fn render_view(
    object: &Arc<ObjectModel>,
    camera: &CameraChoice,
    rng: &mut ChaCha8Rng,
) -> Result<Option<View>, DatasetError> {
    let s = scene::isolated(Arc::clone(object), rng)?;
    let cam = Camera::choose(camera, s.objects[0].pose.translation, rng);
    let rect = camera::object_rect(&s, &cam, 0, 4);
    let frame = camera::render_rect(&s, &cam, rect, Some(rng.random()));
    let (points, _) = camera::object_points(&frame, &cam, 0);
    Ok((points.len() >= 30).then(|| View {
        scene: s,
        target: 0,
        pile: false,
        scene_points: points.clone(),
        points,
        depth: camera::depth_view(&frame, &cam),
    }))
}

/// Points of its own a pile view's segment needs.
pub const PILE_VIEW_MIN_POINTS: usize = 40;

/// Drops `object` with `PILE_SIZE - 1` others drawn from `neighbours` into a pile, renders the
/// whole frame and cuts it with `cut` ([`crate::sim::perceive`]; by default as replay cuts a
/// pile); the object's view is the segment holding most of its points, or with probability
/// `pieces` any segment that is mostly the object's ([`Spec::pile_pieces`]). `None` when no
/// segment holds at least [`PILE_VIEW_MIN_POINTS`] of them and is mostly the object's.
fn render_pile_view(
    objects: &[Arc<ObjectModel>],
    object: usize,
    neighbours: &[usize],
    (cut, pieces): (Segmentation, f64),
    camera: &CameraChoice,
    rng: &mut ChaCha8Rng,
) -> Result<Option<View>, DatasetError> {
    let mut models: Vec<Arc<ObjectModel>> = (1..trial::PILE_SIZE)
        .map(|_| Arc::clone(&objects[neighbours[rng.random_range(0..neighbours.len())]]))
        .collect();
    let target = rng.random_range(0..trial::PILE_SIZE);
    models.insert(target, Arc::clone(&objects[object]));
    let s = scene::pile(models, rng)?;
    let centre =
        s.objects.iter().map(|o| o.pose.translation).sum::<Vector>() / s.objects.len() as f32;
    let cam = Camera::choose(camera, Vector::new(centre.x, centre.y, 0.0), rng);
    let frame = camera::render(&s, &cam, Some(rng.random()));
    let Some(seen) = crate::sim::perceive::perceive(&frame, &cam, rng.random()) else {
        return Ok(None);
    };
    let segments = seen.segments(cut);
    // Each segment with how many of the object's points it holds.
    let owned: Vec<(&Vec<usize>, usize)> = segments
        .iter()
        .map(|seg| (seg, seen.overlap(seg, target)))
        .collect();
    let usable =
        |&(seg, own): &(&Vec<usize>, usize)| own >= PILE_VIEW_MIN_POINTS && own * 2 > seg.len();
    let Some(&(largest, _)) = owned
        .iter()
        .max_by_key(|(_, own)| *own)
        .filter(|o| usable(o))
    else {
        return Ok(None);
    };
    // No draw at all when `pieces` is 0, so such files stay as they were.
    let best = if pieces > 0.0 && rng.random_bool(pieces.min(1.0)) {
        let all: Vec<&Vec<usize>> = owned.iter().filter(|o| usable(o)).map(|o| o.0).collect();
        all[rng.random_range(0..all.len())]
    } else {
        largest
    };
    let v = |i: &usize| seen.point(*i);
    Ok(Some(View {
        target,
        pile: true,
        points: best.iter().map(v).collect(),
        scene_points: seen.above.iter().map(v).collect(),
        depth: camera::depth_view(&frame, &cam),
        scene: s,
    }))
}

/// How many views a sample may render before it gives up on an object.
pub const VIEW_TRIES: usize = 10;

/// The first of up to [`VIEW_TRIES`] renders (`render_view`) that sees enough of `object`.
pub fn first_view(
    object: &Arc<ObjectModel>,
    camera: &CameraChoice,
    rng: &mut ChaCha8Rng,
) -> Result<View, DatasetError> {
    for _ in 0..VIEW_TRIES {
        if let Some(v) = render_view(object, camera, rng)? {
            return Ok(v);
        }
    }
    Err(DatasetError::NoView(object.id.clone()))
}

/// The view of sample `index` (planned as `plan`): in a pile when [`is_pile`]
/// says so, with neighbours from the same split (held-out objects stay unseen in training),
/// else alone ([`first_view`]). A pile view that finds no usable segment in [`VIEW_TRIES`]
/// piles falls back to the object alone.
pub fn sample_view(
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    index: usize,
    plan: SamplePlan,
    rng: &mut ChaCha8Rng,
) -> Result<View, DatasetError> {
    let (object, test) = (plan.object, plan.test);
    if is_pile(spec, index) {
        let split = object_split(objects, spec.train_share, spec.seed);
        let neighbours: Vec<usize> = (0..objects.len()).filter(|i| split[*i] == test).collect();
        for _ in 0..VIEW_TRIES {
            if let Some(v) = render_pile_view(
                objects,
                object,
                &neighbours,
                (spec.pile_cut(), spec.pile_pieces),
                &spec.camera,
                rng,
            )? {
                return Ok(v);
            }
        }
    }
    first_view(&objects[object], &spec.camera, rng)
}

/// The observed scene of a view: its points on the 4 mm grid the replay uses, and the table.
pub fn observed(view: &View) -> Observed {
    Observation {
        target: &view.points,
        scene: &view.scene_points,
        view: Some(&view.depth),
        table: scene::table_plane(),
        grip_n: crate::grasp::gripper::DEFAULT_FORCE_N,
    }
    .observed()
}

/// Places `c` on `observed` and executes it on the true scene (lifting object `target`): `None`
/// when it cannot be placed, else whether it held.
pub fn execute_candidate(
    observed: &Observed,
    truth: &scene::Scene,
    target: usize,
    cloud: &[Vector],
    c: &Candidate,
) -> Option<bool> {
    let j = observed.best(cloud[c.point], c.rotation, c.width)?;
    let grasp = Grasp {
        point: cloud[c.point],
        position: j.pose.translation,
        rotation: c.rotation,
        width: c.width,
        quality: 0.0,
    };
    Some(execution::execute(&observed.gripper, truth, target, &grasp).outcome == Outcome::Success)
}

/// A perturbed copy of a candidate: turned about the approach by 0.2 rad, or moved 6 mm along
/// the closing axis (onto the surface point found there), either way at random.
fn perturbed(cloud: &[Vector], c: &Candidate, rng: &mut ChaCha8Rng) -> Option<Candidate> {
    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    if rng.random_bool(0.5) {
        let turn = Rotation::from_axis_angle(c.rotation * Vector::Z, sign * 0.2);
        Some(Candidate {
            rotation: (turn * c.rotation).normalize(),
            ..*c
        })
    } else {
        let shift = c.rotation * Vector::new(0.0, sign * 0.006, -0.01);
        candidates::surface_point(cloud, cloud[c.point] + shift, c.rotation)
            .map(|point| Candidate { point, ..*c })
    }
}

/// The grasps executed for a view's labels: candidates on its sampled points, each placed on the
/// observed scene and executed on the true one, then a perturbed copy of some that held (hard
/// negatives).
fn executions(view: &View, sampled: &[Vector], spec: &Spec, rng: &mut ChaCha8Rng) -> Vec<Labelled> {
    let observed = observed(view);
    let gripper = Gripper::default();
    let cands = candidates::generate(&gripper, sampled, &spec.candidates, rng);
    let label_of = |c: &Candidate, pass: bool, perturbed: bool| Labelled {
        point: c.point,
        quaternion: xyzw(c.rotation),
        width: c.width,
        pass,
        perturbed,
    };
    let tried: Vec<(Candidate, bool)> = cands
        .iter()
        .filter_map(|c| {
            execute_candidate(&observed, &view.scene, view.target, sampled, c).map(|p| (*c, p))
        })
        .collect();
    let mut executed: Vec<Labelled> = tried.iter().map(|(c, p)| label_of(c, *p, false)).collect();
    let mut passing: Vec<Candidate> = tried.iter().filter(|(_, p)| *p).map(|(c, _)| *c).collect();
    passing.shuffle(rng);
    passing.truncate(spec.perturbations);
    for c in &passing {
        if let Some(p) = perturbed(sampled, c, rng)
            && let Some(pass) = execute_candidate(&observed, &view.scene, view.target, sampled, &p)
        {
            executed.push(label_of(&p, pass, true));
        }
    }
    executed
}

/// Generates sample `index`, planned as `plan`.
pub fn sample(
    objects: &[Arc<ObjectModel>],
    plan: SamplePlan,
    spec: &Spec,
    index: usize,
) -> Result<Sample, DatasetError> {
    let SamplePlan {
        object,
        label,
        test,
    } = plan;
    let mut rng = sample_rng(spec, index);
    let view = sample_view(objects, spec, index, plan, &mut rng)?;
    // Labelled as the object lies: the plan's class, but a cylinder that fell over in a pile is a
    // horizontal one (`ObjectModel::class_as_placed`).
    let label = class_index(view.class()).unwrap_or(label);
    let prep = prepare::prepare(&geom::arrays(&view.points), &mut rng)?;
    let sampled: Vec<Vector> = prep.source.iter().map(|i| view.points[*i]).collect();
    let executed = if spec.labels {
        executions(&view, &sampled, spec, &mut rng)
    } else {
        Vec::new()
    };
    let (quaternion, quality, width) = point_targets(&sampled, &executed);
    let mut kept: Vec<Labelled> = executed.iter().filter(|l| l.pass).copied().collect();
    kept.sort_by(|a, b| quality[b.point].total_cmp(&quality[a.point]));
    kept.truncate(GRASPS_PER_VIEW);
    Ok(Sample {
        points: prep.points,
        label,
        object,
        test,
        pile: view.pile,
        quaternion,
        quality,
        width,
        centre: prep.centre,
        scale: prep.scale,
        executed,
        kept,
    })
}

/// What one sample of a dataset is to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SamplePlan {
    /// Index of its object in the catalogue.
    pub object: usize,
    /// Its class (the catalogue's; a pile view is labelled as its object lies).
    pub label: usize,
    /// In the held-out split.
    pub test: bool,
}

/// Every sample's [`SamplePlan`]: classes balanced, each class's samples split 70/30 and drawn
/// round-robin from that class's train or test objects.
pub fn plan(objects: &[Arc<ObjectModel>], spec: &Spec) -> Result<Vec<SamplePlan>, DatasetError> {
    let split = object_split(objects, spec.train_share, spec.seed);
    let mut out = Vec::new();
    for (label, class) in CLASSES.iter().enumerate() {
        let of = |test: bool| -> Vec<usize> {
            (0..objects.len())
                .filter(|i| objects[*i].class == *class && split[*i] == test)
                .collect()
        };
        let (train, test) = (of(false), of(true));
        let n_train = ((spec.samples_per_class as f64) * spec.train_share).round() as usize;
        // A split with samples needs objects (a share of 0 makes every sample a test one, as
        // `evaluate --objects held-out` does with families no model trained on).
        if (n_train > 0 && train.is_empty())
            || (n_train < spec.samples_per_class && test.is_empty())
        {
            return Err(DatasetError::Split {
                class,
                train: train.len(),
                test: test.len(),
            });
        }
        for k in 0..spec.samples_per_class {
            let is_test = k >= n_train;
            let pool = if is_test { &test } else { &train };
            out.push(SamplePlan {
                object: pool[k % pool.len()],
                label,
                test: is_test,
            });
        }
    }
    Ok(out)
}

/// Shard `index` of `count` of a dataset (`--shard K/N`): the samples whose index is `index`
/// modulo `count`. Shards written separately and merged ([`merge`]) give the one-run file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` (0 <= K < N).
    pub fn parse(s: &str) -> Result<Shard, DatasetError> {
        let bad = || DatasetError::Shard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    pub fn holds(&self, sample: usize) -> bool {
        sample % self.count == self.index
    }
}

/// Generates the samples of `shard`, in parallel, calling `progress` after each. Returns them
/// with their sample indices.
pub fn generate(
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    shard: Shard,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<(usize, Sample)>, DatasetError> {
    for o in objects {
        if class_index(&o.class).is_none() {
            return Err(DatasetError::UnknownClass {
                id: o.id.clone(),
                class: o.class.clone(),
            });
        }
    }
    let plan = plan(objects, spec)?;
    let mine: Vec<usize> = (0..plan.len()).filter(|i| shard.holds(*i)).collect();
    mine.par_iter()
        .map(|&i| {
            let s = sample(objects, plan[i], spec, i);
            progress();
            s.map(|s| (i, s))
        })
        .collect()
}

fn safetensors_error(e: impl std::fmt::Display) -> DatasetError {
    DatasetError::Safetensors(e.to_string())
}

pub(crate) fn f32_bytes<'a>(v: impl Iterator<Item = &'a f32>) -> Vec<u8> {
    v.flat_map(|x| x.to_le_bytes()).collect()
}

pub(crate) fn i64_bytes(v: impl Iterator<Item = i64>) -> Vec<u8> {
    v.flat_map(|x| x.to_le_bytes()).collect()
}

/// The metadata of a dataset written with `spec` from `objects` (a shard adds `shard`).
fn metadata(objects: &[Arc<ObjectModel>], spec: &Spec, shard: Shard) -> HashMap<String, String> {
    let mut meta = HashMap::new();
    let mut put = |k: &str, v: String| meta.insert(k.to_string(), v);
    put("format", FORMAT.to_string());
    put(
        "objects",
        serde_json::to_string(&objects.iter().map(|o| &o.id).collect::<Vec<_>>()).expect("json"),
    );
    put("seed", spec.seed.to_string());
    put("samples_per_class", spec.samples_per_class.to_string());
    put("train_share", spec.train_share.to_string());
    put("candidate_seeds", spec.candidates.seeds.to_string());
    put("candidate_yaws", spec.candidates.yaws.to_string());
    put(
        "candidate_tilts",
        serde_json::to_string(&spec.candidates.tilts).expect("json"),
    );
    put("perturbations", spec.perturbations.to_string());
    put(
        "labels",
        if spec.labels { "executed" } else { "none" }.to_string(),
    );
    put("pile_share", spec.pile_share.to_string());
    put("pile_size", trial::PILE_SIZE.to_string());
    if spec.pile_pieces > 0.0 {
        // Only when set, so a file written without pieces is byte for byte what it was.
        put("pile_pieces", spec.pile_pieces.to_string());
    }
    put(
        "pile_segmentation",
        format!(
            "sim::perceive (every 2nd pixel), {}",
            match spec.pile_cut() {
                Segmentation::Convex => "segment::convex defaults",
                Segmentation::Surface => "segment::surface defaults",
                Segmentation::Voxel | Segmentation::Auto => "cloud::segment, 1 cm voxels",
            }
        ),
    );
    put("grasps_per_view", GRASPS_PER_VIEW.to_string());
    if spec.camera != CameraChoice::Rig {
        // Only when not the fixed rig, so a file written with it is byte for byte what it was.
        put("camera", spec.camera.name());
    }
    put(
        "success",
        format!(
            "sim::execution::execute: mass, grip {} N, lift factor {} (docs/simulation.md)",
            crate::grasp::gripper::DEFAULT_FORCE_N,
            crate::grasp::wrench::LIFT_FACTOR
        ),
    );
    if shard != Shard::WHOLE {
        put("shard", format!("{}/{}", shard.index, shard.count));
    }
    views_metadata(&mut meta);
    meta
}

/// The metadata every file of views shares, a dataset's and an export of a lab's attempts
/// (`training`): the classes, how the points are ordered and normalised, how grasps and their
/// quality targets are stored.
pub(crate) fn views_metadata(meta: &mut HashMap<String, String>) {
    let mut put = |k: &str, v: String| meta.insert(k.to_string(), v);
    put("classes", serde_json::to_string(&CLASSES).expect("json"));
    put("assoc_radius_m", ASSOC_RADIUS.to_string());
    put("target_sigma_m", TARGET_SIGMA.to_string());
    put("point_order", "morton-10bit-xyz".to_string());
    put(
        "normalisation",
        "centre (mean x, mean y, mid z) in base frame, divide by max |coord|".to_string(),
    );
    put(
        "quaternion_order",
        "x,y,z,w (w >= 0), gripper frame in base frame".to_string(),
    );
    put("width_unit", "m".to_string());
}

/// The tensors of `samples` (in the order given) as named byte buffers, with their shapes.
pub(crate) fn tensors(
    samples: &[&Sample],
    indices: &[usize],
) -> Vec<(&'static str, Dtype, Vec<usize>, Vec<u8>)> {
    let n = samples.len();
    let g = GRASPS_PER_VIEW;
    let grasps = f32_bytes(
        samples
            .iter()
            .flat_map(|s| {
                (0..g).flat_map(|k| match s.kept.get(k) {
                    Some(l) => [
                        l.quaternion[0],
                        l.quaternion[1],
                        l.quaternion[2],
                        l.quaternion[3],
                        l.width,
                    ],
                    None => [0.0, 0.0, 0.0, 1.0, 0.0],
                })
            })
            .collect::<Vec<f32>>()
            .iter(),
    );
    vec![
        (
            "points",
            Dtype::F32,
            vec![n, POINTS, 3],
            f32_bytes(samples.iter().flat_map(|s| s.points.iter().flatten())),
        ),
        (
            "quaternion",
            Dtype::F32,
            vec![n, POINTS, 4],
            f32_bytes(samples.iter().flat_map(|s| s.quaternion.iter().flatten())),
        ),
        (
            "quality",
            Dtype::F32,
            vec![n, POINTS],
            f32_bytes(samples.iter().flat_map(|s| s.quality.iter())),
        ),
        (
            "width",
            Dtype::F32,
            vec![n, POINTS],
            f32_bytes(samples.iter().flat_map(|s| s.width.iter())),
        ),
        ("grasps", Dtype::F32, vec![n, g, 5], grasps),
        (
            "grasp_point",
            Dtype::I64,
            vec![n, g],
            i64_bytes(
                samples
                    .iter()
                    .flat_map(|s| (0..g).map(|k| s.kept.get(k).map_or(-1, |l| l.point as i64))),
            ),
        ),
        (
            "executed",
            Dtype::I64,
            vec![n, 2],
            i64_bytes(
                samples
                    .iter()
                    .flat_map(|s| [s.executed.len() as i64, s.passing() as i64]),
            ),
        ),
        (
            "centre",
            Dtype::F32,
            vec![n, 3],
            f32_bytes(samples.iter().flat_map(|s| s.centre.iter())),
        ),
        (
            "scale",
            Dtype::F32,
            vec![n],
            f32_bytes(samples.iter().map(|s| &s.scale)),
        ),
        (
            "label",
            Dtype::I64,
            vec![n],
            i64_bytes(samples.iter().map(|s| s.label as i64)),
        ),
        (
            "object",
            Dtype::I64,
            vec![n],
            i64_bytes(samples.iter().map(|s| s.object as i64)),
        ),
        (
            "split",
            Dtype::U8,
            vec![n],
            samples.iter().map(|s| s.test as u8).collect(),
        ),
        (
            "pile",
            Dtype::U8,
            vec![n],
            samples.iter().map(|s| s.pile as u8).collect(),
        ),
        (
            "sample",
            Dtype::I64,
            vec![n],
            i64_bytes(indices.iter().map(|i| *i as i64)),
        ),
    ]
}

/// Serialises named tensors and metadata as safetensors bytes with the metadata's keys sorted,
/// so equal contents give equal files (the crate writes them in hash order).
pub(crate) fn serialize(
    tensors: &[(&'static str, Dtype, Vec<usize>, Vec<u8>)],
    meta: HashMap<String, String>,
) -> Result<Vec<u8>, DatasetError> {
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, data)| {
            TensorView::new(*dtype, shape.clone(), data).map(|v| (*name, v))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(safetensors_error)?;
    let mut bytes = safetensors::serialize(views, Some(meta)).map_err(safetensors_error)?;
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).map_err(safetensors_error)?;
    let mut value: serde_json::Value =
        serde_json::from_str(header.trim_end()).map_err(safetensors_error)?;
    if let Some(m) = value
        .get_mut("__metadata__")
        .and_then(|m| m.as_object_mut())
    {
        let mut entries: Vec<(String, serde_json::Value)> = std::mem::take(m).into_iter().collect();
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        m.extend(entries);
    }
    let sorted = serde_json::to_string(&value).map_err(safetensors_error)?;
    if sorted.len() > n {
        return Err(safetensors_error("the header grew when sorted"));
    }
    let mut padded = sorted.into_bytes();
    padded.resize(n, b' ');
    bytes[8..8 + n].copy_from_slice(&padded);
    Ok(bytes)
}

pub(crate) fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let tmp = path.with_extension("safetensors.tmp");
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| DatasetError::file(path, format!("cannot write: {e}")))
}

/// Writes samples (with their indices, in index order) as safetensors with the layout of
/// `docs/dataset.md`.
pub fn write(
    path: &Path,
    samples: &[(usize, Sample)],
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    shard: Shard,
) -> Result<(), DatasetError> {
    let mut sorted: Vec<&(usize, Sample)> = samples.iter().collect();
    sorted.sort_by_key(|(i, _)| *i);
    let indices: Vec<usize> = sorted.iter().map(|(i, _)| *i).collect();
    let refs: Vec<&Sample> = sorted.iter().map(|(_, s)| s).collect();
    let bytes = serialize(&tensors(&refs, &indices), metadata(objects, spec, shard))?;
    write_bytes(path, &bytes)
}

/// Merges shard files written with `--shard K/N` for every K of one N (any order) into the file
/// one run would have written. Errors name the file and what differs: another format, another
/// dataset (metadata other than `shard`), a missing or repeated shard.
pub fn merge(out: &Path, shards: &[PathBuf]) -> Result<usize, DatasetError> {
    let files = shards
        .iter()
        .map(|p| std::fs::read(p).map_err(|e| DatasetError::file(p, format!("cannot read: {e}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let mut parsed = Vec::new();
    for (p, bytes) in shards.iter().zip(&files) {
        let err = |e: &dyn std::fmt::Display| DatasetError::file(p, e);
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| err(&e))?;
        let meta = header
            .metadata()
            .clone()
            .ok_or_else(|| err(&"no metadata: not a graspcaps dataset"))?;
        check_format(&meta).map_err(|e| err(&e))?;
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| err(&e))?;
        parsed.push((p, meta, st));
    }
    let Some((first, meta0, _)) = parsed.first() else {
        return Err(DatasetError::NoShards);
    };
    let without_shard = |m: &HashMap<String, String>| {
        let mut m = m.clone();
        m.remove("shard");
        m
    };
    let base = without_shard(meta0);
    let mut seen = Vec::new();
    let mut count = None;
    for (p, meta, _) in &parsed {
        if without_shard(meta) != base {
            return Err(DatasetError::file(
                p,
                format!(
                    "another dataset than {} (metadata differs)",
                    first.display()
                ),
            ));
        }
        let shard = Shard::parse(meta.get("shard").map_or("0/1", |s| s.as_str()))
            .map_err(|e| DatasetError::file(p, e))?;
        if count.is_some_and(|c| c != shard.count) {
            return Err(DatasetError::file(
                p,
                format!("shard of another split ({})", meta["shard"]),
            ));
        }
        count = Some(shard.count);
        if seen.contains(&shard.index) {
            return Err(DatasetError::file(
                p,
                format!("shard {} given twice", shard.index),
            ));
        }
        seen.push(shard.index);
    }
    let count = count.unwrap_or(1);
    if let Some(k) = (0..count).find(|k| !seen.contains(k)) {
        return Err(DatasetError::MissingShard { index: k, count });
    }
    // Rows of every tensor, gathered in sample order.
    let names: Vec<String> = {
        let mut v: Vec<String> = parsed[0].2.names().into_iter().map(String::from).collect();
        v.sort();
        v
    };
    let mut order: Vec<(i64, usize, usize)> = Vec::new(); // (sample, file, row)
    for (f, (p, _, st)) in parsed.iter().enumerate() {
        let t = st.tensor("sample").map_err(|e| DatasetError::file(p, e))?;
        for (row, b) in t.data().chunks_exact(8).enumerate() {
            order.push((i64::from_le_bytes(b.try_into().expect("8 bytes")), f, row));
        }
    }
    order.sort();
    let mut out_tensors = Vec::new();
    for name in &names {
        let t0 = parsed[0]
            .2
            .tensor(name)
            .map_err(|e| DatasetError::file(parsed[0].0, e))?;
        let mut shape = t0.shape().to_vec();
        let row_bytes = |t: &safetensors::tensor::TensorView| {
            t.data().len() / t.shape().first().copied().unwrap_or(1).max(1)
        };
        let mut data = Vec::new();
        for (_, f, row) in &order {
            let t = parsed[*f]
                .2
                .tensor(name)
                .map_err(|e| DatasetError::file(parsed[*f].0, e))?;
            if t.dtype() != t0.dtype() || t.shape()[1..] != shape[1..] {
                return Err(DatasetError::file(
                    parsed[*f].0,
                    format!("tensor {name} has another type or shape"),
                ));
            }
            let rb = row_bytes(&t);
            data.extend_from_slice(&t.data()[row * rb..(row + 1) * rb]);
        }
        shape[0] = order.len();
        let static_name: &'static str = Box::leak(name.clone().into_boxed_str());
        out_tensors.push((static_name, t0.dtype(), shape, data));
    }
    let bytes = serialize(&out_tensors, base)?;
    write_bytes(out, &bytes)?;
    Ok(order.len())
}

/// Checks a dataset's metadata names this module's format.
pub fn check_format(meta: &HashMap<String, String>) -> Result<(), DatasetError> {
    match meta.get("format") {
        Some(f) if f == FORMAT => Ok(()),
        Some(f) => Err(DatasetError::OtherFormat(f.clone())),
        None => Err(DatasetError::NoFormat),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::objects::builtin_catalog;

    fn small() -> Spec {
        Spec {
            samples_per_class: 2,
            train_share: 0.5,
            candidates: candidates::Spec {
                seeds: 4,
                yaws: 4,
                tilts: vec![0.0],
                ..candidates::Spec::default()
            },
            perturbations: 2,
            // The tests below were written for views of the one fixed camera.
            camera: CameraChoice::Rig,
            ..Spec::default()
        }
    }

    #[test]
    fn views_from_any_camera_lie_on_their_object_and_come_from_many_rigs() {
        let cat = crate::sim::families::ObjectSet::Extended.objects();
        let spec = Spec {
            camera: CameraChoice::Any,
            pile_share: 0.0,
            labels: false,
            ..small()
        };
        let mut sizes = std::collections::BTreeSet::new();
        for index in 0..12 {
            let object = (index * 17) % cat.len();
            let plan = SamplePlan {
                object,
                label: crate::classes::class_index(&cat[object].class).unwrap(),
                test: false,
            };
            let mut rng = sample_rng(&spec, index);
            let v = sample_view(&cat, &spec, index, plan, &mut rng).unwrap();
            sizes.insert(v.depth.fx.round() as i32);
            assert!(v.points.len() >= 30, "{}", cat[object].id);
            // Every point within 3 cm of the object's bounds (flying pixels stay near the edge).
            let o = &v.scene.objects[v.target];
            let (lo, hi) = o.solid.model.mesh.bounds();
            let near = v
                .points
                .iter()
                .filter(|p| {
                    let q = o.pose.inverse_transform_point(**p);
                    (q - q.clamp(lo, hi)).length() < 0.03
                })
                .count();
            assert!(
                near * 100 >= v.points.len() * 97,
                "{}: {near} of {}",
                cat[object].id,
                v.points.len()
            );
        }
        assert!(sizes.len() >= 3, "focal lengths {sizes:?}");
    }

    #[test]
    fn a_train_share_of_zero_makes_every_sample_a_test_one() {
        let held = crate::sim::families::ObjectSet::HeldOut.objects();
        let spec = Spec {
            samples_per_class: 4,
            train_share: 0.0,
            ..Spec::default()
        };
        let all = plan(&held, &spec).unwrap();
        assert_eq!(all.len(), 32);
        assert!(all.iter().all(|p| p.test));
        // With a share the families alone cannot meet (no training objects), it is an error.
        let half = Spec {
            train_share: 0.5,
            ..spec
        };
        assert!(plan(&held[..8], &half).is_err());
    }

    #[test]
    fn the_families_move_no_built_in_object_between_the_splits() {
        let builtin = builtin_catalog();
        let extended = crate::sim::families::ObjectSet::Extended.objects();
        let alone = object_split(&builtin, 0.7, 1);
        let with = object_split(&extended, 0.7, 1);
        assert_eq!(&with[..builtin.len()], &alone[..]);
        // The families are split too, about 30% of each class's held out.
        let family_test = with[builtin.len()..].iter().filter(|t| **t).count();
        let families = extended.len() - builtin.len();
        assert!(
            (families * 25 / 100..=families * 35 / 100).contains(&family_test),
            "{family_test} of {families}"
        );
    }

    #[test]
    fn split_is_by_object_and_deterministic() {
        let cat = builtin_catalog();
        let a = object_split(&cat, 0.7, 1);
        assert_eq!(a, object_split(&cat, 0.7, 1));
        for class in CLASSES {
            let ids: Vec<usize> = (0..cat.len()).filter(|i| cat[*i].class == class).collect();
            let test = ids.iter().filter(|i| a[**i]).count();
            assert!(
                (3..=4).contains(&test),
                "{class}: {test} of {} in test",
                ids.len()
            );
        }
        let spec = Spec {
            samples_per_class: 10,
            ..Spec::default()
        };
        let plan = plan(&cat, &spec).unwrap();
        assert_eq!(plan.len(), 80);
        for p in &plan {
            assert_eq!(a[p.object], p.test, "a sample's split is its object's");
            assert_eq!(cat[p.object].class, CLASSES[p.label]);
        }
        assert_eq!(plan.iter().filter(|p| p.test).count(), 8 * 3);
    }

    #[test]
    fn views_without_labels_are_the_labelled_views_with_no_grasps() {
        let cat = builtin_catalog();
        let labelled = Spec {
            pile_share: 1.0,
            ..small()
        };
        let bare = Spec {
            labels: false,
            ..labelled.clone()
        };
        let mug = cat.iter().position(|o| o.class == "mug").unwrap();
        for index in [5, 6] {
            let plan = SamplePlan {
                object: mug,
                label: 6,
                test: false,
            };
            let a = sample(&cat, plan, &labelled, index).unwrap();
            let b = sample(&cat, plan, &bare, index).unwrap();
            assert!(a.pile && b.pile);
            assert_eq!((a.points, a.label, a.pile), (b.points, b.label, b.pile));
            assert!(!a.executed.is_empty(), "with labels, grasps are executed");
            assert!(b.executed.is_empty() && b.kept.is_empty());
            assert!(b.quality.iter().all(|q| *q == 0.0));
        }
        let meta = |spec: &Spec| metadata(&cat, spec, Shard::WHOLE)["labels"].clone();
        assert_eq!(
            (meta(&labelled), meta(&bare)),
            ("executed".into(), "none".into())
        );
    }

    #[test]
    fn labels_are_executed_grasps_and_repeat_for_a_seed() {
        let cat = builtin_catalog();
        let spec = Spec {
            candidates: candidates::Spec {
                seeds: 12,
                yaws: 8,
                ..candidates::Spec::default()
            },
            perturbations: 8,
            pile_share: 0.0,
            ..small()
        };
        let bx = SamplePlan {
            object: cat.iter().position(|o| o.class == "box").unwrap(),
            label: 0,
            test: false,
        };
        let s = sample(&cat, bx, &spec, 3).unwrap();
        assert_eq!(
            (
                s.points.len(),
                s.quaternion.len(),
                s.quality.len(),
                s.width.len()
            ),
            (POINTS, POINTS, POINTS, POINTS)
        );
        assert!(s.passing() > 0, "some candidate holds a box");
        assert!(s.executed.iter().any(|l| !l.pass), "and some fail");
        assert!(s.quality.iter().all(|q| (0.0..=1.0).contains(q)));
        assert!(s.quality.iter().any(|q| *q > 0.3));
        // Every point with quality has a passing grasp within the radius.
        let pts: Vec<Vector> = s
            .points
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]) * s.scale)
            .collect();
        for (i, q) in s.quality.iter().enumerate() {
            if *q > 0.0 {
                assert!(
                    s.kept
                        .iter()
                        .chain(&s.executed)
                        .any(|l| l.pass && (pts[l.point] - pts[i]).length() <= ASSOC_RADIUS + 1e-4)
                );
            }
        }
        // The kept grasps are passing ones, those at the points of highest quality first.
        assert!(s.kept.iter().all(|l| l.pass));
        assert!(
            s.kept
                .windows(2)
                .all(|w| s.quality[w[0].point] >= s.quality[w[1].point])
        );
        assert!(
            s.executed.iter().any(|l| l.perturbed),
            "hard negatives tried"
        );
        let again = sample(&cat, bx, &spec, 3).unwrap();
        assert_eq!(s.points, again.points);
        assert_eq!(s.quality, again.quality);
        assert_eq!(s.executed, again.executed);
    }

    #[test]
    fn pile_views_of_cylinders_are_labelled_as_they_lie() {
        let cat = builtin_catalog();
        let spec = Spec {
            pile_share: 1.0,
            labels: false,
            samples_per_class: 12,
            ..small()
        };
        let plan = plan(&cat, &spec).unwrap();
        let standing = class_index("vertical_cylinder").unwrap();
        let (mut fallen, mut piled) = (0, 0);
        for (index, p) in plan.iter().enumerate() {
            if p.label != standing {
                continue;
            }
            let s = sample(&cat, *p, &spec, index).unwrap();
            let mut rng = sample_rng(&spec, index);
            let v = sample_view(&cat, &spec, index, *p, &mut rng).unwrap();
            assert_eq!(CLASSES[s.label], v.class());
            if v.pile {
                piled += 1;
                fallen += usize::from(s.label != standing);
            } else {
                assert_eq!(s.label, standing, "alone, a cylinder stands as modelled");
            }
        }
        // Dropped into a pile, most standing cylinders fall over (70% of 1,229 views of the
        // 12,000-view file, docs/perception.md).
        assert!(piled >= 8, "{piled} of 12 in piles");
        assert!(fallen * 2 > piled, "{fallen} of {piled} fell over");
    }

    /// How many of a view's points lie within 1 cm of its object's true surface.
    fn near_object(v: &View) -> usize {
        use parry3d::query::PointQuery;
        let o = &v.scene.objects[v.target];
        v.points
            .iter()
            .filter(|p| o.solid.shape.distance_to_point(&o.pose, **p, true) < 0.01)
            .count()
    }

    #[test]
    fn pile_views_are_the_segment_perception_cuts_out_and_are_labelled_in_the_pile() {
        let cat = builtin_catalog();
        let spec = Spec {
            pile_share: 1.0,
            perturbations: 4,
            candidates: candidates::Spec {
                seeds: 12,
                yaws: 8,
                ..candidates::Spec::default()
            },
            ..small()
        };
        let none = Spec {
            pile_share: 0.0,
            ..spec.clone()
        };
        let plan = plan(&cat, &spec).unwrap();
        let (mut piled, mut executed) = (0, 0);
        for (index, p) in plan.iter().enumerate().take(4) {
            assert!(is_pile(&spec, index) && !is_pile(&none, index));
            let mut rng = sample_rng(&spec, index);
            let v = sample_view(&cat, &spec, index, *p, &mut rng).unwrap();
            if !v.pile {
                continue; // no usable segment in VIEW_TRIES piles: the object alone
            }
            piled += 1;
            assert_eq!(v.scene.objects.len(), trial::PILE_SIZE);
            assert!(Arc::ptr_eq(
                v.scene.objects[v.target].model(),
                &cat[p.object]
            ));
            assert!(v.points.len() >= PILE_VIEW_MIN_POINTS);
            assert!(
                v.scene_points.len() > v.points.len(),
                "the neighbours are seen"
            );
            assert!(v.points.iter().all(|p| v.scene_points.contains(p)));
            // The segment lies on the object: most points within 1 cm of its true surface.
            let near = near_object(&v);
            assert!(
                near * 2 > v.points.len(),
                "{near} of {} near",
                v.points.len()
            );
            let s = sample(&cat, *p, &spec, index).unwrap();
            assert!(s.pile);
            executed += s.executed.len();
        }
        assert!(piled >= 2, "{piled} of 4 samples found a segment");
        assert!(executed > 0, "candidates executed in the piles");
    }

    /// The views of the first `n` samples of `a`'s plan under two specs, where both are pile views
    /// of the same dropped pile (the same scene points).
    fn same_pile_views(
        cat: &[Arc<ObjectModel>],
        a: &Spec,
        b: &Spec,
        n: usize,
    ) -> Vec<(View, View)> {
        plan(cat, a)
            .unwrap()
            .iter()
            .enumerate()
            .take(n)
            .map(|(index, &p)| {
                let view = |spec: &Spec| {
                    let mut rng = sample_rng(spec, index);
                    sample_view(cat, spec, index, p, &mut rng).unwrap()
                };
                (view(a), view(b))
            })
            .filter(|(x, y)| x.pile && y.pile && x.scene_points == y.scene_points)
            .collect()
    }

    #[test]
    fn pile_views_are_cut_with_the_specs_segmentation() {
        let cat = builtin_catalog();
        let with = |pile_segmentation| Spec {
            pile_share: 1.0,
            pile_segmentation,
            ..small()
        };
        assert_eq!(with(Segmentation::Auto).pile_cut(), Segmentation::Surface);
        let (surface, convex) = (with(Segmentation::Surface), with(Segmentation::Convex));
        // The same first pile is dropped and rendered for both; only the cut differs (a cut that
        // finds no usable segment tries another pile).
        let pairs = same_pile_views(&cat, &surface, &convex, 6);
        let same_pile = pairs.len();
        let differ = pairs.iter().filter(|(a, b)| a.points != b.points).count();
        assert!(same_pile >= 3, "{same_pile} samples cut the same pile");
        assert!(differ > 0, "the two cuts never differed");
    }

    #[test]
    fn pile_pieces_are_segments_of_the_object_in_the_same_pile() {
        let cat = builtin_catalog();
        let largest = Spec {
            pile_share: 1.0,
            ..small()
        };
        let pieces = Spec {
            pile_pieces: 1.0,
            ..largest.clone()
        };
        let pairs = same_pile_views(&cat, &largest, &pieces, usize::MAX);
        let same_pile = pairs.len();
        let mut differ = 0;
        for (a, b) in pairs.iter().filter(|(a, b)| a.points != b.points) {
            differ += 1;
            // Another segment of the same frame, and it lies on the object too.
            assert!(b.points.len() >= PILE_VIEW_MIN_POINTS);
            assert!(b.points.iter().all(|p| b.scene_points.contains(p)));
            assert!(b.points.iter().all(|p| !a.points.contains(p)));
            let near = near_object(b);
            assert!(
                near * 2 > b.points.len(),
                "{near} of {} near",
                b.points.len()
            );
        }
        assert!(same_pile >= 8, "{same_pile} samples cut the same pile");
        assert!(differ > 0, "no object of {same_pile} piles came in pieces");
    }

    #[test]
    fn shards_merge_into_the_one_run_file() {
        let cat = builtin_catalog();
        let spec = small();
        let dir = tempfile::tempdir().unwrap();
        let whole = dir.path().join("whole.safetensors");
        let all = generate(&cat, &spec, Shard::WHOLE, &|| {}).unwrap();
        assert_eq!(all.len(), 16);
        write(&whole, &all, &cat, &spec, Shard::WHOLE).unwrap();
        let mut parts = Vec::new();
        for k in [2, 0, 1] {
            let shard = Shard { index: k, count: 3 };
            let p = dir.path().join(format!("part{k}.safetensors"));
            write(
                &p,
                &generate(&cat, &spec, shard, &|| {}).unwrap(),
                &cat,
                &spec,
                shard,
            )
            .unwrap();
            parts.push(p);
        }
        let merged = dir.path().join("merged.safetensors");
        assert_eq!(merge(&merged, &parts).unwrap(), 16);
        assert_eq!(
            std::fs::read(&whole).unwrap(),
            std::fs::read(&merged).unwrap()
        );
        // A missing shard, a repeated one, another dataset: errors naming the file.
        let e = merge(&merged, &parts[..2]).unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
        let e = merge(&merged, &[parts[0].clone(), parts[0].clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        let other = dir.path().join("other.safetensors");
        let spec2 = Spec { seed: 9, ..small() };
        let shard = Shard { index: 1, count: 3 };
        write(
            &other,
            &generate(&cat, &spec2, shard, &|| {}).unwrap(),
            &cat,
            &spec2,
            shard,
        )
        .unwrap();
        let e = merge(
            &merged,
            &[parts[0].clone(), other.clone(), parts[1].clone()],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("other.safetensors") && e.contains("another dataset"),
            "{e}"
        );
        assert!(Shard::parse("3/3").is_err() && Shard::parse("a/2").is_err());
    }

    #[test]
    fn written_file_reads_back_and_names_its_format() {
        let cat = builtin_catalog();
        let spec = small();
        let samples = generate(&cat, &spec, Shard::WHOLE, &|| {}).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.safetensors");
        write(&path, &samples, &cat, &spec, Shard::WHOLE).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        assert_eq!(st.tensor("points").unwrap().shape(), &[16, POINTS, 3]);
        assert_eq!(
            st.tensor("grasps").unwrap().shape(),
            &[16, GRASPS_PER_VIEW, 5]
        );
        let labels: Vec<i64> = st
            .tensor("label")
            .unwrap()
            .data()
            .chunks(8)
            .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        for c in 0..8 {
            assert_eq!(labels.iter().filter(|l| **l == c).count(), 2, "balanced");
        }
        let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
        let meta = header.metadata().clone().unwrap();
        check_format(&meta).unwrap();
        let mut old = meta.clone();
        // Format 2: labels by the geometric test, before mass and grip; format 3: by the weighed
        // test before the object could turn in the squeeze.
        for older in ["graspcaps-dataset-2", "graspcaps-dataset-3"] {
            old.insert("format".into(), older.into());
            let e = check_format(&old).unwrap_err().to_string();
            assert!(e.contains(older) && e.contains(FORMAT), "{e}");
        }
    }
}
