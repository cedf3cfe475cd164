//! Segmenting simulated piles (issue 13): `GRASPCAPS_BENCH_PILES` piles (default 24) of five
//! objects of the built-in catalogue, rendered with sensor noise from the rig's camera, through
//! the replay's perception (cloud every 2nd pixel, table fit, the sensor's cut above it),
//! segmented by voxel connectivity (`cloud::segment`, what replay uses) and by local convexity
//! (`segment::convex`), each scored against the ray caster's object ids over the points a
//! segment may hold (above the cut, and those a little above the table that `perception::thin`
//! grows into): objects matched with IoU >= 0.5, over- and under-segmented, mean IoU, the
//! objects matched per class; the same for five times as many single objects (what each costs
//! an object alone); and the time per frame of each, as a ratio. `GRASPCAPS_BENCH_FIRST_PILE`
//! (default 1000) moves the seeds. In test mode (`cargo test --benches`) 2 piles.

use std::{
    collections::{BTreeMap, BTreeSet},
    hint::black_box,
    time::Instant,
};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{
    perception::Segmentation,
    perception::segment::{self, Score},
    sim::{
        camera::{self, Camera},
        objects::builtin_catalog,
        perceive::{self, Perceived},
        scene,
    },
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

/// A rendered pile as perception sees it, and the class of each of its objects.
fn frame(seed: u64) -> Option<(Perceived, Vec<String>)> {
    let cat = builtin_catalog();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let objects = (0..5)
        .map(|_| cat[rng.random_range(0..cat.len())].clone())
        .collect();
    let pile = scene::pile(objects, &mut rng).ok()?;
    let classes = pile
        .objects
        .iter()
        .map(|o| o.model().class.clone())
        .collect();
    let cam = Camera::rig();
    let seen = perceive::perceive(&camera::render(&pile, &cam, Some(seed)), &cam, seed)?;
    Some((seen, classes))
}

/// One object of the catalogue alone on the table, as perception sees it.
fn single(seed: u64) -> Option<Perceived> {
    let cat = builtin_catalog();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = cat[seed as usize % cat.len()].clone();
    let scene = scene::isolated(model, &mut rng).ok()?;
    let cam = Camera::rig();
    perceive::perceive(&camera::render(&scene, &cam, Some(seed)), &cam, seed)
}

/// The points a segment may hold: those standing on the table and those a little above it that
/// belong to an object they touch (`perception::thin`).
fn standing(f: &Perceived) -> Vec<usize> {
    let mut v: Vec<usize> = f.above.iter().chain(&f.low).copied().collect();
    v.sort_unstable();
    v
}

fn euclidean(f: &Perceived) -> Vec<Vec<usize>> {
    f.segments(Segmentation::Voxel)
}

fn convex(f: &Perceived) -> Vec<Vec<usize>> {
    f.segments(Segmentation::Convex)
}

fn surface(f: &Perceived) -> Vec<Vec<usize>> {
    f.segments(Segmentation::Surface)
}

fn bench(c: &mut Criterion) {
    let n: u64 = std::env::var("GRASPCAPS_BENCH_PILES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(common::size(24, 2));
    // The defaults of `segment::surface` were tuned on piles 5000-5039; the bench's are others.
    let first: u64 = std::env::var("GRASPCAPS_BENCH_FIRST_PILE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let (frames, classes): (Vec<Perceived>, Vec<Vec<String>>) =
        (0..n).filter_map(|s| frame(first + s)).unzip();
    let run = |name: &str, seg: &dyn Fn(&Perceived) -> Vec<Vec<usize>>| {
        let mut total = Score::default();
        let t = Instant::now();
        let cut: Vec<Vec<Vec<usize>>> = frames.iter().map(seg).collect();
        let ms = t.elapsed().as_secs_f64() * 1e3 / frames.len() as f64;
        // Per class: the truth kept for that class's objects only (a segment's IoU with an
        // object does not depend on which other objects it holds).
        let mut per_class: BTreeMap<&str, Score> = BTreeMap::new();
        for ((f, segs), names) in frames.iter().zip(&cut).zip(&classes) {
            let considered = standing(f);
            total.add(&segment::score(segs, &f.truth, &considered, 40));
            for class in names.iter().collect::<BTreeSet<_>>() {
                let truth: Vec<i32> = f
                    .truth
                    .iter()
                    .map(|&id| {
                        if id >= 0 && names[id as usize] == *class {
                            id
                        } else {
                            -1
                        }
                    })
                    .collect();
                per_class.entry(class).or_default().add(&segment::score(
                    segs,
                    &truth,
                    &considered,
                    40,
                ));
            }
        }
        eprintln!(
            "{name}: {} of {} objects matched (IoU >= 0.5, {:.1}%), {} over-segmented, {} under-segmented, mean IoU {:.3}; {ms:.1} ms per frame",
            total.matched,
            total.objects,
            100.0 * total.matched as f64 / total.objects.max(1) as f64,
            total.over_segmented,
            total.under_segmented,
            total.mean_iou()
        );
        let classes: Vec<String> = per_class
            .iter()
            .map(|(c, s)| format!("{c} {}/{}", s.matched, s.objects))
            .collect();
        eprintln!("  matched per class: {}", classes.join(", "));
        ms
    };
    eprintln!("{} simulated piles of 5 objects", frames.len());
    let e = run("voxel connectivity (cloud::segment)", &euclidean);
    let v = run("local convexity (segment::convex)", &convex);
    let w = run("surfaces on the pixel grid (segment::surface)", &surface);
    // Single objects: what a segmentation that parts touching objects costs an object alone.
    let singles: Vec<Perceived> = (0..n * 5).filter_map(|s| single(first + s)).collect();
    for (name, seg) in [
        (
            "voxel connectivity",
            &euclidean as &dyn Fn(&Perceived) -> Vec<Vec<usize>>,
        ),
        ("local convexity", &convex),
        ("surfaces", &surface),
    ] {
        let mut total = Score::default();
        for f in &singles {
            total.add(&segment::score(&seg(f), &f.truth, &standing(f), 40));
        }
        eprintln!(
            "single objects, {name}: {} of {} matched, {} over-segmented, mean IoU {:.3}",
            total.matched,
            total.objects,
            total.over_segmented,
            total.mean_iou()
        );
    }
    eprintln!(
        "time per frame, convex / voxel connectivity = {:.1}, surface / voxel connectivity = {:.1}",
        v / e,
        w / e
    );
    let mut g = c.benchmark_group("segment_pile_frame");
    g.sample_size(10);
    g.bench_function("voxel_connectivity", |b| {
        b.iter(|| black_box(euclidean(&frames[0])))
    });
    g.bench_function("local_convexity", |b| {
        b.iter(|| black_box(convex(&frames[0])))
    });
    g.bench_function("surface", |b| b.iter(|| black_box(surface(&frames[0]))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
