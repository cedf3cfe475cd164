//! The grasp dataset the model is trained on (paper sections 4 and 5.1): isolated views of the
//! catalog's objects, each with its normalised 1024-point cloud in canonical order, its class,
//! and per-point grasp targets from simulated annealing. Written as one safetensors file whose
//! layout `docs/dataset.md` documents.
//!
//! Every sample has its own random stream (seed and sample index), so the file is the same for a
//! seed however many threads write it.

use std::{collections::HashMap, path::Path, sync::Arc};

use parry3d::math::Vector;
use rand::{Rng, SeedableRng, seq::SliceRandom};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use safetensors::tensor::{Dtype, TensorView};

use crate::{
    perception::prepare::{self, POINTS},
    sim::{
        annealing::{self, ObjectCloud, Params, WEIGHTS},
        camera::{self, Camera},
        gripper::{Grasp, Gripper},
        objects::{CLASSES, ObjectModel, class_index},
        scene,
    },
};

/// What to generate.
#[derive(Debug, Clone)]
pub struct Spec {
    pub samples_per_class: usize,
    pub grasps_per_view: usize,
    pub seed: u64,
    /// Share of each class's objects (and samples) in the training split.
    pub train_share: f64,
    pub annealing: Params,
}

impl Default for Spec {
    /// The paper's size: 4,576 samples, 572 per class, 120 grasps per view.
    fn default() -> Self {
        Spec {
            samples_per_class: 572,
            grasps_per_view: 120,
            seed: 1,
            train_share: 0.7,
            annealing: Params {
                iterations: 40,
                ..Params::default()
            },
        }
    }
}

/// Spread of a grasp's quality onto nearby points (metres).
pub const TARGET_SIGMA: f32 = 0.01;

/// One sample.
#[derive(Debug, Clone)]
pub struct Sample {
    pub points: Vec<[f32; 3]>,
    pub label: usize,
    pub object: usize,
    pub test: bool,
    pub quaternion: Vec<[f32; 4]>,
    pub quality: Vec<f32>,
    pub width: Vec<f32>,
    pub centre: [f32; 3],
    pub scale: f32,
    pub grasps_found: usize,
}

/// The deterministic 70/30 split of a catalog's objects, per class: `true` = test.
pub fn object_split(objects: &[Arc<ObjectModel>], train_share: f64, seed: u64) -> Vec<bool> {
    let mut test = vec![false; objects.len()];
    for class in CLASSES {
        let mut idx: Vec<usize> = (0..objects.len())
            .filter(|i| objects[*i].class == class)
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

/// Per-point targets from a view's annealed grasps: each point takes the grasp whose grasp point
/// is nearest; its quality is the grasp's, fading with that distance (Gaussian, [`TARGET_SIGMA`]).
pub fn point_targets(points_m: &[Vector], grasps: &[Grasp]) -> (Vec<[f32; 4]>, Vec<f32>, Vec<f32>) {
    let mut quats = Vec::with_capacity(points_m.len());
    let mut quality = Vec::with_capacity(points_m.len());
    let mut width = Vec::with_capacity(points_m.len());
    for p in points_m {
        match grasps
            .iter()
            .map(|g| ((g.point - *p).length_squared(), g))
            .min_by(|a, b| a.0.total_cmp(&b.0))
        {
            Some((d2, g)) => {
                let mut q = g.xyzw();
                if q[3] < 0.0 {
                    q = [-q[0], -q[1], -q[2], -q[3]];
                }
                quats.push(q);
                quality.push(g.quality * (-d2 / (2.0 * TARGET_SIGMA * TARGET_SIGMA)).exp());
                width.push(g.width);
            }
            None => {
                quats.push([0.0, 0.0, 0.0, 1.0]);
                quality.push(0.0);
                width.push(0.0);
            }
        }
    }
    (quats, quality, width)
}

/// One rendered view of an object alone on the table: the scene, and the object's points and
/// normals as the rig camera sees them (base frame).
pub struct View {
    pub scene: scene::Scene,
    pub points: Vec<Vector>,
    pub normals: Vec<Vector>,
}

/// The random stream of sample `index`.
pub fn sample_rng(spec: &Spec, index: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(spec.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index as u64)
}

/// Drops `object` on the table and renders it with the rig camera; `None` when the camera sees
/// fewer than 30 of its points (the sample then tries again from where the stream is).
fn render_view(object: &Arc<ObjectModel>, rng: &mut ChaCha8Rng) -> Result<Option<View>, String> {
    let cam = Camera::rig();
    let s = scene::isolated(Arc::clone(object), rng)?;
    let rect = camera::object_rect(&s, &cam, 0, 4);
    let frame = camera::render_rect(&s, &cam, rect, Some(rng.random()));
    let (points, normals) = camera::object_points(&frame, &cam, 0);
    Ok((points.len() >= 30).then_some(View {
        scene: s,
        points,
        normals,
    }))
}

/// How many views a sample may render before it gives up on an object.
pub const VIEW_TRIES: usize = 10;

/// The first of up to [`VIEW_TRIES`] renders ([`render_view`]) that sees enough of `object`.
pub fn first_view(object: &Arc<ObjectModel>, rng: &mut ChaCha8Rng) -> Result<View, String> {
    for _ in 0..VIEW_TRIES {
        if let Some(v) = render_view(object, rng)? {
            return Ok(v);
        }
    }
    Err(format!(
        "object {}: no view with enough points in {VIEW_TRIES} tries",
        object.id
    ))
}

/// Generates sample `index` (of class `label`) from `object`.
pub fn sample(
    objects: &[Arc<ObjectModel>],
    object: usize,
    label: usize,
    test: bool,
    spec: &Spec,
    index: usize,
) -> Result<Sample, String> {
    let mut rng = sample_rng(spec, index);
    let gripper = Gripper::default();
    let View {
        scene: s,
        points: pts,
        normals,
    } = first_view(&objects[object], &mut rng)?;
    let raw: Vec<[f32; 3]> = pts.iter().map(|p| [p.x, p.y, p.z]).collect();
    let prep = prepare::prepare(&raw, &mut rng)?;
    let sampled: Vec<Vector> = prep.source.iter().map(|i| pts[*i]).collect();
    let sampled_normals: Vec<Vector> = prep.source.iter().map(|i| normals[*i]).collect();
    let centre = sampled.iter().copied().sum::<Vector>() / sampled.len() as f32;
    let cloud = ObjectCloud {
        points: &sampled,
        normals: &sampled_normals,
        centre,
    };
    let grasps: Vec<Grasp> = (0..spec.grasps_per_view)
        .filter_map(|_| {
            let p = sampled[rng.random_range(0..sampled.len())];
            annealing::anneal(
                &gripper,
                &s,
                &[],
                &cloud,
                p,
                &spec.annealing,
                &WEIGHTS,
                &mut rng,
            )
        })
        .collect();
    let (quaternion, quality, width) = point_targets(&sampled, &grasps);
    Ok(Sample {
        points: prep.points,
        label,
        object,
        test,
        quaternion,
        quality,
        width,
        centre: prep.centre,
        scale: prep.scale,
        grasps_found: grasps.len(),
    })
}

/// The (object, label, test) of every sample: classes balanced, each class's samples split
/// 70/30 and drawn round-robin from that class's train or test objects.
pub fn plan(
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
) -> Result<Vec<(usize, usize, bool)>, String> {
    let split = object_split(objects, spec.train_share, spec.seed);
    let mut out = Vec::new();
    for (label, class) in CLASSES.iter().enumerate() {
        let of = |test: bool| -> Vec<usize> {
            (0..objects.len())
                .filter(|i| objects[*i].class == *class && split[*i] == test)
                .collect()
        };
        let (train, test) = (of(false), of(true));
        if train.is_empty() || test.is_empty() {
            return Err(format!(
                "class {class} needs objects in both splits (has {} train, {} test)",
                train.len(),
                test.len()
            ));
        }
        let n_train = ((spec.samples_per_class as f64) * spec.train_share).round() as usize;
        for k in 0..spec.samples_per_class {
            let is_test = k >= n_train;
            let pool = if is_test { &test } else { &train };
            out.push((pool[k % pool.len()], label, is_test));
        }
    }
    Ok(out)
}

/// Generates every sample, in parallel, calling `progress` after each.
pub fn generate(
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Sample>, String> {
    for o in objects {
        if class_index(&o.class).is_none() {
            return Err(format!("object {} has unknown class {}", o.id, o.class));
        }
    }
    let plan = plan(objects, spec)?;
    plan.par_iter()
        .enumerate()
        .map(|(i, (object, label, test))| {
            let s = sample(objects, *object, *label, *test, spec, i);
            progress();
            s
        })
        .collect()
}

fn view(dtype: Dtype, shape: Vec<usize>, data: &[u8]) -> Result<TensorView<'_>, String> {
    TensorView::new(dtype, shape, data).map_err(|e| e.to_string())
}

fn f32_bytes<'a>(v: impl Iterator<Item = &'a f32>) -> Vec<u8> {
    v.flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes samples as safetensors with the layout of `docs/dataset.md`.
pub fn write(
    path: &Path,
    samples: &[Sample],
    objects: &[Arc<ObjectModel>],
    spec: &Spec,
) -> Result<(), String> {
    let n = samples.len();
    let points = f32_bytes(samples.iter().flat_map(|s| s.points.iter().flatten()));
    let quats = f32_bytes(samples.iter().flat_map(|s| s.quaternion.iter().flatten()));
    let quality = f32_bytes(samples.iter().flat_map(|s| s.quality.iter()));
    let width = f32_bytes(samples.iter().flat_map(|s| s.width.iter()));
    let centre = f32_bytes(samples.iter().flat_map(|s| s.centre.iter()));
    let scale = f32_bytes(samples.iter().map(|s| &s.scale));
    let label: Vec<u8> = samples
        .iter()
        .flat_map(|s| (s.label as i64).to_le_bytes())
        .collect();
    let object: Vec<u8> = samples
        .iter()
        .flat_map(|s| (s.object as i64).to_le_bytes())
        .collect();
    let split: Vec<u8> = samples.iter().map(|s| s.test as u8).collect();
    let tensors = vec![
        ("points", view(Dtype::F32, vec![n, POINTS, 3], &points)?),
        ("quaternion", view(Dtype::F32, vec![n, POINTS, 4], &quats)?),
        ("quality", view(Dtype::F32, vec![n, POINTS], &quality)?),
        ("width", view(Dtype::F32, vec![n, POINTS], &width)?),
        ("centre", view(Dtype::F32, vec![n, 3], &centre)?),
        ("scale", view(Dtype::F32, vec![n], &scale)?),
        ("label", view(Dtype::I64, vec![n], &label)?),
        ("object", view(Dtype::I64, vec![n], &object)?),
        ("split", view(Dtype::U8, vec![n], &split)?),
    ];
    let mut meta = HashMap::new();
    meta.insert("format".to_string(), "graspcaps-dataset-1".to_string());
    meta.insert(
        "classes".to_string(),
        serde_json::to_string(&CLASSES).expect("json"),
    );
    meta.insert(
        "objects".to_string(),
        serde_json::to_string(&objects.iter().map(|o| &o.id).collect::<Vec<_>>()).expect("json"),
    );
    meta.insert("seed".to_string(), spec.seed.to_string());
    meta.insert(
        "grasps_per_view".to_string(),
        spec.grasps_per_view.to_string(),
    );
    meta.insert(
        "annealing_iterations".to_string(),
        spec.annealing.iterations.to_string(),
    );
    meta.insert("point_order".to_string(), "morton-10bit-xyz".to_string());
    meta.insert(
        "normalisation".to_string(),
        "centre (mean x, mean y, mid z) in base frame, divide by max |coord|".to_string(),
    );
    meta.insert(
        "quaternion_order".to_string(),
        "x,y,z,w (w >= 0), gripper frame in base frame".to_string(),
    );
    meta.insert("width_unit".to_string(), "m".to_string());
    safetensors::serialize_to_file(tensors, Some(meta), path)
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::objects::builtin_catalog;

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
        for (object, label, test) in &plan {
            assert_eq!(a[*object], *test, "a sample's split is its object's");
            assert_eq!(cat[*object].class, CLASSES[*label]);
        }
        assert_eq!(plan.iter().filter(|p| p.2).count(), 8 * 3);
    }

    #[test]
    fn samples_have_targets_on_every_point_and_repeat_for_a_seed() {
        let cat = builtin_catalog();
        let spec = Spec {
            samples_per_class: 1,
            grasps_per_view: 12,
            annealing: Params {
                iterations: 20,
                ..Params::default()
            },
            ..Spec::default()
        };
        let mug = cat.iter().position(|o| o.class == "mug").unwrap();
        let s = sample(&cat, mug, 6, false, &spec, 3).unwrap();
        assert_eq!(
            (
                s.points.len(),
                s.quaternion.len(),
                s.quality.len(),
                s.width.len()
            ),
            (POINTS, POINTS, POINTS, POINTS)
        );
        assert!(s.grasps_found > 0);
        assert!(s.quality.iter().all(|q| (0.0..=1.0).contains(q)));
        assert!(s.quality.iter().any(|q| *q > 0.1));
        assert!(
            s.quaternion
                .iter()
                .all(
                    |q| ((q.iter().map(|v| v * v).sum::<f32>()) - 1.0).abs() < 1e-4 && q[3] >= 0.0
                )
        );
        let again = sample(&cat, mug, 6, false, &spec, 3).unwrap();
        assert_eq!(s.points, again.points);
        assert_eq!(s.quality, again.quality);
    }

    #[test]
    fn written_file_reads_back() {
        let cat = builtin_catalog();
        let spec = Spec {
            samples_per_class: 2,
            grasps_per_view: 4,
            annealing: Params {
                iterations: 5,
                ..Params::default()
            },
            train_share: 0.5,
            ..Spec::default()
        };
        let samples = generate(&cat, &spec, &|| {}).unwrap();
        assert_eq!(samples.len(), 16);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.safetensors");
        write(&path, &samples, &cat, &spec).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        assert_eq!(st.tensor("points").unwrap().shape(), &[16, POINTS, 3]);
        assert_eq!(st.tensor("label").unwrap().shape(), &[16]);
        let labels: Vec<i64> = st
            .tensor("label")
            .unwrap()
            .data()
            .chunks(8)
            .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
            .collect();
        for c in 0..8 {
            assert_eq!(
                labels.iter().filter(|l| **l == c).count(),
                2,
                "balanced classes"
            );
        }
    }
}
