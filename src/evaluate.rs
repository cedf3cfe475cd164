//! Simulated grasp success of a model on held-out views of the dataset: the whole grasp
//! pipeline a replay runs ([`grasp::infer`]: permutations, vote, smoothing, collision fallback)
//! on each view's object points, its chosen grasp then scored on the true scene with the
//! dataset's own grasp quality ([`annealing::score`] as [`annealing::quality`], the fitness the
//! annealer maximises, 0 when the gripper collides at every insertion depth).
//!
//! Two references are scored on the same views and points: the annealer's starting guess at a
//! random object point (what one gets without a model), and an annealed grasp at a random
//! object point (how the dataset's targets were made). The views are regenerated from the
//! dataset's seed and sample index ([`dataset::first_view`]), so they are the very views of
//! its test split.

use std::sync::Arc;

use nalgebra::Isometry3;
use parry3d::math::{Rotation, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{
    dataset::{self, Spec},
    grasp,
    model::Model,
    perception::cloud::Plane,
    sim::{
        annealing::{self, ObjectCloud, WEIGHTS},
        gripper::Gripper,
        objects::{CLASSES, ObjectModel},
    },
};

/// The dataset quality at or above which a grasp counts as a success (the dataset's own line
/// between good and poor targets, as in the held-out grasp accuracy of the model card).
pub const SUCCESS_QUALITY: f32 = 0.3;

/// One held-out view.
#[derive(Debug, Clone, Serialize)]
pub struct ViewResult {
    /// Sample index in the dataset.
    pub sample: usize,
    pub class: String,
    pub predicted_class: String,
    /// Quality of the model's grasp on the true scene; `None` when it chose none.
    pub model_quality: Option<f32>,
    /// Quality of the annealer's starting guess at a random object point.
    pub guess_quality: f32,
    /// Quality of an annealed grasp at a random object point.
    pub annealed_quality: f32,
}

/// Summary of one way of choosing grasps over the views.
#[derive(Debug, Clone, Serialize)]
pub struct Rate {
    /// Share of views whose grasp reaches [`SUCCESS_QUALITY`].
    pub success: f64,
    /// Mean quality (0 for views without a grasp).
    pub mean_quality: f64,
}

/// The evaluation of one model.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub model: String,
    pub seed: u64,
    pub views: Vec<ViewResult>,
    pub class_accuracy: f64,
    pub model_rate: Rate,
    pub guess_rate: Rate,
    pub annealed_rate: Rate,
}

fn rate(q: impl Iterator<Item = f32>) -> Rate {
    let q: Vec<f32> = q.collect();
    let n = q.len().max(1) as f64;
    Rate {
        success: q.iter().filter(|v| **v >= SUCCESS_QUALITY).count() as f64 / n,
        mean_quality: q.iter().map(|v| *v as f64).sum::<f64>() / n,
    }
}

/// The dataset plan's entry of one sample: (object, label, test).
type Planned = (usize, usize, bool);

/// `count` held-out sample indices of a dataset plan, evenly spaced over its test split.
pub fn held_out(plan: &[Planned], count: usize) -> Vec<usize> {
    let test: Vec<usize> = (0..plan.len()).filter(|i| plan[*i].2).collect();
    let count = count.min(test.len());
    (0..count)
        .map(|i| test[i * test.len() / count.max(1)])
        .collect()
}

/// Scores one view (see the module doc): sample `sample`, planned as `(object, label, _)`.
fn view(
    model: &Model,
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    sample: usize,
    (object, label, _): Planned,
    settings: &grasp::Settings,
) -> Result<ViewResult, String> {
    let mut rng = dataset::sample_rng(spec, sample);
    let v = dataset::first_view(&objects[object], &mut rng)
        .map_err(|e| format!("sample {sample}: {e}"))?;
    let centre = v.points.iter().copied().sum::<Vector>() / v.points.len() as f32;
    let cloud = ObjectCloud {
        points: &v.points,
        normals: &v.normals,
        centre,
    };
    let gripper = Gripper::default();
    let quality = |point: Vector, rotation: Rotation, width: f32| match annealing::score(
        &gripper,
        &v.scene,
        &[],
        &cloud,
        point,
        rotation,
        width,
        &WEIGHTS,
    ) {
        (Some(_), fitness) => annealing::quality(fitness, &WEIGHTS),
        (None, _) => 0.0,
    };
    let points: Vec<[f32; 3]> = v.points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let table = Plane {
        normal: [0.0, 0.0, 1.0],
        d: 0.0,
    };
    // Its own stream for the permutations and references, apart from the view's.
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0xe7a1 ^ (sample as u64) << 20);
    let inference = grasp::infer(
        model,
        &points,
        &points,
        Some(&table),
        &Isometry3::identity(),
        "world",
        settings,
        &mut rng,
    )?;
    let model_quality = match (&inference.grasp, inference.grasp_point) {
        (Some(g), Some(p)) => {
            let [x, y, z, w] = g.orientation_xyzw.map(|c| c as f32);
            let rotation = Rotation::from_xyzw(x, y, z, w).normalize();
            Some(quality(
                Vector::new(p[0], p[1], p[2]),
                rotation,
                g.width as f32,
            ))
        }
        _ => None,
    };
    let point = v.points[rng.random_range(0..v.points.len())];
    let guess_rotation = annealing::start_rotation(point, &mut rng);
    let guess_width = rng.random_range(0.5 * gripper.max_opening..=gripper.max_opening);
    let guess_quality = quality(point, guess_rotation, guess_width);
    let point = v.points[rng.random_range(0..v.points.len())];
    let annealed_quality = annealing::anneal(
        &gripper,
        &v.scene,
        &[],
        &cloud,
        point,
        &spec.annealing,
        &WEIGHTS,
        &mut rng,
    )
    .map_or(0.0, |g| quality(g.point, g.rotation, g.width));
    Ok(ViewResult {
        sample,
        class: CLASSES[label].to_string(),
        predicted_class: inference.predicted_class,
        model_quality,
        guess_quality,
        annealed_quality,
    })
}

/// Evaluates `model` on `count` held-out views of `spec`, one view at a time: the network's
/// passes and the renderer use the cores themselves, and a pass must not run inside another
/// pool's job (tract keeps matrix-product scratch space per thread, and a thread waiting on
/// tract's pool would pick up the next view's pass).
/// `progress` is called after each view.
pub fn evaluate(
    model: &Model,
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    count: usize,
    settings: &grasp::Settings,
    progress: &dyn Fn(),
) -> Result<Evaluation, String> {
    if count == 0 {
        return Err("no views to evaluate (--views 0)".into());
    }
    let plan = dataset::plan(objects, spec)?;
    let samples = held_out(&plan, count);
    if samples.is_empty() {
        return Err("the dataset plan has no held-out views".into());
    }
    let views = samples
        .iter()
        .map(|s| {
            let v = view(model, objects, spec, *s, plan[*s], settings);
            progress();
            v
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = views.len() as f64;
    Ok(Evaluation {
        model: model.path().display().to_string(),
        seed: spec.seed,
        class_accuracy: views
            .iter()
            .filter(|v| v.class == v.predicted_class)
            .count() as f64
            / n,
        model_rate: rate(views.iter().map(|v| v.model_quality.unwrap_or(0.0))),
        guess_rate: rate(views.iter().map(|v| v.guess_quality)),
        annealed_rate: rate(views.iter().map(|v| v.annealed_quality)),
        views,
    })
}

impl Evaluation {
    /// The summary as text.
    pub fn text(&self) -> String {
        let line = |name: &str, r: &Rate| {
            format!(
                "  {name:<34} {:>5.1}%   {:.3}\n",
                100.0 * r.success,
                r.mean_quality
            )
        };
        let mut s = format!(
            "{}: {} held-out views of the dataset (seed {}), class accuracy {:.1}%\n",
            self.model,
            self.views.len(),
            self.seed,
            100.0 * self.class_accuracy
        );
        s += &format!(
            "  {:<34} {:>6}   {}\n",
            format!("grasp (quality >= {SUCCESS_QUALITY})"),
            "success",
            "mean quality"
        );
        s += &line("model (the replay's pipeline)", &self.model_rate);
        s += &line("annealer's start at a random point", &self.guess_rate);
        s += &line("annealed at a random point", &self.annealed_rate);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_count_the_successes_and_average_the_quality() {
        let r = rate([0.0f32, 0.3, 0.9, 0.1].into_iter());
        assert_eq!(r.success, 0.5);
        assert!((r.mean_quality - 0.325).abs() < 1e-6);
    }

    #[test]
    fn held_out_views_are_test_samples_spread_over_the_split() {
        let objects = crate::sim::objects::builtin_catalog();
        let spec = Spec::default();
        let plan = dataset::plan(&objects, &spec).unwrap();
        let picked = held_out(&plan, 16);
        assert_eq!(picked.len(), 16);
        assert!(picked.iter().all(|i| plan[*i].2), "all from the test split");
        let classes: std::collections::HashSet<usize> = picked.iter().map(|i| plan[*i].1).collect();
        assert_eq!(classes.len(), CLASSES.len(), "every class is represented");
    }

    #[test]
    fn the_regenerated_view_is_the_datasets_view() {
        let objects = crate::sim::objects::builtin_catalog();
        let spec = Spec {
            grasps_per_view: 2,
            ..Spec::default()
        };
        let plan = dataset::plan(&objects, &spec).unwrap();
        let sample = held_out(&plan, 3)[1];
        let (object, label, test) = plan[sample];
        let written = dataset::sample(&objects, object, label, test, &spec, sample).unwrap();
        let mut rng = dataset::sample_rng(&spec, sample);
        let v = dataset::first_view(&objects[object], &mut rng).unwrap();
        let raw: Vec<[f32; 3]> = v.points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let prep = crate::perception::prepare::prepare(&raw, &mut rng).unwrap();
        assert_eq!(prep.points, written.points);
    }
}
