//! Simulation throughput: depth rays per second, annealed grasps per second, and the time one
//! dataset sample takes, extrapolated to the default dataset (4,576 samples). Set
//! `GRASPCAPS_BENCH_FULL_DATASET=1` to also time the whole default dataset once.

use std::{hint::black_box, sync::Arc, time::Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use graspcaps::{
    dataset,
    sim::{
        annealing::{self, ObjectCloud, Params, WEIGHTS},
        camera::{self, Camera},
        gripper::Gripper,
        objects::builtin_catalog,
        scene,
    },
};
use parry3d::math::Vector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn bench(c: &mut Criterion) {
    let cat = builtin_catalog();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pile = scene::pile(cat.iter().step_by(17).take(5).cloned().collect(), &mut rng).unwrap();
    let cam = Camera::rig();

    let mut g = c.benchmark_group("render");
    g.throughput(Throughput::Elements(640 * 480));
    g.sample_size(10);
    g.bench_function("pile_640x480_rays", |b| {
        b.iter(|| black_box(camera::render(&pile, &cam, Some(3))))
    });
    g.finish();

    let mug = cat.iter().find(|o| o.class == "mug").unwrap();
    let iso = scene::isolated(Arc::clone(mug), &mut rng).unwrap();
    let frame = camera::render_rect(&iso, &cam, camera::object_rect(&iso, &cam, 0, 4), Some(1));
    let (pts, normals) = camera::object_points(&frame, &cam, 0);
    let centre = pts.iter().copied().sum::<Vector>() / pts.len() as f32;
    let cloud = ObjectCloud {
        points: &pts,
        normals: &normals,
        centre,
    };
    let gripper = Gripper::default();
    let params = Params {
        iterations: 40,
        ..Params::default()
    };
    let mut g = c.benchmark_group("annealing");
    g.throughput(Throughput::Elements(1));
    g.bench_function("grasp_40_iterations", |b| {
        let mut k = 0usize;
        b.iter(|| {
            k += 1;
            black_box(annealing::anneal(
                &gripper,
                &iso,
                &[],
                &cloud,
                pts[k * 31 % pts.len()],
                &params,
                &WEIGHTS,
                &mut rng,
            ))
        })
    });
    g.finish();

    let spec = dataset::Spec::default();
    let plan = dataset::plan(&cat, &spec).unwrap();
    let mut g = c.benchmark_group("dataset");
    g.sample_size(10);
    let mut k = 0usize;
    g.bench_function("one_sample_120_grasps", |b| {
        b.iter(|| {
            k = (k + 97) % plan.len();
            let (object, label, test) = plan[k];
            black_box(dataset::sample(&cat, object, label, test, &spec, k).unwrap())
        })
    });
    g.finish();

    // Extrapolation from a timed batch on both cores, as the command runs it.
    let batch = 64;
    let t = Instant::now();
    let small = dataset::Spec {
        samples_per_class: batch / 8,
        ..dataset::Spec::default()
    };
    black_box(dataset::generate(&cat, &small, &|| {}).unwrap());
    let per = t.elapsed().as_secs_f64() / batch as f64;
    eprintln!(
        "dataset: {:.1} ms per sample on {} threads; default size (4,576) extrapolates to {:.1} min (goal: well under 15)",
        per * 1e3,
        rayon::current_num_threads(),
        per * 4576.0 / 60.0
    );
    if std::env::var("GRASPCAPS_BENCH_FULL_DATASET").is_ok() {
        let t = Instant::now();
        black_box(dataset::generate(&cat, &spec, &|| {}).unwrap());
        eprintln!(
            "dataset: the default size took {:.1} min",
            t.elapsed().as_secs_f64() / 60.0
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
