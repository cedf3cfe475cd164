//! Replaying a log's attempts through perception and the network: per attempt the depth frame
//! goes through [`perception::perceive`] (cloud, table, what stands on it), the objects are
//! segmented, and [`grasp::infer_on`] predicts the class and chooses the grasp, on the segment
//! the executed grasp took ([`grasped_segment`]); when the log does not say what the robot went
//! for, on each of the [`CANDIDATE_SEGMENTS`] largest segments, taking the one whose grasp is
//! predicted to hold with the highest judged score ([`target`]). Results are cached next to the log, keyed by the log's
//! fingerprint, the model's hash and the settings, so a second replay (and the review UI) is
//! instant; the cache holds the replays of the last few models, so comparing two models does not
//! recompute either.

use std::{
    path::{Path, PathBuf},
    time::Instant,
};

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{
    grasp::{self, CANDIDATE_SEGMENTS, ChosenGrasp, GraspError, Settings},
    log::rig::topics::Workspace,
    log::{Attempt, DepthImage, ExecutedGrasp, Intrinsics, LogError, TrialLog},
    model::Model,
    perception::{self, Cell, DepthView, PerceptionError, Segmentation, cloud},
};

/// Why an attempt could not be replayed (the text `replay` and the review UI show).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Log(#[from] LogError),
    #[error("no camera info")]
    NoCameraInfo,
    #[error("no camera pose (TF from the base to the camera frame)")]
    NoCameraPose,
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error(transparent)]
    Grasp(#[from] GraspError),
    #[error("no candidate object")]
    NoCandidate,
}

/// One attempt's replay.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct AttemptReplay {
    pub attempt: u32,
    pub predicted_class: Option<String>,
    pub votes: Vec<(String, u32)>,
    pub grasp: Option<ChosenGrasp>,
    /// Why there is no prediction or no grasp.
    pub problem: Option<String>,
    pub ms: f64,
    /// The object cloud (base frame) with its smoothed fitness, for display.
    pub points: Vec<[f32; 3]>,
    pub fitness: Vec<f32>,
    /// What the classified segment was cut from, for display: the points perception saw above
    /// the table, at most [`SCENE_POINTS`] of them (every n-th).
    #[serde(default)]
    pub scene: Vec<[f32; 3]>,
    /// Points of the classified segment, and of the scene above the table (before thinning).
    #[serde(default)]
    pub segment_points: usize,
    #[serde(default)]
    pub scene_points: usize,
    /// Segments perception found above the table.
    #[serde(default)]
    pub segments: usize,
    /// The points taken out as the robot's own body (at most [`SCENE_POINTS`], every n-th), for
    /// display.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robot: Vec<[f32; 3]>,
    /// What could be the target: the topic map's workspace, else the table's extent.
    #[serde(default)]
    pub workspace: Option<Workspace>,
    /// What perception had to assume (no table found: the workspace's floor taken for it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

/// Scene points an attempt's replay keeps for display ([`AttemptReplay::scene`]).
pub const SCENE_POINTS: usize = 1536;

/// Every n-th of `points`, at most `max` of them.
pub fn thin<T: Copy>(points: &[T], max: usize) -> Vec<T> {
    let n = points.len();
    if n <= max {
        return points.to_vec();
    }
    (0..max).map(|k| points[k * n / max]).collect()
}

/// A whole log's replay with one model.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Replay {
    pub model: String,
    pub model_sha256: String,
    pub log_fingerprint: String,
    pub settings_key: String,
    pub attempts: Vec<AttemptReplay>,
}

/// Where a log's replay cache lives.
pub fn cache_path(log: &Path) -> PathBuf {
    let mut name = log
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".graspcaps-cache.json");
    log.with_file_name(name)
}

/// What a cached replay depends on besides the model and the log. The version counts changes to
/// the pipeline itself (v2: grasps placed and judged on the observed scene; v3: without an
/// executed grasp, the best-scoring of the largest segments; v4: the scene around the segment;
/// v5: the fittest of the candidates predicted to hold, not the first, judged with the depth
/// frame's hidden space; v6: ranked as the annealing planner ranks, segments compared by the
/// judged score; v7: the best ranked also annealed, `refine` of them; v8: the sensor's table
/// cut, flying pixels out, holes bridged, a point budget, the robot's body out, targets in the
/// workspace; v9: the surfaces' fold threshold 0.04, not 0.02; v10: walls are no target; v11: seams judged
/// again over wider sides; v12: the judge takes a wall seen only as an edge straight down and a
/// surface curved across the pad as curved, and `pitched` of the network's grasps are also judged
/// pitched).
fn settings_key(s: &Settings, seed: u64) -> String {
    format!(
        "perm{}-tie{}-sigma{}-cand{}-judge{}-refine{}-pitched{}{}-seed{seed}-v12",
        s.permutations,
        s.max_tie_breaks,
        s.smoothing_sigma,
        s.max_candidates,
        s.judge,
        s.refine,
        s.pitched,
        // Voxel unnamed, as before the choice existed, so caches made then still hold; auto
        // names what it cuts piles with, so a cache made when that was convex is not reused.
        match s.segmentation {
            Segmentation::Voxel => "",
            Segmentation::Convex => "-segconvex",
            Segmentation::Surface => "-segsurface",
            Segmentation::Auto => "-segauto-surface",
        }
    )
}

/// What perception found in a depth frame: the candidate target objects' points, every point
/// standing on the table (for collisions), and the table.
pub struct Target {
    /// The segment nearest the executed grasp; without one, the [`CANDIDATE_SEGMENTS`] largest, largest
    /// first (the replay takes the one whose grasp scores best).
    pub candidates: Vec<Vec<[f32; 3]>>,
    /// The depth-frame pixel of each candidate's points, in the same order.
    pub candidate_pixels: Vec<Vec<(u32, u32)>>,
    /// Every how many pixels, in both directions, perception took a point.
    pub stride: u32,
    pub scene: Vec<[f32; 3]>,
    /// The points taken out as the robot's body.
    pub robot: Vec<[f32; 3]>,
    /// What could be a target.
    pub workspace: Option<Workspace>,
    /// What perception had to assume.
    pub warning: Option<String>,
    pub plane: cloud::Plane,
    /// Segments found above the table.
    pub segments: usize,
}

/// How much farther (metres) than the nearest a segment may lie from an executed grasp and still
/// be the one it took, when the camera sees it at the grasp's pixel.
pub const GRASP_TIE: f64 = 0.01;

/// Half-width (in the cloud's sampled pixels, every `stride`-th) of the window around an executed
/// grasp's pixel whose points say which segment the camera sees there: 3, 6 pixels of a 640x480
/// frame sampled every 2nd.
pub const GRASP_WINDOW: u32 = 3;

/// Which of `segments` (point indices into `points`, seen at `pixels`, every `stride`-th pixel) a
/// grasp at `position` (base frame; seen at `pixel`) went for: the nearest (by its nearest point) of those `reached`
/// (all when none is), and of those within [`GRASP_TIE`] of it, the one the camera sees at the
/// grasp's pixel: with the most points within [`GRASP_WINDOW`] of it, else the nearest to it on
/// the image. A grasp's centre lies inside its object, behind the surface the camera sees, and
/// may lie as near a neighbour that touches it (a wire whisk's centre, nearer a stray piece of
/// its own wires than the rest of it). `segments` is not empty.
pub fn grasped_segment(
    segments: &[Vec<usize>],
    points: &[[f32; 3]],
    pixels: &[(u32, u32)],
    stride: u32,
    position: [f64; 3],
    pixel: Option<(u32, u32)>,
    reached: impl Fn(&[usize]) -> bool,
) -> usize {
    let window = GRASP_WINDOW * stride.max(1);
    let d = |c: &[usize]| {
        c.iter()
            .map(|i| {
                let p = points[*i];
                (0..3)
                    .map(|a| (p[a] as f64 - position[a]).powi(2))
                    .sum::<f64>()
            })
            .fold(f64::MAX, f64::min)
            .sqrt()
    };
    let reach: Vec<bool> = segments.iter().map(|c| reached(c)).collect();
    let any = reach.contains(&true);
    let mut pool: Vec<(usize, f64)> = segments
        .iter()
        .enumerate()
        .filter(|(i, _)| !any || reach[*i])
        .map(|(i, c)| (i, d(c)))
        .collect();
    let nearest = pool.iter().map(|(_, d)| *d).fold(f64::MAX, f64::min);
    pool.retain(|(_, d)| *d <= nearest + GRASP_TIE);
    // Per segment: its points in the window around the grasp's pixel (more is better), then its
    // nearest point's squared distance on the image.
    let on_image = |i: usize| -> (std::cmp::Reverse<usize>, u64) {
        pixel.map_or((std::cmp::Reverse(0), 0), |(u, v)| {
            let offsets = segments[i].iter().map(|j| {
                let (pu, pv) = pixels[*j];
                (pu.abs_diff(u), pv.abs_diff(v))
            });
            let near = offsets
                .clone()
                .filter(|(du, dv)| *du <= window && *dv <= window)
                .count();
            let d2 = offsets
                .map(|(du, dv)| (du as u64).pow(2) + (dv as u64).pow(2))
                .min()
                .unwrap_or(u64::MAX);
            (std::cmp::Reverse(near), d2)
        })
    };
    pool.into_iter()
        .map(|(i, d)| (on_image(i), d, i))
        .min_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)))
        .map_or(0, |(_, _, i)| i)
}

/// Perception of one depth frame in its work cell ([`perception::perceive_in`]: the robot's
/// points out, the workspace), the objects on the table (`settings.segmentation`), and the
/// candidate targets: the one `executed` (the grasp the robot went for) took
/// ([`grasped_segment`]), among the segments in the workspace of any shape (all segments when
/// none is in it, or when the grasp itself lies outside it); else the largest
/// few that may be targets ([`perception::Perceived::may_be_target`]), leaving out those the
/// border of the frame's readings cuts unless every one is cut. An
/// error says what was missing: readings, the table, or an object big enough (in the workspace).
pub fn target(
    depth: &DepthImage,
    k: &Intrinsics,
    pose: &Isometry3<f64>,
    executed: Option<&ExecutedGrasp>,
    cell: &Cell,
    settings: &Settings,
    seed: u64,
) -> Result<Target, PerceptionError> {
    let seen = perception::perceive_in(depth, k, pose, seed, cell)?;
    let clusters = seen.objects(settings.segmentation)?;
    let chosen: Vec<&Vec<usize>> = match executed {
        Some(g) => {
            // The robot went for it: a segment of any shape (a board or a closed laptop
            // standing on edge is flat and upright as a bin's wall is).
            let inside = seen
                .workspace
                .as_ref()
                .is_none_or(|w| w.contains(g.position));
            let i = grasped_segment(
                &clusters,
                &seen.cloud.points,
                &seen.cloud.pixels,
                seen.cloud.stride,
                g.position,
                k.project(pose, g.position),
                |c| inside && seen.in_workspace(c),
            );
            vec![&clusters[i]]
        }
        None => {
            // Replay must guess: targets in the workspace and of a graspable shape, those the
            // border of the frame's readings cuts only when no other is.
            let mut inside: Vec<&Vec<usize>> =
                clusters.iter().filter(|c| seen.may_be_target(c)).collect();
            if inside.is_empty() {
                return Err(PerceptionError::NoObjectInWorkspace {
                    segments: clusters.len(),
                });
            }
            if inside.iter().any(|c| !seen.at_border(c)) {
                inside.retain(|c| !seen.at_border(c));
            }
            inside.into_iter().take(CANDIDATE_SEGMENTS).collect()
        }
    };
    Ok(Target {
        candidates: chosen.iter().map(|cl| seen.points(cl)).collect(),
        candidate_pixels: chosen
            .iter()
            .map(|cl| cl.iter().map(|i| seen.cloud.pixels[*i]).collect())
            .collect(),
        stride: seen.cloud.stride,
        scene: seen.points(&seen.above),
        robot: seen.points(&seen.robot),
        workspace: seen.workspace,
        warning: seen.warning.clone(),
        plane: seen.table,
        segments: clusters.len(),
    })
}

/// The work cell of attempt `a` of `log`: the topic map's workspace, the robot's links.
pub fn cell(log: &TrialLog, a: &Attempt) -> Cell {
    Cell {
        workspace: log.topics.workspace,
        robot: a.robot.clone(),
    }
}

/// Replays one attempt (`settings.segmentation` resolved for the attempt's scenario).
pub fn attempt(
    log: &TrialLog,
    a: &Attempt,
    model: &Model,
    settings: &Settings,
    seed: u64,
) -> AttemptReplay {
    attempt_on(log, a, a.executed_grasp.as_ref(), model, settings, seed).replay
}

/// An attempt's replay with the depth-frame pixels of the segment it classified.
#[derive(Debug, Clone, Default)]
pub struct Replayed {
    pub replay: AttemptReplay,
    /// The pixels of the classified segment's points (every [`Replayed::stride`]-th pixel of the
    /// frame has a point where it has a reading); empty when the attempt has no prediction.
    pub segment_pixels: Vec<(u32, u32)>,
    pub stride: u32,
}

/// `settings` with the segmentation resolved for attempt `a`'s scenario, as replay cuts its frame.
pub fn for_attempt(settings: &Settings, a: &Attempt) -> Settings {
    Settings {
        segmentation: settings.segmentation.for_scenario(a.scenario.as_deref()),
        ..*settings
    }
}

/// Replays attempt `a` as [`attempt`] does, but taking `executed` for the grasp the robot went
/// for (`None`: as a log without a grasp event, the best-scoring of the largest segments), and
/// keeps the classified segment's pixels.
pub fn attempt_on(
    log: &TrialLog,
    a: &Attempt,
    executed: Option<&ExecutedGrasp>,
    model: &Model,
    settings: &Settings,
    seed: u64,
) -> Replayed {
    let start = Instant::now();
    let settings = &for_attempt(settings, a);
    let mut out = AttemptReplay {
        attempt: a.attempt,
        ..Default::default()
    };
    let mut chosen = 0;
    let result = (|| -> Result<(grasp::Inference, Target), ReplayError> {
        let depth = log.depth_image(a)?;
        let k = a.intrinsics.as_ref().ok_or(ReplayError::NoCameraInfo)?;
        let pose = a.camera_pose.ok_or(ReplayError::NoCameraPose)?;
        let t = target(&depth, k, &pose, executed, &cell(log, a), settings, seed)?;
        let frame = log.topics.frames.base.clone();
        let view = DepthView::of_frame(depth, k, &pose);
        // Each candidate through the network with the same draws, one after the other (the
        // network runs on all cores itself), then their grasps chosen on all cores; the first
        // whose best grasp is predicted to hold with the highest judged score wins (one candidate
        // when the log says which object the robot went for).
        let mut predicted = Vec::with_capacity(t.candidates.len());
        for object in &t.candidates {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ a.attempt as u64);
            predicted.push(grasp::predict(
                model,
                object,
                Some(&t.plane),
                settings,
                &mut rng,
            )?);
        }
        let inferences: Vec<grasp::Inference> = {
            use rayon::prelude::*;
            t.candidates
                .par_iter()
                .zip(predicted)
                .map(|(object, p)| {
                    let observed = grasp::observed_scene(object, &t.scene, Some(&t.plane))
                        .with_view(view.clone())
                        .with_grip(log.topics.gripper.force_n as f32);
                    grasp::choose(model, p, observed, &pose, &frame, settings)
                })
                .collect()
        };
        let mut best: Option<grasp::Inference> = None;
        for (c, inf) in inferences.into_iter().enumerate() {
            let rank =
                |i: &grasp::Inference| i.grasp.as_ref().map(|g| (g.predicted_hold, g.judged_score));
            let better = best.as_ref().is_none_or(|b| match (rank(&inf), rank(b)) {
                (Some(x), Some(y)) => (x.0 && !y.0) || (x.0 == y.0 && x.1 > y.1),
                (Some(_), None) => true,
                _ => false,
            });
            if better {
                best = Some(inf);
                chosen = c;
            }
        }
        best.map(|b| (b, t)).ok_or(ReplayError::NoCandidate)
    })();
    let mut pixels = (Vec::new(), 0);
    match result {
        Ok((inf, mut t)) => {
            pixels = (std::mem::take(&mut t.candidate_pixels[chosen]), t.stride);
            out.scene = thin(&t.scene, SCENE_POINTS);
            out.scene_points = t.scene.len();
            out.segment_points = inf.points.len();
            out.segments = t.segments;
            out.robot = thin(&t.robot, SCENE_POINTS);
            out.workspace = t.workspace;
            out.warning = t.warning.clone();
            out.predicted_class = Some(inf.predicted_class);
            out.votes = inf.votes;
            out.grasp = inf.grasp;
            out.problem = inf.no_grasp;
            out.points = inf.points;
            out.fitness = inf.fitness;
        }
        Err(e) => out.problem = Some(e.to_string()),
    }
    out.ms = start.elapsed().as_secs_f64() * 1e3;
    Replayed {
        replay: out,
        segment_pixels: pixels.0,
        stride: pixels.1,
    }
}

/// How many replays (models and settings) a log's cache keeps.
pub const CACHE_ENTRIES: usize = 4;

/// The cache file: the latest replays of one log, newest last.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct CacheFile {
    pub replays: Vec<Replay>,
}

/// Parses a cache file's text (a damaged cache is only a cache: callers start afresh).
pub fn parse_cache(text: &str) -> Result<CacheFile, serde_json::Error> {
    serde_json::from_str(text)
}

fn read_cache(log: &Path) -> CacheFile {
    std::fs::read_to_string(cache_path(log))
        .ok()
        .and_then(|t| parse_cache(&t).ok())
        .unwrap_or_default()
}

/// Loads a cached replay when it matches the log, model and settings.
pub fn cached(log: &TrialLog, model: &Model, settings: &Settings, seed: u64) -> Option<Replay> {
    let key = settings_key(settings, seed);
    read_cache(log.path()).replays.into_iter().find(|r| {
        r.model_sha256 == model.sha256
            && r.log_fingerprint == log.fingerprint
            && r.settings_key == key
    })
}

/// Writes a log's replay cache (replacing an older replay with the same model and settings, and
/// dropping replays of another recording). A cache that cannot be written is not an error (the
/// log's folder may be read-only); the replay is returned either way.
pub fn store(
    log: &TrialLog,
    model: &Model,
    settings: &Settings,
    seed: u64,
    attempts: Vec<AttemptReplay>,
) -> Replay {
    let r = Replay {
        model: model.path().display().to_string(),
        model_sha256: model.sha256.clone(),
        log_fingerprint: log.fingerprint.clone(),
        settings_key: settings_key(settings, seed),
        attempts,
    };
    let mut file = read_cache(log.path());
    file.replays.retain(|o| {
        o.log_fingerprint == r.log_fingerprint
            && !(o.model_sha256 == r.model_sha256 && o.settings_key == r.settings_key)
    });
    file.replays.push(r);
    let excess = file.replays.len().saturating_sub(CACHE_ENTRIES);
    file.replays.drain(..excess);
    if let Ok(text) = serde_json::to_string(&file) {
        let path = cache_path(log.path());
        let tmp = path.with_extension("json.tmp");
        if std::fs::write(&tmp, text).is_ok() {
            let _ = std::fs::rename(&tmp, &path);
        }
    }
    file.replays.pop().expect("just pushed")
}

/// Replays every attempt (or takes the cache), calling `progress(done, total)` as it goes, and
/// writes the cache.
pub fn replay(
    log: &TrialLog,
    model: &Model,
    settings: &Settings,
    seed: u64,
    use_cache: bool,
    progress: &mut dyn FnMut(usize, usize),
) -> Replay {
    if use_cache && let Some(r) = cached(log, model, settings, seed) {
        progress(r.attempts.len(), r.attempts.len());
        return r;
    }
    let total = log.attempts.len();
    let mut attempts = Vec::with_capacity(total);
    for (i, a) in log.attempts.iter().enumerate() {
        attempts.push(attempt(log, a, model, settings, seed));
        progress(i + 1, total);
    }
    store(log, model, settings, seed, attempts)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: u32 = 64;
    const H: u32 = 48;

    fn k() -> Intrinsics {
        Intrinsics {
            width: W,
            height: H,
            fx: 600.0,
            fy: 600.0,
            cx: 31.5,
            cy: 23.5,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            frame_id: "camera".into(),
        }
    }

    /// A camera 0.8 m above the table looking straight down (optical z is world -z).
    fn pose() -> Isometry3<f64> {
        Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.8),
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            ),
        )
    }

    fn frame(depth: impl Fn(u32, u32) -> f32) -> DepthImage {
        DepthImage {
            width: W,
            height: H,
            frame_id: "camera".into(),
            stamp_ns: 0,
            depth_m: (0..W * H).map(|i| depth(i % W, i / W)).collect(),
        }
    }

    /// Two boxes on the table: one right of the image's centre, one to the left (-x in the base
    /// frame: the camera looks straight down, so u grows with x), their tops at 0.7 m.
    fn two_boxes() -> DepthImage {
        frame(|u, v| {
            if ((36..52).contains(&u) || (6..22).contains(&u)) && (16..32).contains(&v) {
                0.7
            } else {
                0.8
            }
        })
    }

    fn problem(d: &DepthImage) -> String {
        match target(
            d,
            &k(),
            &pose(),
            None,
            &Cell::default(),
            &Settings::default(),
            1,
        ) {
            Ok(t) => panic!("found {} candidate objects", t.candidates.len()),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_box_on_the_table_is_the_target() {
        let d = frame(|u, v| {
            if (20..40).contains(&u) && (16..32).contains(&v) {
                0.7
            } else {
                0.8
            }
        });
        let t = target(
            &d,
            &k(),
            &pose(),
            None,
            &Cell::default(),
            &Settings::default(),
            1,
        )
        .unwrap();
        assert_eq!(t.candidates.len(), 1);
        assert_eq!(t.candidates[0].len(), 10 * 8);
        assert!(t.candidates[0].iter().all(|p| (p[2] - 0.1).abs() < 1e-4));
    }

    #[test]
    fn bad_frames_say_what_is_missing() {
        assert!(problem(&frame(|_, _| f32::NAN)).contains("no valid readings"));
        // The table only, seen through a frame that is 95% holes.
        let e = problem(&frame(|u, v| {
            if (u * 7 + v * 13) % 20 == 0 {
                0.8
            } else {
                f32::NAN
            }
        }));
        assert!(e.contains("% of the frame has no reading"), "{e}");
        // No table: a wall, the frame tilted 60 degrees from horizontal.
        let e = problem(&frame(|u, _| 0.5 + 0.03 * u as f32));
        assert!(e.starts_with("no table plane found"), "{e}");
        // Three points stand on the table, too few for an object.
        let e = problem(&frame(|u, v| {
            if v == 24 && [10, 30, 50].contains(&u) {
                0.7
            } else {
                0.8
            }
        }));
        assert!(
            e.contains("no object above the table: 3 points stand on it"),
            "{e}"
        );
        assert!(e.contains("largest piece has 1"), "{e}");
    }

    #[test]
    fn an_executed_grasp_picks_its_object_at_the_frame_border_a_guess_does_not() {
        // A box in the middle and one the frame's left border cuts.
        let d = frame(|u, v| {
            if ((30..46).contains(&u) || u < 12) && (16..32).contains(&v) {
                0.7
            } else {
                0.8
            }
        });
        let at = |executed: Option<&ExecutedGrasp>| {
            target(
                &d,
                &k(),
                &pose(),
                executed,
                &Cell::default(),
                &Settings::default(),
                1,
            )
            .unwrap()
        };
        let guessed = at(None);
        assert_eq!(guessed.candidates.len(), 1);
        let xs = |c: &[[f32; 3]]| {
            c.iter()
                .map(|p| p[0])
                .fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)))
        };
        let (middle_min, _) = xs(&guessed.candidates[0]);
        assert!(middle_min > -0.01, "{middle_min}");
        // The robot went for the border's box: that is the target.
        let left = guessed.scene.iter().map(|p| p[0]).fold(f32::MAX, f32::min);
        let grasp = ExecutedGrasp {
            frame: "base_link".into(),
            position: [left as f64 + 0.005, 0.0, 0.1],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            width: 0.05,
        };
        let executed = at(Some(&grasp));
        assert_eq!(executed.candidates.len(), 1);
        assert!(
            executed.candidates[0].iter().all(|p| p[0] < 0.0),
            "{:?}",
            executed.candidates[0][0]
        );
    }

    #[test]
    fn the_robot_is_taken_out_and_the_workspace_bounds_the_target() {
        use crate::log::{RobotLink, rig::topics::Workspace};
        let d = two_boxes();
        let at = |cell: &Cell| target(&d, &k(), &pose(), None, cell, &Settings::default(), 1);
        let both = at(&Cell::default()).unwrap();
        assert_eq!(both.candidates.len(), 2);
        assert!(both.robot.is_empty());
        // A link of the robot over the left box: its points are the robot's, not a target.
        let left_x = both
            .candidates
            .iter()
            .map(|c| c[0][0])
            .fold(f32::MAX, f32::min) as f64;
        let link = RobotLink {
            name: "wrist".into(),
            position: [left_x, 0.0, 0.1],
            parent: None,
            radius: 0.03,
        };
        let t = at(&Cell {
            robot: vec![link],
            ..Default::default()
        })
        .unwrap();
        assert_eq!(t.candidates.len(), 1);
        assert!(!t.robot.is_empty());
        assert!(t.candidates[0].iter().all(|p| p[0] > 0.0));
        // A workspace around the right box only.
        let w = Workspace {
            min: [0.0, -0.2, -0.01],
            max: [0.2, 0.2, 0.3],
        };
        let t = at(&Cell {
            workspace: Some(w),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(t.candidates.len(), 1);
        assert_eq!(t.workspace, Some(w));
        // A workspace with nothing in it.
        let empty = Workspace {
            min: [2.0, 2.0, 0.0],
            max: [3.0, 3.0, 0.3],
        };
        let e = at(&Cell {
            workspace: Some(empty),
            ..Default::default()
        })
        .err()
        .unwrap()
        .to_string();
        assert!(
            e.starts_with("no object in the workspace: 2 segments"),
            "{e}"
        );
    }

    #[test]
    fn a_grasp_outside_the_workspace_takes_its_object_one_inside_keeps_to_it() {
        use crate::log::rig::topics::Workspace;
        // A workspace around the right box only.
        let d = two_boxes();
        let cell = Cell {
            workspace: Some(Workspace {
                min: [-0.005, -0.2, -0.01],
                max: [0.2, 0.2, 0.3],
            }),
            ..Default::default()
        };
        let grasp_at = |x: f64| ExecutedGrasp {
            frame: "base_link".into(),
            position: [x, 0.0, 0.08],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            width: 0.05,
        };
        let at = |g: &ExecutedGrasp| {
            target(&d, &k(), &pose(), Some(g), &cell, &Settings::default(), 1).unwrap()
        };
        // The boxes' tops span x = -0.030..-0.012 and 0.005..0.023 (u = 6..21 and 36..51 at
        // 0.7 m); each grasp 2 cm below the top.
        let left = at(&grasp_at(-0.02));
        assert_eq!(left.candidates.len(), 1);
        assert!(left.candidates[0].iter().all(|p| p[0] < 0.0));
        let right = at(&grasp_at(0.014));
        assert!(right.candidates[0].iter().all(|p| p[0] > 0.0));
        // Inside the workspace, nearer the left box than the right: the right box, the only
        // one in the workspace.
        let inside = at(&grasp_at(-0.004));
        assert!(inside.candidates[0].iter().all(|p| p[0] > 0.0));
    }

    #[test]
    fn a_grasp_between_two_objects_takes_the_one_seen_at_its_pixel() {
        // Two segments side by side on a grid of pixels: A at u < 10 (x up to 18 mm), B at
        // u >= 10 (from 20 mm).
        let mut points = Vec::new();
        let mut pixels = Vec::new();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for u in 0..20u32 {
            for v in 0..10u32 {
                let x = u as f32 * 0.002;
                (if u < 10 { &mut a } else { &mut b }).push(points.len());
                points.push([x, v as f32 * 0.002, 0.05]);
                pixels.push((u, v));
            }
        }
        let segments = vec![a, b];
        // The grasp 3 cm below the seam, a little nearer B; the camera sees A at its pixel.
        let position = [0.0205, 0.009, 0.02];
        let pick = |pixel, reached: &dyn Fn(&[usize]) -> bool| {
            grasped_segment(&segments, &points, &pixels, 1, position, pixel, reached)
        };
        let all = |_: &[usize]| true;
        assert_eq!(pick(None, &all), 1, "without a pixel: the nearest");
        assert_eq!(pick(Some((5, 5)), &all), 0, "A at the grasp's pixel");
        assert_eq!(pick(Some((15, 5)), &all), 1);
        // Off the image's segments: the nearer on the image.
        assert_eq!(pick(Some((2, 40)), &all), 0);
        // A out of reach: B, whatever the pixel; nothing reached: both in the running.
        assert_eq!(pick(Some((5, 5)), &|c: &[usize]| c[0] != 0), 1);
        assert_eq!(pick(Some((5, 5)), &|_: &[usize]| false), 0);
        // Farther than GRASP_TIE beyond the nearest: not in the running.
        let far = [0.019 + 0.013, 0.009, 0.05];
        let d = grasped_segment(&segments, &points, &pixels, 1, far, Some((5, 5)), all);
        assert_eq!(d, 1);
    }

    #[test]
    fn without_a_table_the_workspace_floor_is_taken_and_said() {
        use crate::log::rig::topics::Workspace;
        // A slope 60 degrees from level, no table; a workspace whose floor is below it all.
        let wall = frame(|u, _| 0.6 + 0.002 * u as f32);
        let w = Workspace {
            min: [-1.0, -1.0, -2.0],
            max: [1.0, 1.0, 1.0],
        };
        let cell = Cell {
            workspace: Some(w),
            ..Default::default()
        };
        let t = target(&wall, &k(), &pose(), None, &cell, &Settings::default(), 1).unwrap();
        let why = t.warning.unwrap();
        assert!(
            why.starts_with("no table plane found") && why.contains("workspace's floor"),
            "{why}"
        );
    }
}
