//! `graspcaps dataset`: generate (or merge shards of) the grasp dataset.

use std::path::PathBuf;

use super::*;

// The dataset command's arguments (its help is the variant's doc comment).
#[derive(clap::Args)]
pub struct DatasetArgs {
    /// Output file (safetensors).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the views, the candidates and their perturbations (the same seed, the same file).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samples per class (the paper's size is 572, 4,576 in all).
    #[arg(long, default_value_t = 572)]
    per_class: usize,
    /// Seed points of candidate grasps per view.
    #[arg(long, default_value_t = 16)]
    candidate_seeds: usize,
    /// Yaws of the closing axis per seed point.
    #[arg(long, default_value_t = 8)]
    yaws: usize,
    /// Passing candidates per view of which a perturbed copy is executed (hard negatives).
    #[arg(long, default_value_t = 48)]
    perturbations: usize,
    /// Share of the views taken inside simulated piles of five (the object's segment as replay
    /// cuts it out, occluded and with its neighbours' stray points), the rest alone on the table.
    #[arg(long, default_value_t = graspcaps::dataset::PILE_SHARE)]
    pile_share: f64,
    /// How pile views are cut into segments: `auto` as replay cuts a pile attempt (`surface`);
    /// the shipped model's dataset was cut with `convex` (models/README.md).
    #[arg(long, value_enum, default_value_t = graspcaps::perception::Segmentation::Auto)]
    pile_segmentation: graspcaps::perception::Segmentation,
    /// Share of the pile views that are a piece of the object rather than most of it: any
    /// segment mostly the object's (a small piece of a mug cut off where its surface folds
    /// inwards), drawn uniformly, as replay meets it when the grasp touched that piece. 0 keeps
    /// the largest.
    #[arg(long, default_value_t = 0.0)]
    pile_pieces: f64,
    /// Views and classes only, no grasps executed for labels: a classification set for
    /// train.py's classification epochs (`--epochs C 0`; quality 0 and no passing grasps in the
    /// file).
    #[arg(long)]
    no_labels: bool,
    /// Extra objects (TOML catalog of OBJ/STL meshes) added to the built-in ones.
    #[arg(long)]
    catalog: Option<PathBuf>,
    /// The simulator's objects: `extended` (the 90 built-in objects and the training families,
    /// 162), `builtin` (the 90 of every file before 2026-12-17), or `held-out` (the families
    /// kept out of training, for a test set of its own).
    #[arg(long, value_enum, default_value = "extended")]
    objects: graspcaps::sim::families::ObjectSet,
    /// Write only shard K of N (the samples whose index is K modulo N), e.g. 0/4, for array
    /// jobs; `--merge` joins the shards into the one-run file.
    #[arg(long, value_parser = graspcaps::dataset::Shard::parse, conflicts_with = "merge")]
    shard: Option<graspcaps::dataset::Shard>,
    /// Merge these shard files (every K of one N) into --out instead of generating.
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
    /// The camera of every view: `any` (per view, a named sensor at a pose from the rig
    /// distribution: 0.3-1.1 m from the object, 0-70 degrees from the table's normal), a
    /// sensor's name (as `simulate --camera`; its pose drawn per view), a TOML file, or
    /// `xtion-rig` (the fixed camera of every file before 2026-12-17).
    #[arg(long, default_value = "any", value_parser = super::simulate::camera_choice)]
    camera: graspcaps::sim::sensor::CameraChoice,
}

#[allow(clippy::too_many_arguments)]
pub fn run(args: DatasetArgs) -> anyhow::Result<()> {
    let DatasetArgs {
        out,
        seed,
        per_class,
        candidate_seeds,
        yaws,
        perturbations,
        pile_share,
        pile_segmentation,
        pile_pieces,
        no_labels,
        catalog,
        objects: object_set,
        shard,
        merge,
        camera,
    } = args;
    for (flag, share) in [("--pile-share", pile_share), ("--pile-pieces", pile_pieces)] {
        if !(0.0..=1.0).contains(&share) {
            anyhow::bail!("{flag} {share}: expected a share from 0 to 1");
        }
    }
    use graspcaps::dataset::{self, Shard};
    if !merge.is_empty() {
        let n = dataset::merge(&out, &merge)?;
        eprintln!(
            "wrote {}: {n} samples from {} shards",
            out.display(),
            merge.len()
        );
        return Ok(());
    }
    let objects = objects(object_set, catalog.as_deref())?;
    let defaults = dataset::Spec::default();
    let spec = dataset::Spec {
        samples_per_class: per_class,
        seed,
        candidates: graspcaps::grasp::candidates::Spec {
            seeds: candidate_seeds,
            yaws,
            ..defaults.candidates.clone()
        },
        perturbations,
        pile_share,
        pile_segmentation,
        pile_pieces,
        labels: !no_labels,
        camera,
        ..defaults
    };
    let shard = shard.unwrap_or(Shard::WHOLE);
    let total = (0..per_class * graspcaps::classes::CLASSES.len())
        .filter(|i| shard.holds(*i))
        .count();
    let bar = views_bar(total);
    let start = std::time::Instant::now();
    let samples = dataset::generate(&objects, &spec, shard, &|| bar.inc(1))?;
    bar.finish_and_clear();
    dataset::write(&out, &samples, &objects, &spec, shard)?;
    let test = samples.iter().filter(|(_, s)| s.test).count();
    let executed: usize = samples.iter().map(|(_, s)| s.executed.len()).sum();
    let passing: usize = samples.iter().map(|(_, s)| s.passing()).sum();
    let with_grasp = samples.iter().filter(|(_, s)| s.passing() > 0).count();
    let piled = samples.iter().filter(|(_, s)| s.pile).count();
    eprintln!(
        "wrote {}: {} samples ({} train, {test} test; {piled} in piles); {executed} grasps executed, {passing} held ({:.1}%); {with_grasp} views with a grasp that held; {:.1} s on {} threads",
        out.display(),
        samples.len(),
        samples.len() - test,
        100.0 * passing as f64 / executed.max(1) as f64,
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    Ok(())
}
