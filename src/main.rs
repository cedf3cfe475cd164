//! The `graspcaps` command line.

use std::{path::PathBuf, process::ExitCode};

use clap::{Parser, Subcommand};
use graspcaps::{
    info::Info,
    log::{ReadOptions, TopicMap, TrialLog},
};

/// mimalloc keeps and reuses the large tensors every forward pass allocates, where the system
/// allocator maps and unmaps them each time (page faults were about a tenth of a paper-size
/// batch-8 pass; `examples/infer_loop.rs` ran it about 17% faster with mimalloc).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "graspcaps",
    version,
    about = "Replay, review and report robot grasping trials recorded as ROS 2 MCAP logs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List a log's channels, time span and grasp attempts, with warnings about what is wrong.
    Info {
        /// MCAP trial logs (directories are searched for *.mcap).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Topic map (TOML) overriding the contract's default topics, joint and frames.
        #[arg(long)]
        topics: Option<PathBuf>,
        /// Print one JSON object per log instead of text.
        #[arg(long)]
        json: bool,
        /// Skip validating the depth images (only locate them), as replay does.
        #[arg(long)]
        fast: bool,
        /// Ignore the summary section and scan the file linearly.
        #[arg(long)]
        linear: bool,
    },
    /// Review attempts in a terminal UI: step through them, label outcomes and true classes,
    /// watch per-class statistics. Without arguments: the sample logs in trials/.
    Review {
        logs: Vec<PathBuf>,
        /// The ONNX model for predictions (default: the bundled models/graspcaps.onnx).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Review without running the network.
        #[arg(long)]
        no_model: bool,
        #[arg(long)]
        topics: Option<PathBuf>,
    },
    /// Replay each attempt's depth frame through perception and the network: predicted class with
    /// votes, the chosen grasp and the time taken. Results are cached next to the log.
    Replay {
        log: PathBuf,
        /// The ONNX model (default: the bundled models/graspcaps.onnx).
        #[arg(long)]
        model: Option<PathBuf>,
        #[arg(long)]
        json: bool,
        /// Permutations of 1024 points per attempt (majority vote).
        #[arg(long, default_value_t = 8)]
        permutations: usize,
        /// Recompute even when a matching cache exists.
        #[arg(long)]
        no_cache: bool,
        #[arg(long)]
        topics: Option<PathBuf>,
        /// Also write the replay as a Rerun recording (.rrd) to open in the Rerun viewer
        /// (needs the `rerun` cargo feature).
        #[arg(long, value_name = "FILE.rrd")]
        rerun: Option<PathBuf>,
        /// Also stream the replay to a running Rerun viewer, e.g.
        /// rerun+http://127.0.0.1:9876/proxy (needs the `rerun` cargo feature).
        #[arg(long, value_name = "ADDR", conflicts_with = "rerun")]
        rerun_connect: Option<String>,
    },
    /// Write success reports: per-class grasp success and classification accuracy with 95%
    /// Wilson intervals per scenario and overall, confusion matrices, piles cleared, and the
    /// per-attempt table, as Markdown, HTML, CSV and JSON. Outcomes come from operator labels,
    /// else from the log.
    Report {
        /// MCAP trial logs (directories are searched for *.mcap).
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Formats to write (comma-separated).
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "md,html,csv,json"
        )]
        format: Vec<graspcaps::report::render::Format>,
        /// Models to replay and compare side by side (repeat the option; default: the bundled
        /// models/graspcaps.onnx).
        #[arg(long)]
        model: Vec<PathBuf>,
        /// Report outcomes only, without replaying any model.
        #[arg(long, conflicts_with = "model")]
        no_model: bool,
        /// Permutations of 1024 points per attempt (majority vote).
        #[arg(long, default_value_t = 8)]
        permutations: usize,
        #[arg(long)]
        topics: Option<PathBuf>,
    },
    /// Run a simulated trial and record it as a trial log.
    Simulate {
        #[arg(long, value_enum)]
        scenario: graspcaps::sim::scene::Scenario,
        #[arg(long, default_value_t = 8)]
        attempts: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output trial log (MCAP).
        #[arg(long)]
        out: PathBuf,
        /// Extra objects (TOML catalog of OBJ/STL meshes) added to the built-in ones.
        #[arg(long)]
        catalog: Option<PathBuf>,
        /// Plan grasps with this ONNX model instead of the annealing planner.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Print the attempts and the totals as one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Simulated grasp success on held-out views of the dataset, by the execution test: each
    /// model's grasp (the replay's pipeline), the annealing planner's and the oracle's, with 95%
    /// intervals and a paired test of the first two models (docs/model.md).
    Evaluate {
        /// ONNX models, repeatable (default: the bundled models/graspcaps.onnx and
        /// models/baseline.onnx).
        #[arg(long)]
        model: Vec<PathBuf>,
        /// The dataset's seed (the shipped models were trained on seed 1).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Held-out views, evenly spaced over the test split.
        #[arg(long, default_value_t = 64)]
        views: usize,
        /// Permutations of 1024 points per view (majority vote).
        #[arg(long, default_value_t = 8)]
        permutations: usize,
        /// Print the evaluation, every view included, as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Generate the grasp dataset the model is trained on: views of the catalog's objects with
    /// per-point grasp labels from the execution test (docs/dataset.md).
    Dataset(DatasetArgs),
}

// The dataset command's arguments (its help is the variant's doc comment).
#[derive(clap::Args)]
struct DatasetArgs {
    /// Output file (safetensors).
    #[arg(long)]
    out: PathBuf,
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
    /// Extra objects (TOML catalog of OBJ/STL meshes) added to the built-in ones.
    #[arg(long)]
    catalog: Option<PathBuf>,
    /// Write only shard K of N (the samples whose index is K modulo N), e.g. 0/4, for array
    /// jobs; `--merge` joins the shards into the one-run file.
    #[arg(long, value_parser = graspcaps::dataset::Shard::parse, conflicts_with = "merge")]
    shard: Option<graspcaps::dataset::Shard>,
    /// Merge these shard files (every K of one N) into --out instead of generating.
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
}

/// Expands directories into the `*.mcap` files they hold (sorted).
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: cannot list directory: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "mcap"))
                .collect();
            if found.is_empty() {
                return Err(format!("{}: no .mcap files in this directory", p.display()));
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

fn objects(
    catalog: Option<&std::path::Path>,
) -> Result<Vec<std::sync::Arc<graspcaps::sim::objects::ObjectModel>>, String> {
    let mut objects = graspcaps::sim::objects::builtin_catalog();
    if let Some(c) = catalog {
        objects.extend(graspcaps::sim::objects::load_catalog(c)?);
    }
    Ok(objects)
}

/// A progress bar over `n` views, on stderr.
fn views_bar(n: usize) -> indicatif::ProgressBar {
    indicatif::ProgressBar::new(n as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} views, {eta} left",
        )
        .expect("template"),
    )
}

fn evaluate(
    models: Vec<PathBuf>,
    seed: u64,
    views: usize,
    permutations: usize,
    json: bool,
) -> Result<(), String> {
    let paths = if models.is_empty() {
        vec![
            default_model(),
            default_model().with_file_name("baseline.onnx"),
        ]
    } else {
        models
    };
    let models = paths
        .iter()
        .map(|p| graspcaps::model::Model::load(p).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&graspcaps::model::Model> = models.iter().collect();
    let objects = objects(None)?;
    let spec = graspcaps::dataset::Spec {
        seed,
        ..Default::default()
    };
    let settings = graspcaps::grasp::Settings {
        permutations,
        ..Default::default()
    };
    let bar = views_bar(views);
    let e = graspcaps::evaluate::evaluate(
        &refs,
        &objects,
        &spec,
        views,
        &settings,
        &Default::default(),
        &|| bar.inc(1),
    );
    bar.finish_and_clear();
    let e = e?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&e).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", e.text());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn dataset(args: DatasetArgs) -> Result<(), String> {
    let DatasetArgs {
        out,
        seed,
        per_class,
        candidate_seeds,
        yaws,
        perturbations,
        catalog,
        shard,
        merge,
    } = args;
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
    let objects = objects(catalog.as_deref())?;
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
        ..defaults
    };
    let shard = shard.unwrap_or(Shard::WHOLE);
    let total = (0..per_class * graspcaps::sim::objects::CLASSES.len())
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
    eprintln!(
        "wrote {}: {} samples ({} train, {test} test); {executed} grasps executed, {passing} held ({:.1}%); {with_grasp} views with a grasp that held; {:.1} s on {} threads",
        out.display(),
        samples.len(),
        samples.len() - test,
        100.0 * passing as f64 / executed.max(1) as f64,
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    Ok(())
}

fn simulate(
    scenario: graspcaps::sim::scene::Scenario,
    attempts: u32,
    seed: u64,
    out: PathBuf,
    catalog: Option<PathBuf>,
    model: Option<PathBuf>,
    json: bool,
) -> Result<(), String> {
    use graspcaps::sim::trial::{self, AnnealingPlanner, ModelPlanner, Planner};
    let spec = trial::TrialSpec {
        scenario,
        attempts,
        seed,
        objects: objects(catalog.as_deref())?,
    };
    let mut planner: Box<dyn Planner> = match model {
        Some(m) => Box::new(ModelPlanner {
            model: graspcaps::model::Model::load(&m).map_err(|e| e.to_string())?,
            settings: Default::default(),
        }),
        None => Box::new(AnnealingPlanner::default()),
    };
    let file = std::fs::File::create(&out)
        .map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
    let start = std::time::Instant::now();
    let (_, results) = trial::run(std::io::BufWriter::new(file), &spec, planner.as_mut())?;
    let ok = results
        .iter()
        .filter(|r| r.outcome == graspcaps::log::Outcome::Success)
        .count();
    let seconds = start.elapsed().as_secs_f64();
    if json {
        let rate = graspcaps::review::stats::Rate::of(ok as u32, results.len() as u32);
        let attempts: Vec<serde_json::Value> = results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "attempt": r.attempt,
                    "class": r.class,
                    "object_id": r.object_id,
                    "outcome": r.outcome.to_string(),
                    "reason": r.reason,
                    "planned_quality": r.quality,
                })
            })
            .collect();
        let summary = serde_json::json!({
            "log": out.display().to_string(),
            "scenario": scenario.name(),
            "seed": seed,
            "planner": planner.name(),
            "success": rate,
            "seconds": seconds,
            "attempts": attempts,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    for r in &results {
        println!(
            "attempt {:>3}  {:<20} {:<10} {:<8} {}{}",
            r.attempt,
            r.class,
            r.object_id,
            r.outcome.to_string(),
            r.reason,
            r.quality
                .map_or(String::new(), |q| format!(" (planned quality {q:.2})"))
        );
    }
    println!(
        "{}: {} {} attempts with the {} planner, {ok} succeeded ({:.0}%), in {seconds:.1} s",
        out.display(),
        results.len(),
        scenario.name(),
        planner.name(),
        100.0 * ok as f64 / results.len().max(1) as f64,
    );
    Ok(())
}

/// The bundled model: `models/graspcaps.onnx` under the working directory, else in the source tree.
fn default_model() -> PathBuf {
    let here = PathBuf::from("models/graspcaps.onnx");
    if here.exists() {
        here
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/graspcaps.onnx")
    }
}

fn load_topics(topics: Option<PathBuf>) -> Result<TopicMap, String> {
    Ok(topics
        .map(|p| TopicMap::load(&p))
        .transpose()
        .map_err(|e| e.to_string())?
        .unwrap_or_default())
}

/// Where `replay` sends a Rerun recording, if anywhere.
#[cfg(feature = "rerun")]
type RerunSink = graspcaps::rerun_export::Sink;
#[cfg(not(feature = "rerun"))]
type RerunSink = ();

fn rerun_sink(file: Option<PathBuf>, connect: Option<String>) -> Result<Option<RerunSink>, String> {
    #[cfg(feature = "rerun")]
    {
        use graspcaps::rerun_export::Sink;
        Ok(file.map(Sink::File).or(connect.map(Sink::Connect)))
    }
    #[cfg(not(feature = "rerun"))]
    match (file, connect) {
        (None, None) => Ok(None),
        _ => Err("this graspcaps was built without Rerun support; rebuild with `cargo build --release --features rerun`".into()),
    }
}

#[allow(clippy::too_many_arguments)]
fn replay(
    log: PathBuf,
    model: Option<PathBuf>,
    json: bool,
    permutations: usize,
    no_cache: bool,
    topics: Option<PathBuf>,
    rerun: Option<RerunSink>,
) -> Result<(), String> {
    use graspcaps::{grasp::Settings, model::Model, replay};
    let options = ReadOptions {
        topics: load_topics(topics)?,
        ..Default::default()
    };
    let log = TrialLog::open(&log, &options).map_err(|e| e.to_string())?;
    let model = Model::load(&model.unwrap_or_else(default_model)).map_err(|e| e.to_string())?;
    let settings = Settings {
        permutations,
        ..Settings::default()
    };
    let show = !json && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let r = replay::replay(&log, &model, &settings, 1, !no_cache, &mut |done, total| {
        if show {
            eprint!("\rreplaying {done}/{total} attempts");
        }
    });
    if show {
        eprintln!();
    }
    #[cfg(feature = "rerun")]
    if let Some(sink) = &rerun {
        use graspcaps::rerun_export;
        let rec = rerun_export::open(sink)?;
        let done = rerun_export::export(&rec, &log, &r)?;
        rerun_export::finish(&rec, std::time::Duration::from_secs(10))?;
        for p in &done.problems {
            eprintln!("rerun: {p}");
        }
        eprintln!(
            "rerun: {} attempts, {} entities, {} log calls -> {}",
            done.attempts,
            done.entities.len(),
            done.calls,
            match sink {
                rerun_export::Sink::File(p) => p.display().to_string(),
                rerun_export::Sink::Connect(a) => a.clone(),
            }
        );
    }
    #[cfg(not(feature = "rerun"))]
    let _ = rerun;
    if json {
        let attempts: Vec<serde_json::Value> = r
            .attempts
            .iter()
            .map(|a| {
                serde_json::json!({
                    "attempt": a.attempt,
                    "predicted_class": a.predicted_class,
                    "votes": a.votes.iter().map(|(c, n)| (c.clone(), serde_json::json!(n))).collect::<serde_json::Map<_, _>>(),
                    "grasp": a.grasp,
                    "problem": a.problem,
                    "ms": a.ms,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"model": r.model, "model_sha256": r.model_sha256, "attempts": attempts})
        );
        return Ok(());
    }
    println!(
        "{} with {} ({} {}, held-out accuracy {})",
        log.path().display(),
        r.model,
        model.meta.arch,
        model.meta.preset,
        model
            .meta
            .test_accuracy
            .map_or("unknown".into(), |a| format!("{:.1}%", a * 100.0))
    );
    for (a, rec) in r.attempts.iter().zip(&log.attempts) {
        // The grasped object's class when the log names it, else every recorded class.
        let grasped = rec
            .object_id
            .as_ref()
            .and_then(|id| rec.objects.iter().find(|o| &o.id == id));
        let truth = match grasped {
            Some(o) => o.class.clone(),
            None if rec.classes.is_empty() => "-".to_string(),
            None => rec.classes.join(","),
        };
        let votes: Vec<String> = a
            .votes
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(c, n)| format!("{c} {n}"))
            .collect();
        print!(
            "  attempt {:>3}  true {truth:<20} predicted {:<20} votes [{}]",
            a.attempt,
            a.predicted_class.as_deref().unwrap_or("-"),
            votes.join(", ")
        );
        match &a.grasp {
            Some(g) => print!(
                "  grasp ({:.3}, {:.3}, {:.3}) m q ({:.3}, {:.3}, {:.3}, {:.3}) width {:.3} m quality {:.2}{}",
                g.position[0],
                g.position[1],
                g.position[2],
                g.orientation_xyzw[0],
                g.orientation_xyzw[1],
                g.orientation_xyzw[2],
                g.orientation_xyzw[3],
                g.width,
                g.quality,
                if g.fallback_rank > 0 {
                    format!(" (fallback {})", g.fallback_rank)
                } else {
                    String::new()
                }
            ),
            None => print!("  no grasp"),
        }
        if let Some(p) = &a.problem {
            print!("  ({p})");
        }
        println!("  {:.0} ms", a.ms);
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn report(
    logs: Vec<PathBuf>,
    out: PathBuf,
    formats: Vec<graspcaps::report::render::Format>,
    models: Vec<PathBuf>,
    no_model: bool,
    permutations: usize,
    topics: Option<PathBuf>,
) -> Result<(), String> {
    use graspcaps::{grasp::Settings, report};
    let options = ReadOptions {
        topics: load_topics(topics)?,
        ..Default::default()
    };
    let models = match (no_model, models.is_empty()) {
        (true, _) => vec![],
        (false, true) => vec![default_model()],
        (false, false) => models,
    };
    let settings = Settings {
        permutations,
        ..Settings::default()
    };
    let show = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let g = report::gather::gather(
        &expand(&logs)?,
        &models,
        &options,
        &settings,
        &mut |m, d, n| {
            if show {
                eprint!("\rreplaying with {m}: {d}/{n} attempts");
            }
        },
    )?;
    if show && !models.is_empty() {
        eprintln!();
    }
    let r = g.report(report::Tolerance::default());
    for path in report::gather::write(&r, &out, &formats)? {
        println!("wrote {}", path.display());
    }
    println!(
        "{} attempts; grasp success {}",
        r.attempts.len(),
        report::render::rate(&r.success.overall.rate)
    );
    for m in &r.per_model {
        println!(
            "  {}: classification {}",
            m.model,
            report::render::rate(&m.accuracy)
        );
    }
    Ok(())
}

fn review(
    logs: Vec<PathBuf>,
    model: Option<PathBuf>,
    no_model: bool,
    topics: Option<PathBuf>,
) -> Result<(), String> {
    let logs = if logs.is_empty() {
        let here = PathBuf::from("trials");
        vec![if here.is_dir() {
            here
        } else {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("trials")
        }]
    } else {
        logs
    };
    let options = ReadOptions {
        topics: load_topics(topics)?,
        ..Default::default()
    };
    let opened = expand(&logs)?
        .iter()
        .map(|p| TrialLog::open(p, &options).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    if !std::io::IsTerminal::is_terminal(&std::io::stdout()) {
        return Err("review needs a terminal (stdout is not a TTY)".into());
    }
    let model = if no_model {
        None
    } else {
        Some(model.unwrap_or_else(default_model))
    };
    graspcaps::review::run(opened, model)
}

/// Exit status of a command: failure with its message on stderr.
fn finish(result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    // SAFETY: first thing in main, before any other thread.
    unsafe { graspcaps::model::keep_freed_memory() };
    let cli = Cli::parse();
    match cli.command {
        Command::Review {
            logs,
            model,
            no_model,
            topics,
        } => finish(review(logs, model, no_model, topics)),
        Command::Replay {
            log,
            model,
            json,
            permutations,
            no_cache,
            topics,
            rerun,
            rerun_connect,
        } => finish(
            rerun_sink(rerun, rerun_connect)
                .and_then(|sink| replay(log, model, json, permutations, no_cache, topics, sink)),
        ),
        Command::Report {
            logs,
            out,
            format,
            model,
            no_model,
            permutations,
            topics,
        } => finish(report(
            logs,
            out,
            format,
            model,
            no_model,
            permutations,
            topics,
        )),
        Command::Simulate {
            scenario,
            attempts,
            seed,
            out,
            catalog,
            model,
            json,
        } => finish(simulate(
            scenario, attempts, seed, out, catalog, model, json,
        )),
        Command::Evaluate {
            model,
            seed,
            views,
            permutations,
            json,
        } => finish(evaluate(model, seed, views, permutations, json)),
        Command::Dataset(args) => finish(dataset(args)),
        Command::Info {
            logs,
            topics,
            json,
            fast,
            linear,
        } => {
            let topics = match topics.map(|p| TopicMap::load(&p)).transpose() {
                Ok(t) => t.unwrap_or_default(),
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let files = match expand(&logs) {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let options = ReadOptions {
                topics,
                validate_all: !fast,
                force_linear: linear,
                ..Default::default()
            };
            let mut failed = false;
            for f in files {
                match TrialLog::open(&f, &options) {
                    Ok(log) => {
                        let info = Info::of(&log);
                        if json {
                            println!("{}", info.to_json());
                        } else {
                            print!("{}", info.to_text());
                        }
                    }
                    Err(e) => {
                        eprintln!("error: {e}");
                        failed = true;
                    }
                }
            }
            if failed {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}
