//! From network outputs to one executable grasp (paper section 5): several permutations of the
//! object cloud, a majority vote on the class (more permutations drawn on a tie), the fitness
//! (quality) smoothed over each point's neighbourhood with a Gaussian, then every point's grasp
//! placed and judged with the gripper model on the scene cloud ([`observed`]) and, of those
//! predicted to pass the execution test, the one the annealing planner would rank first
//! ([`planner::ranking`]; the best smoothed also judged pitched, the best few annealed on the
//! scene) put back in metres in the base and camera frames ([`select`]).
//!
//! Submodules: [`gripper`] (the gripper's geometry, the grasp, the pads' friction),
//! [`observed`] (grasps on the observed scene: placement and the predicted execution test),
//! [`candidates`] and [`annealing`] (grasp synthesis on a cloud) and [`planner`] (the
//! [`planner::Planner`] trait, what a planner is shown, the network as planner and the annealing
//! planner without a network).

pub mod annealing;
pub mod bounded;
pub mod candidates;
pub mod gripper;
pub mod observed;
pub mod planner;
pub mod wrench;

use nalgebra::{Isometry3, Point3};
use parry3d::math::Rotation;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::{
    geom,
    model::{Model, ModelError, Prediction},
    perception::{PerceptionError, Segmentation, cloud::Plane, prepare},
};
use gripper::Gripper;

/// Why the network gave no prediction for an object cloud.
#[derive(Debug, thiserror::Error)]
pub enum GraspError {
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// Segments of a frame the target is chosen among when nothing says which object to grasp (a
/// replay without an executed grasp, the simulator's pile planner): the largest.
pub const CANDIDATE_SEGMENTS: usize = 3;

/// Selection settings.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Permutations of 1024 points fed to the network.
    pub permutations: usize,
    /// Extra permutations drawn, one at a time, while the vote is tied.
    pub max_tie_breaks: usize,
    /// Gaussian smoothing radius (sigma, metres).
    pub smoothing_sigma: f32,
    /// Candidate points tried, best smoothed quality first (the default, 1024, is every point of
    /// one permutation: the network's grasps on the whole object are judged).
    pub max_candidates: usize,
    /// Take the candidate the observed-scene judge ranks first among those predicted to hold
    /// ([`select`]); otherwise the first that can be placed (the paper's choice: the best point
    /// that does not collide).
    pub judge: bool,
    /// How many of the best ranked grasps are also annealed on the observed scene
    /// ([`annealing::anneal`], as the annealing planner refines its fittest; [`select`]).
    pub refine: usize,
    /// How many of the best smoothed points also have their grasp judged pitched, its closing
    /// axis raised by each of [`planner::PITCHES`] (as the annealing planner's candidates are:
    /// a bowl's flared wall holds only when pinched square to it; [`select`]).
    pub pitched: usize,
    /// How replay splits what stands on the table into objects.
    pub segmentation: Segmentation,
}

/// The stream [`select`] anneals from.
const REFINE_SEED: u64 = 7;

impl Default for Settings {
    fn default() -> Self {
        Settings {
            permutations: 8,
            max_tie_breaks: 8,
            smoothing_sigma: 0.01,
            max_candidates: 1024,
            judge: true,
            refine: 4,
            pitched: 64,
            segmentation: Segmentation::default(),
        }
    }
}

/// The chosen grasp.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ChosenGrasp {
    /// Gripper origin in the base frame (metres).
    pub position: [f64; 3],
    pub orientation_xyzw: [f64; 4],
    /// Gripper origin in the camera optical frame.
    pub position_camera: [f64; 3],
    pub width: f64,
    /// Smoothed quality at the grasp point.
    pub quality: f64,
    pub frame: String,
    /// The chosen point's rank by smoothed quality (0 = the best): the points before it could
    /// not be placed or (with [`Settings::judge`]) were predicted to fail or judged less fit.
    pub fallback_rank: usize,
    /// Predicted to pass the execution test on the observed scene.
    #[serde(default)]
    pub predicted_hold: bool,
    /// The observed-scene judge's score of it ([`observed::Judged::score`], clamped to 0..1:
    /// its margin inside the friction cone), what a planner compares segments by.
    #[serde(default)]
    pub judged_score: f64,
}

/// What inference gave for one object.
#[derive(Debug, Clone, Serialize)]
pub struct Inference {
    pub predicted_class: String,
    /// Votes per class name.
    pub votes: Vec<(String, u32)>,
    /// The object points the network saw (base frame) and their smoothed fitness.
    #[serde(skip)]
    pub points: Vec<[f32; 3]>,
    #[serde(skip)]
    pub fitness: Vec<f32>,
    pub grasp: Option<ChosenGrasp>,
    /// The object point the grasp was chosen at (base frame).
    #[serde(skip)]
    pub grasp_point: Option<[f32; 3]>,
    /// Why there is no grasp, when there is none.
    pub no_grasp: Option<String>,
}

/// Gaussian smoothing of per-point values over neighbours within 3 sigma, on all cores. Each
/// point looks only at the points of the grid cells (a little over 1.5 sigma on an edge) within
/// 3 sigma of its own, and sums those within 3 sigma in the order of `points`: the same sums, bit
/// for bit, as over every point ([`smooth_every`]), which a cloud too wide for the grid (or one
/// with a NaN) gets.
pub fn smooth(points: &[[f32; 3]], values: &[f32], sigma: f32) -> Vec<f32> {
    use rayon::prelude::*;
    const MAX_CELLS: usize = 1 << 22;
    let r = 3.0 * sigma;
    // Two cells either side reach 3 sigma, with room for the rounding of a point's cell.
    let edge = r / 2.0 * (1.0 + 1e-4);
    let finite = points.iter().flatten().all(|x| x.is_finite());
    if !(edge.is_finite() && edge > 0.0 && finite) || points.len() < 64 {
        return smooth_every(points, values, sigma);
    }
    let (lo, hi) = geom::bounds(points.iter().map(|p| geom::vector(*p)));
    let dims = [0, 1, 2].map(|a| ((hi[a] - lo[a]) / edge).floor() + 1.0);
    if dims.iter().product::<f32>() > MAX_CELLS as f32 {
        return smooth_every(points, values, sigma);
    }
    let dims = dims.map(|d| d as usize);
    let cell =
        |p: &[f32; 3]| [0, 1, 2].map(|a| (((p[a] - lo[a]) / edge) as usize).min(dims[a] - 1));
    let index = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
    // The points of each cell, in the order of `points`.
    let keys: Vec<Option<usize>> = points.iter().map(|p| Some(index(cell(p)))).collect();
    let (start, members) = observed::bucket(&keys, dims[0] * dims[1] * dims[2]);
    points
        .par_iter()
        .map_init(
            || vec![0u64; points.len().div_ceil(64)],
            |near: &mut Vec<u64>, p| {
                // The points within 3 sigma as bits, read back in the order of `points`.
                let c = cell(p);
                let span = |a: usize| c[a].saturating_sub(2)..=(c[a] + 2).min(dims[a] - 1);
                let (from, to) = (*span(0).start(), *span(0).end());
                for z in span(2) {
                    for y in span(1) {
                        let row = index([0, y, z]);
                        let ids =
                            &members[start[row + from] as usize..start[row + to + 1] as usize];
                        for &j in ids {
                            if distance2(p, &points[j as usize]) <= r * r {
                                near[j as usize / 64] |= 1 << (j % 64);
                            }
                        }
                    }
                }
                let within = observed::drain_marked(near);
                weighted(within.map(|j| (distance2(p, &points[j]), values[j])), sigma)
            },
        )
        .collect()
}

/// [`smooth`] over every pair of points.
pub fn smooth_every(points: &[[f32; 3]], values: &[f32], sigma: f32) -> Vec<f32> {
    let r2 = (3.0 * sigma).powi(2);
    points
        .iter()
        .map(|p| {
            let near = points
                .iter()
                .zip(values)
                .map(|(q, v)| (distance2(p, q), *v));
            weighted(near.filter(|(d2, _)| *d2 <= r2), sigma)
        })
        .collect()
}

fn distance2(p: &[f32; 3], q: &[f32; 3]) -> f32 {
    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
}

/// The Gaussian-weighted mean of the values of `near`, each `(squared distance, value)`, in
/// their order (0: none).
fn weighted(near: impl Iterator<Item = (f32, f32)>, sigma: f32) -> f32 {
    let inv = 1.0 / (2.0 * sigma * sigma);
    let (mut num, mut den) = (0.0f32, 0.0f32);
    for (d2, v) in near {
        let w = (-d2 * inv).exp();
        num += w * v;
        den += w;
    }
    if den > 0.0 { num / den } else { 0.0 }
}

/// Majority vote; `None` on a tie for the top.
pub fn vote(predictions: &[Prediction], classes: usize) -> (Vec<u32>, Option<usize>) {
    let mut votes = vec![0u32; classes];
    for p in predictions {
        votes[p.class().min(classes - 1)] += 1;
    }
    let top = *votes.iter().max().unwrap_or(&0);
    let winners: Vec<usize> = (0..classes).filter(|c| votes[*c] == top).collect();
    (votes.clone(), (winners.len() == 1).then(|| winners[0]))
}

/// What the network said of one object, before a grasp is chosen: the voted class and, per
/// object point it saw, the smoothed quality and the grasp of the permutation that rated the
/// point highest.
#[derive(Debug, Clone)]
pub struct Predicted {
    /// Index of the winning class.
    pub winner: usize,
    pub votes: Vec<u32>,
    /// The object points the network saw (a subset of the input, in its order).
    pub points: Vec<[f32; 3]>,
    /// Smoothed quality per point.
    pub fitness: Vec<f32>,
    /// Per point: quaternion `[x, y, z, w]` and opening (metres).
    pub grasps: Vec<([f32; 4], f32)>,
}

/// Runs the network on permutations of an object cloud (metres, base frame): vote, then the
/// per-point quality over the winning permutations, smoothed. A model that takes the segment
/// geometry gets each permutation's, its heights above `table` (`None`: the base frame's z = 0).
pub fn predict(
    model: &Model,
    object: &[[f32; 3]],
    table: Option<&Plane>,
    settings: &Settings,
    rng: &mut impl Rng,
) -> Result<Predicted, GraspError> {
    let classes = model.meta.classes.len();
    let mut prepared = Vec::new();
    for _ in 0..settings.permutations.max(1) {
        prepared.push(prepare::prepare(object, rng)?);
    }
    let run = |p: &[prepare::Prepared]| -> Result<Vec<Prediction>, ModelError> {
        let clouds: Vec<Vec<[f32; 3]>> = p.iter().map(|x| x.points.clone()).collect();
        let geometry: Option<Vec<crate::model::Geometry>> = model
            .geometry
            .then(|| p.iter().map(|x| prepare::geometry(x, table)).collect());
        model.run_with(&clouds, geometry.as_deref())
    };
    let mut predictions = run(&prepared)?;
    let (mut votes, mut winner) = vote(&predictions, classes);
    let mut extra = 0;
    while winner.is_none() && extra < settings.max_tie_breaks {
        let p = prepare::prepare(object, rng)?;
        predictions.extend(run(std::slice::from_ref(&p))?);
        prepared.push(p);
        (votes, winner) = vote(&predictions, classes);
        extra += 1;
    }
    // Still tied: the highest summed score among the tied classes.
    let winner = winner.unwrap_or_else(|| {
        let top = *votes.iter().max().unwrap_or(&0);
        (0..classes)
            .filter(|c| votes[*c] == top)
            .max_by(|a, b| {
                let s = |c: usize| predictions.iter().map(|p| p.scores[c]).sum::<f32>();
                s(*a).total_cmp(&s(*b))
            })
            .unwrap_or(0)
    });
    // Per source point: the mean quality over the winning permutations, and the grasp of the one
    // that rated it highest.
    let mut sum = vec![0.0f32; object.len()];
    let mut count = vec![0u32; object.len()];
    let mut best: Vec<Option<(f32, [f32; 4], f32)>> = vec![None; object.len()];
    for (prep, pred) in prepared
        .iter()
        .zip(&predictions)
        .filter(|(_, p)| p.class() == winner)
    {
        for (i, &src) in prep.source.iter().enumerate() {
            let q = pred.quality[i];
            sum[src] += q;
            count[src] += 1;
            if best[src].is_none_or(|b| q > b.0) {
                best[src] = Some((q, pred.quaternion[i], pred.width[i]));
            }
        }
    }
    let seen: Vec<usize> = (0..object.len()).filter(|i| count[*i] > 0).collect();
    let points: Vec<[f32; 3]> = seen.iter().map(|i| object[*i]).collect();
    let raw: Vec<f32> = seen.iter().map(|i| sum[*i] / count[*i] as f32).collect();
    let fitness = smooth(&points, &raw, settings.smoothing_sigma);
    let grasps = seen
        .iter()
        .map(|i| best[*i].map_or(([0.0, 0.0, 0.0, 1.0], 0.0), |(_, q, w)| (q, w)))
        .collect();
    Ok(Predicted {
        winner,
        votes,
        points,
        fitness,
        grasps,
    })
}

/// A grasp chosen from a [`Predicted`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Selected {
    /// Its point's rank by smoothed quality (0 = the best).
    pub rank: usize,
    /// Index into [`Predicted::points`].
    pub point: usize,
    pub rotation: Rotation,
    pub judged: observed::Judged,
}

/// Chooses a grasp: the points by smoothed quality, best first (at most
/// [`Settings::max_candidates`]), each point's grasp placed and judged on `observed`; of those
/// predicted to hold with a positive fitness ([`observed::fitness`]: the margin inside the
/// friction cone, the centring, less the share of the fingers in space hidden from the camera
/// where `observed` knows its depth view), the one the annealing planner would rank first
/// ([`planner::ranking`]: how often its small perturbations still hold, plus half its fitness;
/// with [`Settings::judge`]); the grasps of the [`Settings::pitched`] best smoothed points are
/// also judged with their closing axis pitched ([`planner::PITCHES`]), and the
/// [`Settings::refine`] best ranked are also annealed (rotation and opening, the surface point
/// kept) and an annealed grasp that ranks higher is taken instead. Else the first that could be
/// placed.
pub fn select(
    predicted: &Predicted,
    observed: &observed::Observed,
    settings: &Settings,
) -> Option<Selected> {
    use rayon::prelude::*;
    let g = &observed.gripper;
    let mut order: Vec<usize> = (0..predicted.points.len()).collect();
    order.sort_by(|a, b| predicted.fitness[*b].total_cmp(&predicted.fitness[*a]));
    order.truncate(settings.max_candidates);
    let at = |k: usize| geom::vector(predicted.points[k]);
    // A candidate placed at its free depths and judged short of weighing: where it could land,
    // and the most its fitness can be.
    let width = |rank: usize| {
        predicted.grasps[order[rank]]
            .1
            .clamp(g.min_opening, g.max_opening)
    };
    let unweigh = |(rank, rotation): (usize, Rotation)| {
        let depths = observed.unweighed_depths(
            at(order[rank]),
            rotation,
            width(rank),
            observed::DEPTH_SEARCH,
        );
        (!depths.is_empty()).then_some((rank, rotation, depths))
    };
    let network = |rank: usize| (rank, geom::rotation(predicted.grasps[order[rank]].0));
    let finish = |rank: usize, rotation: Rotation, depths: &[observed::Unweighed]| {
        observed.best_of(depths).map(|judged| Selected {
            rank,
            point: order[rank],
            rotation,
            judged,
        })
    };
    let finish_tried = |(rank, rotation, depths): (usize, Rotation, Vec<observed::Unweighed>)| {
        finish(rank, rotation, &depths)
    };
    if !settings.judge {
        return (0..order.len()).find_map(|rank| finish_tried(unweigh(network(rank))?));
    }
    // Every candidate as the network gave it, then the best smoothed pitched, each judged on
    // all cores, in that order (ties go to the earlier).
    let max_upward = annealing::Params::default().max_upward;
    let tries: Vec<(usize, Rotation)> = (0..order.len())
        .map(network)
        .chain((0..order.len().min(settings.pitched)).flat_map(|rank| {
            let (_, r) = network(rank);
            let pitches = planner::PITCHES.into_iter().filter(|p| *p != 0.0);
            candidates::pitched_within_reach(r, pitches, max_upward).map(move |r| (rank, r))
        }))
        .collect();
    // Judged short of the hidden-space test where no depth can be fit: those never rank
    // (their bound below is the least), and the first is judged in full if it is the fallback.
    let unweighed: Vec<(usize, Rotation, Vec<observed::Unweighed>, bool)> = tries
        .into_par_iter()
        .filter_map(|(rank, rotation)| {
            let (depths, fit) = observed.unweighed_depths_if_fit(
                at(order[rank]),
                rotation,
                width(rank),
                observed::DEPTH_SEARCH,
            );
            (!depths.is_empty()).then_some((rank, rotation, depths, fit))
        })
        .collect();
    // A grasp's rank when it is predicted to hold with a positive fitness.
    let ranking = |s: &Selected| {
        (s.judged.pass && observed::fitness(&s.judged) > 0.0).then(|| {
            let planned = planner::Planned {
                point: at(s.point),
                rotation: s.rotation,
                judged: s.judged,
            };
            planner::ranking(observed, observed.target(), &planned)
        })
    };
    // The best ranked, as a stable sort of all by rank (best first, ties to the better smoothed
    // quality) would order them, so the choice does not depend on the threads; weighed and
    // ranked only where the fitness before weighing leaves a chance ([`bounded::top_k`]: the
    // robustness is at most 1, weighing only lowers the fitness).
    let bounds: Vec<f32> = unweighed
        .iter()
        .map(|(_, _, depths, _)| {
            let most = depths
                .iter()
                .map(|u| observed::fitness(&u.judged))
                .fold(f32::MIN, f32::max);
            if most > 0.0 {
                1.0 + 0.5 * most
            } else {
                f32::MIN
            }
        })
        .collect();
    let chunk = 2 * rayon::current_num_threads();
    let pool: Vec<(f32, Selected)> = bounded::top_k(&bounds, settings.refine.max(1), chunk, |i| {
        if bounds[i] == f32::MIN {
            return None;
        }
        let (rank, rotation, depths, _) = &unweighed[i];
        let s = finish(*rank, *rotation, depths)?;
        ranking(&s).map(|r| (r, s))
    })
    .into_iter()
    .map(|(_, r, s)| (r, s))
    .collect();
    let mut fittest = pool.first().copied();
    // The best ranked also annealed on the observed scene, as the annealing planner refines its
    // fittest; from a fixed stream, so the choice is a function of its inputs.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(REFINE_SEED);
    // One chain at a time, so its depths are weighed on all cores.
    let params = annealing::Params {
        at_once: rayon::current_num_threads(),
        ..annealing::Params::default()
    };
    for (_, s) in pool.iter().take(settings.refine) {
        let annealed = annealing::anneal(
            observed,
            at(s.point),
            s.rotation,
            s.judged.width,
            &params,
            &mut rng,
        );
        let Some((rotation, judged)) = annealed else {
            continue;
        };
        let refined = Selected {
            rotation,
            judged,
            ..*s
        };
        if let Some(r) = ranking(&refined)
            && fittest.as_ref().is_none_or(|(best, _)| r > *best)
        {
            fittest = Some((r, refined));
        }
    }
    fittest.map(|(_, s)| s).or_else(|| {
        let (rank, rotation, _, _) = unweighed.first()?;
        finish_tried(unweigh((*rank, *rotation))?)
    })
}

/// Voxel size the scene's points are thinned to as obstacles (metres).
pub const OBSTACLE_VOXEL: f32 = 0.004;

/// The observed scene grasps are judged on: the target's points, the scene points on an
/// [`OBSTACLE_VOXEL`] grid, and the table.
pub fn observed_scene(
    target: &[[f32; 3]],
    scene: &[[f32; 3]],
    table: Option<&Plane>,
) -> observed::Observed {
    observed::Observed::new(
        Gripper::default(),
        geom::vectors(target),
        geom::vectors(&voxel_subsample(scene, OBSTACLE_VOXEL)),
        table.copied(),
    )
}

/// Runs the model on an object cloud (`object`, base frame) and chooses a grasp ([`predict`], then
/// [`select`]), judged on `observed` (the scene as seen, [`observed_scene`], knowing its depth view
/// where there is one; taken, so that its target can be weighed as the class the network names
/// without a copy of the scene). `camera_pose` puts the grasp in the camera frame too; `frame` names the base.
pub fn infer_on(
    model: &Model,
    object: &[[f32; 3]],
    observed: observed::Observed,
    camera_pose: &Isometry3<f64>,
    frame: &str,
    settings: &Settings,
    rng: &mut impl Rng,
) -> Result<Inference, GraspError> {
    let predicted = predict(model, object, observed.table.as_ref(), settings, rng)?;
    Ok(choose(
        model,
        predicted,
        observed,
        camera_pose,
        frame,
        settings,
    ))
}

/// [`infer_on`] after the network: the grasp chosen from what it said ([`select`]) on `observed`,
/// and the whole answer. Apart from [`predict`] so that callers may choose for several objects on
/// all cores while the network (which runs on all cores itself) runs one at a time.
pub fn choose(
    model: &Model,
    predicted: Predicted,
    observed: observed::Observed,
    camera_pose: &Isometry3<f64>,
    frame: &str,
    settings: &Settings,
) -> Inference {
    // The target weighed as the class the network named (its bulk density).
    let observed = match model.meta.classes.get(predicted.winner) {
        Some(class) => observed.weighed_as(class),
        None => observed,
    };
    let selected = select(&predicted, &observed, settings);
    let grasp = selected.map(|s| {
        let position = geom::array_f64(s.judged.pose.translation);
        let cam = camera_pose.inverse() * Point3::from(position);
        ChosenGrasp {
            position,
            orientation_xyzw: geom::xyzw_f64(s.rotation),
            position_camera: [cam.x, cam.y, cam.z],
            width: s.judged.width as f64,
            quality: predicted.fitness[s.point] as f64,
            frame: frame.to_string(),
            fallback_rank: s.rank,
            predicted_hold: s.judged.pass,
            judged_score: s.judged.score.clamp(0.0, 1.0) as f64,
        }
    });
    let no_grasp = grasp.is_none().then(|| {
        format!(
            "the {} best points cannot be placed clear of the scene",
            predicted.points.len().min(settings.max_candidates)
        )
    });
    let classes = &model.meta.classes;
    Inference {
        predicted_class: classes.get(predicted.winner).cloned().unwrap_or_default(),
        votes: classes.iter().cloned().zip(predicted.votes).collect(),
        grasp_point: selected.map(|s| predicted.points[s.point]),
        points: predicted.points,
        fitness: predicted.fitness,
        grasp,
        no_grasp,
    }
}

/// One point per occupied voxel (the first seen).
pub fn voxel_subsample(points: &[[f32; 3]], voxel: f32) -> Vec<[f32; 3]> {
    let mut seen = std::collections::HashSet::new();
    points
        .iter()
        .filter(|p| {
            seen.insert((
                (p[0] / voxel).floor() as i32,
                (p[1] / voxel).floor() as i32,
                (p[2] / voxel).floor() as i32,
            ))
        })
        .copied()
        .collect()
}

/// A colour from red (0) through yellow to green (1) for a fitness in [0, 1]: the one scale the
/// review TUI and the Rerun export both colour clouds with (NaN as 0).
pub fn fitness_colour(f: f32) -> [u8; 3] {
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    if f < 0.5 {
        [230, (230.0 * f * 2.0) as u8, 40]
    } else {
        [(230.0 * (1.0 - f) * 2.0) as u8, 200, 40]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::{Rotation, Vector};

    #[test]
    fn smoothing_on_the_grid_is_smoothing_over_every_point_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // An object's cloud, with a point far out, a NaN and duplicates.
        let mut points: Vec<[f32; 3]> = (0..3000)
            .map(|_| {
                [
                    rng.random_range(0.4..0.6),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(0.0..0.15),
                ]
            })
            .collect();
        points.extend([[1e9, 0.0, 0.0], [f32::NAN, 0.5, 0.0], points[0], points[1]]);
        let values: Vec<f32> = (0..points.len())
            .map(|_| rng.random_range(0.0..1.0))
            .collect();
        for sigma in [0.003, 0.01, 0.05] {
            let fast = smooth(&points, &values, sigma);
            let every = smooth_every(&points, &values, sigma);
            assert!(
                fast.iter()
                    .zip(&every)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        // Something was smoothed: a value moved towards its neighbours'.
        let fast = smooth(&points, &values, 0.01);
        assert!(fast.iter().zip(&values).filter(|(a, b)| a != b).count() > 2900);
    }

    #[test]
    fn the_judge_takes_a_fitter_grasp_predicted_to_hold_over_the_first() {
        use observed::tests::{down, seen_box, table};
        let pts = seen_box(Vector::new(0.025, 0.045, 0.04), 0.0);
        let o = observed::Observed::new(Gripper::default(), pts.clone(), pts, table());
        let q = geom::xyzw;
        let top = [0.5, 0.0, 0.08];
        let square = down(std::f32::consts::FRAC_PI_2);
        let turned = down(std::f32::consts::FRAC_PI_2 + 0.15);
        // The network rates the slightly turned grasp best, the square one second.
        let predicted = Predicted {
            winner: 0,
            votes: vec![8],
            points: vec![top, top],
            fitness: vec![0.9, 0.8],
            grasps: vec![(q(turned), 0.075), (q(square), 0.075)],
        };
        let judged = |r: Rotation| o.best(Vector::new(0.5, 0.0, 0.08), r, 0.075).unwrap();
        let (a, b) = (judged(turned), judged(square));
        assert!(a.pass && b.pass, "{a:?} {b:?}");
        assert!(observed::fitness(&b) > observed::fitness(&a), "{a:?} {b:?}");
        // The network's grasps as they are (annealing would improve the turned one too).
        let as_is = Settings {
            refine: 0,
            ..Default::default()
        };
        let s = select(&predicted, &o, &as_is).unwrap();
        assert_eq!((s.rank, s.point), (1, 1), "the square grasp, rated second");
        // The paper's choice: the best point that can be placed.
        let paper = Settings {
            judge: false,
            ..Default::default()
        };
        assert_eq!(select(&predicted, &o, &paper).unwrap().point, 0);
    }

    /// A box seen from above and from both long sides.
    fn box_seen_from_both_sides() -> observed::Observed {
        use observed::tests::{seen_box, table};
        let half = Vector::new(0.025, 0.045, 0.04);
        let mut pts = seen_box(half, 0.0);
        pts.extend(seen_box(half, std::f32::consts::PI));
        observed::Observed::new(Gripper::default(), pts.clone(), pts, table())
    }

    #[test]
    fn the_judge_prefers_a_grasp_whose_perturbations_still_hold_to_a_slightly_fitter_one() {
        use observed::tests::down;
        let o = box_seen_from_both_sides();
        // The network rates a square grasp at the box's very end best, a slightly turned one
        // across its middle second.
        let (end, middle) = ([0.5, 0.045, 0.08], [0.5, 0.0, 0.08]);
        let square = down(std::f32::consts::FRAC_PI_2);
        let turned = down(std::f32::consts::FRAC_PI_2 + 0.03);
        let planned = |p: [f32; 3], rotation: Rotation| {
            let point = geom::vector(p);
            let judged = o.best(point, rotation, 0.075).unwrap();
            planner::Planned {
                point,
                rotation,
                judged,
            }
        };
        let (a, b) = (planned(end, square), planned(middle, turned));
        assert!(a.judged.pass && b.judged.pass, "{a:?} {b:?}");
        let fit = |p: &planner::Planned| observed::fitness(&p.judged);
        assert!(fit(&a) > fit(&b), "{a:?} {b:?}");
        let robust = |p: &planner::Planned| planner::robustness(&o, o.target(), p);
        assert!(robust(&a) < robust(&b), "{} {}", robust(&a), robust(&b));
        let q = geom::xyzw;
        let predicted = Predicted {
            winner: 0,
            votes: vec![8],
            points: vec![end, middle],
            fitness: vec![0.9, 0.8],
            grasps: vec![(q(square), 0.075), (q(turned), 0.075)],
        };
        let s = select(
            &predicted,
            &o,
            &Settings {
                refine: 0,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!((s.rank, s.point), (1, 1), "the grasp across the middle");
    }

    #[test]
    fn annealing_the_best_ranked_turns_a_skewed_grasp_square() {
        use observed::tests::down;
        let o = box_seen_from_both_sides();
        // The network's only grasp is turned 0.04 rad off square across the box (turned much
        // more, the pads meet the faces along opposite edges and the box would twist out of
        // them: predicted to fail, it is not refined).
        let turned = down(std::f32::consts::FRAC_PI_2 + 0.04);
        let predicted = Predicted {
            winner: 0,
            votes: vec![8],
            points: vec![[0.5, 0.0, 0.08]],
            fitness: vec![0.9],
            grasps: vec![([turned.x, turned.y, turned.z, turned.w], 0.075)],
        };
        let plain = Settings {
            refine: 0,
            ..Default::default()
        };
        let as_is = select(&predicted, &o, &plain).unwrap();
        let refined = select(&predicted, &o, &Settings::default()).unwrap();
        assert!(as_is.judged.pass, "{as_is:?}");
        let f = |s: &Selected| observed::fitness(&s.judged);
        assert!(
            f(&refined) > f(&as_is) + 0.01,
            "{} {}",
            f(&refined),
            f(&as_is)
        );
        // Turned towards square: its closing axis nearer the box's short side (world x).
        let closing = |s: &Selected| (s.rotation * Vector::Y).x.abs();
        assert!(closing(&refined) > closing(&as_is), "{refined:?}");
        // The same inputs, the same choice.
        assert_eq!(select(&predicted, &o, &Settings::default()), Some(refined));
    }

    #[test]
    fn fitness_colours_run_from_red_to_green() {
        assert_eq!(fitness_colour(0.0), [230, 0, 40]);
        assert_eq!(fitness_colour(1.0), [0, 200, 40]);
        assert_eq!(fitness_colour(f32::NAN), fitness_colour(0.0));
        assert!(fitness_colour(0.5)[1] >= 200);
    }

    #[test]
    fn smoothing_spreads_a_peak_and_keeps_a_constant() {
        let pts: Vec<[f32; 3]> = (0..50).map(|i| [i as f32 * 0.002, 0.0, 0.0]).collect();
        let flat = smooth(&pts, &[0.5; 50], 0.01);
        assert!(flat.iter().all(|v| (v - 0.5).abs() < 1e-6));
        let mut spike = vec![0.0; 50];
        spike[25] = 1.0;
        let s = smooth(&pts, &spike, 0.01);
        assert!(s[25] < 1.0 && s[25] > s[20] && s[20] > 0.0 && s[0] == 0.0);
    }

    #[test]
    fn votes_and_ties() {
        let p = |c: usize| Prediction {
            scores: (0..3).map(|i| if i == c { 0.9 } else { 0.1 }).collect(),
            quaternion: vec![],
            quality: vec![],
            width: vec![],
            reconstruction: vec![],
        };
        assert_eq!(vote(&[p(1), p(1), p(2)], 3), (vec![0, 2, 1], Some(1)));
        assert_eq!(vote(&[p(0), p(2)], 3).1, None);
    }
}
