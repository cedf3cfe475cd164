//! The real-frame benchmark (`graspcaps evaluate --real DIR`): contract logs made from real depth
//! frames (`tests/data/real-frames/`, one attempt per object the person marked, each with a
//! `grasp` event at the object) replayed as `graspcaps replay` replays them, and scored against
//! the masks a person drew (`NAME.mask.png` beside `NAME.mcap`: pixel value k where attempt k's
//! object is).
//!
//! Per object: the class each model predicts against the person's (objects whose shape fits no
//! class, `fit: none`, count for the segments only), and whether the segment replay classified
//! is the whole object and nothing else: on the grid of pixels perception took a point from, at
//! least [`WHOLE`] of the mask's pixels with a reading are in the segment (recall) and at least
//! [`WHOLE`] of the segment's pixels are in the mask (precision). Per frame: the target replay
//! picks when the log says nothing of the grasp (as a log without a `grasp` event), which must
//! lie on an object a person marked ([`ON_OBJECT`] of its pixels). Per attempt: the time. A log
//! with a topic map beside it (`NAME.topics.toml`) is read with it, as a rig's would be.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use serde::Serialize;

use crate::{
    grasp::Settings,
    log::{Attempt, LogError, ReadOptions, TopicMap, TrialLog},
    model::Model,
    replay::{self, Replayed},
    stats::Rate,
};

/// Share of the mask in the segment, and of the segment in the mask, for a segment to be the
/// whole object and nothing else.
pub const WHOLE: f64 = 0.8;
/// Share of the segment in the mask for a right name to be the object's own
/// ([`ModelSummary::clutter_named_own`]).
pub const OWN_SEGMENT: f64 = 0.5;
/// Share of a target's pixels that must lie on some marked object for it to be one.
pub const ON_OBJECT: f64 = 0.5;
/// The largest mask a benchmark reads (pixels a side).
pub const MAX_MASK_SIDE: u32 = 8192;

/// Why the benchmark could not run on a folder.
#[derive(Debug, thiserror::Error)]
pub enum RealError {
    #[error("{}: {source}", .dir.display())]
    ReadDir {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: no .mcap logs to score", .0.display())]
    NoLogs(PathBuf),
    #[error("{}: {source}", .path.display())]
    Log { path: PathBuf, source: LogError },
    #[error("{}: {problem}", .path.display())]
    Mask { path: PathBuf, problem: String },
    #[error("{}: attempt {attempt}: {problem}", .path.display())]
    Truth {
        path: PathBuf,
        attempt: u32,
        problem: String,
    },
}

/// A person's mask of a frame: per pixel, the attempt whose object is there (0: none).
#[derive(Debug, Clone)]
pub struct Mask {
    pub width: u32,
    pub height: u32,
    pub labels: Vec<u8>,
}

impl Mask {
    pub fn at(&self, (u, v): (u32, u32)) -> u8 {
        if u < self.width && v < self.height {
            self.labels[(v * self.width + u) as usize]
        } else {
            0
        }
    }
}

/// Reads an 8-bit greyscale mask, its size checked before its pixels are allocated.
pub fn read_mask(path: &Path) -> Result<Mask, RealError> {
    let bad = |problem: String| RealError::Mask {
        path: path.to_owned(),
        problem,
    };
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder
        .read_info()
        .map_err(|e| bad(format!("not a PNG mask: {e}")))?;
    let info = reader.info();
    let (width, height) = (info.width, info.height);
    if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Eight {
        return Err(bad(format!(
            "a mask is 8-bit greyscale, this is {:?} at {:?} bits",
            info.color_type, info.bit_depth
        )));
    }
    if width > MAX_MASK_SIDE || height > MAX_MASK_SIDE {
        return Err(bad(format!(
            "{width}x{height} is larger than a mask may be ({MAX_MASK_SIDE} a side)"
        )));
    }
    let mut labels = vec![0u8; (width * height) as usize];
    reader
        .next_frame(&mut labels)
        .map_err(|e| bad(format!("cut off or damaged: {e}")))?;
    Ok(Mask {
        width,
        height,
        labels,
    })
}

/// How a segment covers its object's mask, on the grid of pixels perception took points from.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Coverage {
    /// The segment's pixels, the mask's pixels with a reading on the grid, and both.
    pub segment: usize,
    pub mask: usize,
    pub both: usize,
    /// both / segment, both / mask (0 where the divisor is).
    pub precision: f64,
    pub recall: f64,
    /// The whole object and nothing else: precision and recall both at least [`WHOLE`].
    pub whole: bool,
}

/// The coverage of `label`'s mask by `segment` (pixels), on the grid of every `stride`-th pixel
/// with a reading (`has_reading`).
pub fn coverage(
    segment: &[(u32, u32)],
    mask: &Mask,
    label: u8,
    stride: u32,
    has_reading: impl Fn(u32, u32) -> bool,
) -> Coverage {
    let stride = stride.max(1);
    let mut truth = 0;
    for v in (0..mask.height).step_by(stride as usize) {
        for u in (0..mask.width).step_by(stride as usize) {
            if mask.at((u, v)) == label && has_reading(u, v) {
                truth += 1;
            }
        }
    }
    let both = segment.iter().filter(|p| mask.at(**p) == label).count();
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (precision, recall) = (ratio(both, segment.len()), ratio(both, truth));
    Coverage {
        segment: segment.len(),
        mask: truth,
        both,
        precision,
        recall,
        whole: precision >= WHOLE && recall >= WHOLE,
    }
}

/// One model's answer for an object.
#[derive(Debug, Clone, Serialize)]
pub struct Named {
    pub predicted: Option<String>,
    /// Why there is no prediction.
    pub problem: Option<String>,
    pub right: bool,
    pub ms: f64,
}

/// One marked object of one frame.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectScore {
    pub frame: String,
    pub attempt: u32,
    pub scenario: String,
    pub width: u32,
    pub height: u32,
    pub name: String,
    /// The person's class, and how well it fits the object (good, loose or none).
    pub class: String,
    pub fit: String,
    /// The segment replay classified, against the object's mask (the same for every model: the
    /// grasp event picks it).
    pub segment: Coverage,
    /// Per model, in the order of [`RealEvaluation::models`].
    pub models: Vec<Named>,
}

impl ObjectScore {
    /// Whether the object counts for the classes (its shape fits a class).
    pub fn has_class(&self) -> bool {
        self.fit != "none"
    }
}

/// One model's target in a frame replayed as if no grasp event said what the robot went for.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// The marked object most of the target lies on, if any, and the share of the target's
    /// pixels on any marked object.
    pub object: Option<String>,
    pub on_objects: f64,
    pub ok: bool,
    pub predicted: Option<String>,
    pub problem: Option<String>,
    pub ms: f64,
}

/// One frame's targets without a grasp event.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTargets {
    pub frame: String,
    pub scenario: String,
    pub models: Vec<Target>,
}

/// Time per attempt at one frame size, one model.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub width: u32,
    pub height: u32,
    pub attempts: usize,
    pub mean_ms: f64,
    pub max_ms: f64,
}

/// One model's figures over the folder.
#[derive(Debug, Clone, Serialize)]
pub struct ModelSummary {
    pub model: String,
    pub isolated_named: Rate,
    pub clutter_named: Rate,
    /// Clutter objects named right by a segment that is mostly that object (at least
    /// [`OWN_SEGMENT`] of it in the mask): a right name on a neighbour's segment does not count.
    pub clutter_named_own: Rate,
    pub targets_on_objects: Rate,
    pub timing: Vec<Timing>,
}

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct RealEvaluation {
    pub dir: String,
    pub models: Vec<String>,
    pub frames: usize,
    pub objects: Vec<ObjectScore>,
    pub targets: Vec<FrameTargets>,
    /// Segments that are the whole object, isolated and cluttered frames (model-independent).
    pub isolated_whole: Rate,
    pub clutter_whole: Rate,
    pub summary: Vec<ModelSummary>,
}

/// The logs of `dir` (`*.mcap`, by name), each with its mask.
pub fn logs(dir: &Path) -> Result<Vec<(PathBuf, PathBuf)>, RealError> {
    let read = std::fs::read_dir(dir).map_err(|source| RealError::ReadDir {
        dir: dir.to_owned(),
        source,
    })?;
    let mut out: Vec<(PathBuf, PathBuf)> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .map(|p| {
            let mask = p.with_extension("mask.png");
            (p, mask)
        })
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(RealError::NoLogs(dir.to_owned()));
    }
    Ok(out)
}

/// The topic map a rig keeps beside a log (`NAME.topics.toml`, as `--topics` takes it: its
/// workspace bounds what may be the target); the contract's default where there is none.
pub fn topics_beside(log: &Path) -> Result<TopicMap, RealError> {
    let path = log.with_extension("topics.toml");
    if !path.exists() {
        return Ok(TopicMap::default());
    }
    TopicMap::load(&path).map_err(|source| RealError::Log { path, source })
}

/// The marked object of attempt `a`: its name, class and fit.
fn truth(path: &Path, a: &Attempt) -> Result<(String, String, String), RealError> {
    let problem = |problem: &str| RealError::Truth {
        path: path.to_owned(),
        attempt: a.attempt,
        problem: problem.into(),
    };
    let id = a
        .object_id
        .as_deref()
        .ok_or_else(|| problem("attempt_end names no object_id: nothing to score against"))?;
    let o = a
        .objects
        .iter()
        .find(|o| o.id == id)
        .ok_or_else(|| problem(&format!("object {id} is not among attempt_start's objects")))?;
    let text = |k: &str| o.extra.get(k).and_then(|v| v.as_str()).map(str::to_owned);
    Ok((
        text("name").unwrap_or_else(|| id.to_owned()),
        o.class.clone(),
        text("fit").unwrap_or_else(|| "good".into()),
    ))
}

/// Scores every log of `dir` with each of `models` (named by `names`), replaying as `replay`
/// does with `settings` and `seed`; `progress` is called after each replayed attempt.
pub fn evaluate(
    dir: &Path,
    models: &[&Model],
    names: &[String],
    settings: &Settings,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<RealEvaluation, RealError> {
    let mut objects = Vec::new();
    let mut targets = Vec::new();
    let files = logs(dir)?;
    for (path, mask_path) in &files {
        let log_error = |source| RealError::Log {
            path: path.clone(),
            source,
        };
        let options = ReadOptions {
            topics: topics_beside(path)?,
            ..ReadOptions::default()
        };
        let log = TrialLog::open(path, &options).map_err(log_error)?;
        let mask = read_mask(mask_path)?;
        let frame = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut names_by_label = BTreeMap::new();
        for a in &log.attempts {
            let (name, class, fit) = truth(path, a)?;
            names_by_label.insert(a.attempt as u8, name.clone());
            let depth = log.depth_image(a).map_err(log_error)?;
            if (depth.width, depth.height) != (mask.width, mask.height) {
                return Err(RealError::Mask {
                    path: mask_path.clone(),
                    problem: format!(
                        "the mask is {}x{} but attempt {}'s depth frame is {}x{}",
                        mask.width, mask.height, a.attempt, depth.width, depth.height
                    ),
                });
            }
            let reading = |u: u32, v: u32| depth.has_reading(u, v);
            let mut segment = None;
            let mut named = Vec::new();
            for model in models {
                let r =
                    replay::attempt_on(&log, a, a.executed_grasp.as_ref(), model, settings, seed);
                progress();
                segment.get_or_insert_with(|| {
                    coverage(&r.segment_pixels, &mask, a.attempt as u8, r.stride, reading)
                });
                let predicted = r.replay.predicted_class.clone();
                named.push(Named {
                    right: predicted.as_deref() == Some(class.as_str()),
                    predicted,
                    problem: r.replay.problem.clone(),
                    ms: r.replay.ms,
                });
            }
            objects.push(ObjectScore {
                frame: frame.clone(),
                attempt: a.attempt,
                scenario: a.scenario.clone().unwrap_or_default(),
                width: depth.width,
                height: depth.height,
                name,
                class,
                fit,
                segment: segment.unwrap_or_default(),
                models: named,
            });
        }
        // The frame as a log without a grasp event would give it: the first attempt, no target.
        if let Some(a) = log.attempts.first() {
            let mut per_model = Vec::new();
            for model in models {
                let r = replay::attempt_on(&log, a, None, model, settings, seed);
                progress();
                per_model.push(target(&r, &mask, &names_by_label));
            }
            targets.push(FrameTargets {
                frame: frame.clone(),
                scenario: a.scenario.clone().unwrap_or_default(),
                models: per_model,
            });
        }
    }
    let count = |pick: &dyn Fn(&ObjectScore) -> bool, hit: &dyn Fn(&ObjectScore) -> bool| {
        let chosen: Vec<&ObjectScore> = objects.iter().filter(|o| pick(o)).collect();
        Rate::of(
            chosen.iter().filter(|o| hit(o)).count() as u32,
            chosen.len() as u32,
        )
    };
    let isolated = |o: &ObjectScore| o.scenario != "pile";
    let summary = names
        .iter()
        .enumerate()
        .map(|(m, name)| ModelSummary {
            model: name.clone(),
            isolated_named: count(&|o| isolated(o) && o.has_class(), &|o| o.models[m].right),
            clutter_named: count(&|o| !isolated(o) && o.has_class(), &|o| o.models[m].right),
            clutter_named_own: count(&|o| !isolated(o) && o.has_class(), &|o| {
                o.models[m].right && o.segment.precision >= OWN_SEGMENT
            }),
            targets_on_objects: Rate::of(
                targets.iter().filter(|t| t.models[m].ok).count() as u32,
                targets.len() as u32,
            ),
            timing: timing(&objects, &targets, m),
        })
        .collect();
    Ok(RealEvaluation {
        dir: dir.display().to_string(),
        models: names.to_vec(),
        frames: files.len(),
        isolated_whole: count(&isolated, &|o| o.segment.whole),
        clutter_whole: count(&|o| !isolated(o), &|o| o.segment.whole),
        objects,
        targets,
        summary,
    })
}

/// What a target replay picked lies on.
fn target(r: &Replayed, mask: &Mask, names: &BTreeMap<u8, String>) -> Target {
    let mut on: BTreeMap<u8, usize> = BTreeMap::new();
    for p in &r.segment_pixels {
        let l = mask.at(*p);
        if l != 0 {
            *on.entry(l).or_default() += 1;
        }
    }
    let total: usize = on.values().sum();
    let share = if r.segment_pixels.is_empty() {
        0.0
    } else {
        total as f64 / r.segment_pixels.len() as f64
    };
    let most = on.iter().max_by_key(|(_, n)| **n).map(|(l, _)| *l);
    Target {
        object: most.and_then(|l| names.get(&l).cloned()),
        on_objects: share,
        ok: share >= ON_OBJECT,
        predicted: r.replay.predicted_class.clone(),
        problem: r.replay.problem.clone(),
        ms: r.replay.ms,
    }
}

/// Model `m`'s time per attempt by frame size, every replayed attempt counted.
fn timing(objects: &[ObjectScore], targets: &[FrameTargets], m: usize) -> Vec<Timing> {
    let mut by_size: BTreeMap<(u32, u32), Vec<f64>> = BTreeMap::new();
    for o in objects {
        by_size
            .entry((o.width, o.height))
            .or_default()
            .push(o.models[m].ms);
    }
    let size_of: BTreeMap<&str, (u32, u32)> = objects
        .iter()
        .map(|o| (o.frame.as_str(), (o.width, o.height)))
        .collect();
    for t in targets {
        if let Some(size) = size_of.get(t.frame.as_str()) {
            by_size.entry(*size).or_default().push(t.models[m].ms);
        }
    }
    by_size
        .into_iter()
        .map(|((width, height), ms)| Timing {
            width,
            height,
            attempts: ms.len(),
            mean_ms: ms.iter().sum::<f64>() / ms.len() as f64,
            max_ms: ms.iter().copied().fold(0.0, f64::max),
        })
        .collect()
}

impl RealEvaluation {
    /// The evaluation as `evaluate --real` prints it.
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Real frames in {}: {} logs, {} marked objects; models {}",
            self.dir,
            self.frames,
            self.objects.len(),
            self.models.join(", ")
        );
        let _ = writeln!(
            s,
            "\nEach marked object (target given by its grasp event); segment: share of the segment in the mask / of the mask in the segment, whole when both >= {WHOLE}"
        );
        let mut header = format!(
            "{:<26} {:>2}  {:<34} {:<26} {:<17}",
            "frame", "#", "object", "class (fit)", "segment"
        );
        for m in &self.models {
            let _ = write!(header, " {:<20}", m);
        }
        let _ = writeln!(s, "{header}");
        for o in &self.objects {
            let seg = format!(
                "{} {:.2}/{:.2}",
                if o.segment.whole { "whole" } else { "part " },
                o.segment.precision,
                o.segment.recall
            );
            let mut line = format!(
                "{:<26} {:>2}  {:<34} {:<26} {:<17}",
                o.frame,
                o.attempt,
                clip(&o.name, 34),
                format!("{} ({})", o.class, o.fit),
                seg
            );
            for n in &o.models {
                let _ = write!(line, " {:<20}", answer(n, o.has_class()));
            }
            let _ = writeln!(s, "{}", line.trim_end());
        }
        let _ = writeln!(
            s,
            "\nEach frame without a grasp event (replay's own choice of target): the object it lies on, share of its pixels on a marked object"
        );
        for t in &self.targets {
            let mut line = format!("{:<26} {:<8}", t.frame, t.scenario);
            for (m, x) in self.models.iter().zip(&t.models) {
                let what = match (&x.object, &x.problem) {
                    (_, Some(p)) if x.predicted.is_none() => format!("no target: {p}"),
                    (Some(o), _) if x.ok => format!("{} ({:.2})", clip(o, 28), x.on_objects),
                    _ => format!("NOT AN OBJECT ({:.2})", x.on_objects),
                };
                let _ = write!(line, "  {m}: {what}");
            }
            let _ = writeln!(s, "{line}");
        }
        let _ = writeln!(s, "\nSummary");
        let row = |s: &mut String, indent: usize, label: &str, r: &Rate, after: &str| {
            let w = 36usize.saturating_sub(indent);
            let _ = writeln!(s, "{:indent$}{label:<w$}{}{after}", "", rate(r));
        };
        row(
            &mut s,
            2,
            "segments whole, isolated frames",
            &self.isolated_whole,
            "",
        );
        row(
            &mut s,
            2,
            "segments whole, cluttered frames",
            &self.clutter_whole,
            "",
        );
        for m in &self.summary {
            let _ = writeln!(s, "  {}:", m.model);
            row(
                &mut s,
                4,
                "isolated objects named right",
                &m.isolated_named,
                "",
            );
            row(
                &mut s,
                4,
                "clutter objects named right",
                &m.clutter_named,
                "",
            );
            row(
                &mut s,
                6,
                "on a segment mostly theirs",
                &m.clutter_named_own,
                "",
            );
            row(
                &mut s,
                4,
                "targets on a marked object",
                &m.targets_on_objects,
                " (frames without a grasp event)",
            );
            for t in &m.timing {
                let _ = writeln!(
                    s,
                    "    time per attempt {:>4}x{:<4}     mean {:.0} ms, slowest {:.0} ms ({} attempts)",
                    t.width, t.height, t.mean_ms, t.max_ms, t.attempts
                );
            }
        }
        s
    }
}

/// `text` at most `n` characters long.
fn clip(text: &str, n: usize) -> String {
    if text.chars().count() <= n {
        text.to_owned()
    } else {
        text.chars().take(n - 1).chain(['~']).collect()
    }
}

/// A model's answer as the table shows it.
fn answer(n: &Named, counts: bool) -> String {
    match &n.predicted {
        None => "-".into(),
        Some(p) if !counts => format!("{p} (n/a)"),
        Some(p) if n.right => format!("{p} ok"),
        Some(p) => format!("{p} WRONG"),
    }
}

/// A rate as `k/n (p%)`, to a tenth of a percent: 28 of 33 is 84.8%, under a goal of 85%, and
/// must not print as 85%.
fn rate(r: &Rate) -> String {
    match r.rate {
        Some(p) => format!("{}/{} ({:.1}%)", r.successes, r.attempts, 100.0 * p),
        None => "-".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_just_under_a_goal_does_not_print_as_the_goal() {
        assert_eq!(rate(&Rate::of(28, 33)), "28/33 (84.8%)");
        assert_eq!(rate(&Rate::of(0, 0)), "-");
    }

    fn mask() -> Mask {
        // A 4x4 frame, object 1 in the left half, object 2 in the bottom right corner.
        let labels = vec![1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 2, 1, 1, 2, 2];
        Mask {
            width: 4,
            height: 4,
            labels,
        }
    }

    #[test]
    fn a_segment_is_whole_only_with_its_object_and_little_else() {
        let m = mask();
        let all = |_, _| true;
        let left: Vec<(u32, u32)> = (0..4).flat_map(|v| [(0, v), (1, v)]).collect();
        let c = coverage(&left, &m, 1, 1, all);
        assert_eq!((c.segment, c.mask, c.both), (8, 8, 8));
        assert!(c.whole);
        // Half the object: precise but not whole.
        let c = coverage(&left[..4], &m, 1, 1, all);
        assert!((c.recall - 0.5).abs() < 1e-12 && c.precision == 1.0 && !c.whole);
        // The object and a tail of four more pixels: whole but not only the object.
        let mut tail = left.clone();
        tail.extend([(2, 0), (3, 0), (2, 1), (3, 1)]);
        let c = coverage(&tail, &m, 1, 1, all);
        assert!(c.recall == 1.0 && c.precision < WHOLE && !c.whole);
        // Pixels without a reading are not the segment's to find; stride 2 keeps every other.
        let c = coverage(&left, &m, 1, 1, |u, _| u == 0);
        assert_eq!(c.mask, 4);
        let c = coverage(&[(0, 0), (0, 2)], &m, 1, 2, all);
        assert_eq!((c.mask, c.both), (2, 2));
        assert!(c.whole);
        // An empty segment covers nothing.
        let c = coverage(&[], &m, 2, 1, all);
        assert!(c.precision == 0.0 && c.recall == 0.0 && !c.whole);
    }

    #[test]
    fn a_target_is_on_the_object_most_of_it_lies_on() {
        let m = mask();
        let names = BTreeMap::from([(1, "mug".to_string()), (2, "box".to_string())]);
        let r = |pixels: Vec<(u32, u32)>| Replayed {
            segment_pixels: pixels,
            stride: 1,
            ..Default::default()
        };
        let t = target(&r(vec![(3, 3), (2, 3), (3, 2), (0, 0)]), &m, &names);
        assert_eq!(t.object.as_deref(), Some("box"));
        assert!(t.ok && (t.on_objects - 1.0).abs() < 1e-12);
        let t = target(&r(vec![(3, 0), (2, 0), (2, 1), (0, 0)]), &m, &names);
        assert!(!t.ok && (t.on_objects - 0.25).abs() < 1e-12);
        let t = target(&r(vec![]), &m, &names);
        assert!(!t.ok && t.object.is_none());
    }
}
