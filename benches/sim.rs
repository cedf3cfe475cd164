//! Simulation throughput: depth rays per second, grasps placed and judged on an observed cloud
//! per second, execution tests per second, one planner run, and the time one dataset sample
//! takes, extrapolated to the default dataset (4,576 samples). Set
//! `GRASPCAPS_BENCH_FULL_DATASET=1` to also time the whole default dataset once. In test mode
//! (`cargo test --benches`) the extrapolation times 8 samples instead of 64.

use std::{hint::black_box, sync::Arc, time::Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use graspcaps::{
    dataset,
    grasp::{
        candidates,
        gripper::{FRICTION, Grasp, Gripper},
        observed,
        planner::{AnnealingPlanner, Observation},
        wrench,
    },
    sim::{
        camera::{self, Camera},
        execution,
        objects::builtin_catalog,
        scene,
    },
};

mod common;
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
    let (pts, _) = camera::object_points(&frame, &cam, 0);
    let view = camera::depth_view(&frame, &cam);
    let observed = Observation {
        target: &pts,
        scene: &pts,
        view: Some(&view),
        table: scene::table_plane(),
        grip_n: graspcaps::grasp::gripper::DEFAULT_FORCE_N,
    }
    .observed();
    let gripper = Gripper::default();
    let cands = candidates::generate(&gripper, &pts, &candidates::Spec::default(), &mut rng);
    let mut g = c.benchmark_group("grasps");
    g.throughput(Throughput::Elements(1));
    g.bench_function("place_and_judge_on_the_cloud", |b| {
        let mut k = 0usize;
        b.iter(|| {
            k = (k + 1) % cands.len();
            let c = &cands[k];
            black_box(observed.judge(pts[c.point], c.rotation, c.width))
        })
    });
    let placed: Vec<Grasp> = cands
        .iter()
        .filter_map(|c| {
            let j = observed.judge(pts[c.point], c.rotation, c.width)?;
            Some(Grasp {
                point: pts[c.point],
                position: j.pose.translation,
                rotation: c.rotation,
                width: c.width,
                quality: 0.0,
            })
        })
        .collect();
    g.bench_function("execution_test", |b| {
        let mut k = 0usize;
        b.iter(|| {
            k = (k + 1) % placed.len();
            black_box(execution::execute(&gripper, &iso, 0, &placed[k]))
        })
    });
    // The execution test's linear program alone, on the patches of the grasps that reach it.
    let patched: Vec<_> = placed
        .iter()
        .filter_map(|p| {
            let e = execution::execute(&gripper, &iso, 0, p);
            e.grip_n?;
            let half = e.contact_width / 2.0;
            let patches = execution::pad_patches(&gripper, &iso, 0, p, [half, half]);
            (!patches.is_empty()).then_some((patches, p.closing()))
        })
        .collect();
    let centre = iso.objects[0].centre();
    if !patched.is_empty() {
        g.bench_function("wrench_lp", |b| {
            let mut k = 0usize;
            b.iter(|| {
                k = (k + 1) % patched.len();
                let (patches, closing) = &patched[k];
                black_box(wrench::grip_needed(
                    patches,
                    [*closing, -*closing],
                    centre,
                    parry3d::math::Vector::new(0.0, 0.0, -1.0),
                    FRICTION,
                ))
            })
        });
    }
    // The depth search as the planners run it (weighing only the depths that could be the
    // fittest) against weighing every depth, over the same candidates in the same run.
    let full = |c: &candidates::Candidate| {
        observed
            .judge_depths(pts[c.point], c.rotation, c.width, observed::DEPTH_SEARCH)
            .into_iter()
            .reduce(|b, d| {
                if observed::fitness(&d) > observed::fitness(&b) {
                    d
                } else {
                    b
                }
            })
    };
    let lazy = |c: &candidates::Candidate| observed.best(pts[c.point], c.rotation, c.width);
    for (name, f) in [
        (
            "best_depth_weighing_every_depth",
            &full as &dyn Fn(&candidates::Candidate) -> _,
        ),
        ("best_depth", &lazy),
    ] {
        g.bench_function(name, |b| {
            let mut k = 0usize;
            b.iter(|| {
                k = (k + 1) % cands.len();
                black_box(f(&cands[k]))
            })
        });
    }
    let timed = |f: &dyn Fn(&candidates::Candidate) -> Option<observed::Judged>| {
        let t = Instant::now();
        let same: Vec<_> = cands.iter().map(f).collect();
        (t.elapsed().as_secs_f64(), same)
    };
    let (t_full, a) = timed(&full);
    let (t_lazy, b) = timed(&lazy);
    assert_eq!(
        a, b,
        "the lazy depth search must give the full one's answer"
    );
    eprintln!(
        "grasps: best depth of {} candidates in {:.1} ms, {:.2}x the time of weighing every depth",
        cands.len(),
        t_lazy * 1e3,
        t_lazy / t_full
    );
    g.sample_size(10);
    let planner = AnnealingPlanner::default();
    g.bench_function("planner", |b| {
        b.iter(|| black_box(planner.plan_on(&pts, &observed, &mut rng)))
    });
    g.finish();

    let spec = dataset::Spec::default();
    let plan = dataset::plan(&cat, &spec).unwrap();
    let mut g = c.benchmark_group("dataset");
    g.sample_size(10);
    let mut k = 0usize;
    g.bench_function("one_sample", |b| {
        b.iter(|| {
            k = (k + 97) % plan.len();
            black_box(dataset::sample(&cat, plan[k], &spec, k).unwrap())
        })
    });
    g.finish();

    // Extrapolation from a timed batch on both cores, as the command runs it.
    let batch = common::size(64, 8);
    let t = Instant::now();
    let small = dataset::Spec {
        samples_per_class: batch / 8,
        ..dataset::Spec::default()
    };
    black_box(dataset::generate(&cat, &small, dataset::Shard::WHOLE, &|| {}).unwrap());
    let per = t.elapsed().as_secs_f64() / batch as f64;
    eprintln!(
        "dataset: {:.1} ms per sample on {} threads; default size (4,576) extrapolates to {:.1} min (goal: at most 30)",
        per * 1e3,
        rayon::current_num_threads(),
        per * 4576.0 / 60.0
    );
    if common::measuring() && std::env::var("GRASPCAPS_BENCH_FULL_DATASET").is_ok() {
        let t = Instant::now();
        black_box(dataset::generate(&cat, &spec, dataset::Shard::WHOLE, &|| {}).unwrap());
        eprintln!(
            "dataset: the default size took {:.1} min",
            t.elapsed().as_secs_f64() / 60.0
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
