//! A lab's own labelled trials as a fine-tuning set (`graspcaps export-training`).
//!
//! Every attempt with an outcome, a true class and an executed grasp becomes one view: the segment
//! perception cuts for it exactly as replay cuts it ([`replay::target`], the segment the executed
//! grasp took), prepared as inference prepares it (1024 points in the canonical order, the
//! segment geometry against the table perception found), labelled with its class and with the
//! executed grasp at the point its approach meets. The outcome and the class are the operator's
//! label where there is one, else what the log recorded ([`summary::outcome`],
//! [`summary::true_class`]); the file says which for each view. Held-out views are whole logs
//! ([`holdout`]), never single attempts, so no view of a held-out log trains.
//!
//! The file has the dataset's layout (`docs/dataset.md`) under its own format,
//! [`FORMAT`], with the tensors a fine-tuning loss needs beside it.

use std::{
    collections::{BTreeMap, HashMap},
    path::Path,
};

use parry3d::math::{Pose, Vector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

use crate::{
    classes::{CLASSES, class_index},
    dataset::{self, ASSOC_RADIUS, Labelled, Sample},
    geom,
    grasp::Settings,
    labels::{
        journal::Label,
        summary::{self, Source},
    },
    log::{Attempt, Outcome, TrialLog},
    perception::prepare,
    replay,
};

/// The format of an exported file: the dataset's layout (format 3) plus `outcome`,
/// `labelled_by`, `geometry`, `executed_grasp` and `executed_point` (`docs/dataset.md`).
pub const FORMAT: &str = "graspcaps-attempts-1";

#[derive(Debug, Error)]
pub enum TrainingError {
    #[error("no attempt could be exported (each has a reason in the summary)")]
    NothingToExport,
    #[error(transparent)]
    Dataset(#[from] dataset::DatasetError),
}

/// One exported attempt.
#[derive(Debug, Clone)]
pub struct View {
    pub sample: Sample,
    /// Index into the export's logs.
    pub log: usize,
    pub attempt: u32,
    pub outcome: Outcome,
    /// Where the outcome came from (the true class's source is the same label where it has one).
    pub labelled_by: Source,
    /// The segment geometry the model takes beside the points ([`prepare::geometry`]).
    pub geometry: [f32; 6],
    /// The executed grasp: quaternion x, y, z, w (w >= 0; gripper frame in the base frame), width (m).
    pub executed_grasp: [f32; 5],
    /// Index into the view's 1024 points of the point its approach meets.
    pub executed_point: usize,
}

/// Why an attempt was not exported.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Skipped {
    pub log: String,
    pub attempt: u32,
    pub reason: String,
}

/// The held-out logs: a share `share` of them (rounded, at least one and not all of two or more
/// when the share is positive; none of one), chosen by a hash of each log's content fingerprint, so the choice does not depend
/// on the order or the names the logs were given.
pub fn holdout(fingerprints: &[&str], share: f64) -> Vec<bool> {
    let n = fingerprints.len();
    // One log is never held out whole: nothing would be left to train on.
    let take = if n < 2 {
        0
    } else if share > 0.0 {
        ((share.clamp(0.0, 1.0) * n as f64).round() as usize).clamp(1, n - 1)
    } else {
        0
    };
    let hash = |s: &str| {
        // FNV-1a: stable across runs and platforms.
        s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
        })
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|i| (hash(fingerprints[*i]), *i));
    let mut out = vec![false; n];
    for i in order.into_iter().take(take) {
        out[i] = true;
    }
    out
}

/// The index of the point of `points` (base frame) the approach of a grasp at `pose` meets: of
/// the points within [`ASSOC_RADIUS`] of the approach line (the gripper's z axis through its
/// origin), the first along it; else the point nearest the origin.
pub fn approach_point(points: &[Vector], pose: &Pose) -> Option<usize> {
    let origin = pose.translation;
    let axis = pose.rotation * Vector::Z;
    let along = |p: &Vector| (*p - origin).dot(axis);
    let off = |p: &Vector| ((*p - origin) - axis * along(p)).length();
    points
        .iter()
        .enumerate()
        .filter(|(_, p)| off(p) <= ASSOC_RADIUS)
        .min_by(|a, b| along(a.1).total_cmp(&along(b.1)))
        .or_else(|| {
            points.iter().enumerate().min_by(|a, b| {
                (*a.1 - origin)
                    .length()
                    .total_cmp(&(*b.1 - origin).length())
            })
        })
        .map(|(i, _)| i)
}

/// Exports the attempts of one log (index `log` of the export; `test`: a held-out log).
pub fn export_log(
    log: &TrialLog,
    index: usize,
    labels: &BTreeMap<u32, Label>,
    test: bool,
    settings: &Settings,
    seed: u64,
) -> (Vec<View>, Vec<Skipped>) {
    let name = log.path().display().to_string();
    let (mut views, mut skipped) = (Vec::new(), Vec::new());
    for a in &log.attempts {
        let label = labels.get(&a.attempt).cloned().unwrap_or_default();
        match export_attempt(log, a, &label, settings, seed) {
            Ok(mut v) => {
                v.log = index;
                v.sample.test = test;
                v.sample.object = index;
                views.push(v);
            }
            Err(reason) => skipped.push(Skipped {
                log: name.clone(),
                attempt: a.attempt,
                reason,
            }),
        }
    }
    (views, skipped)
}

/// One attempt as a view, or why it cannot be one.
fn export_attempt(
    log: &TrialLog,
    a: &Attempt,
    label: &Label,
    settings: &Settings,
    seed: u64,
) -> Result<View, String> {
    if a.in_progress {
        return Err("still being recorded".into());
    }
    let (outcome, labelled_by) = summary::outcome(label, a)
        .ok_or_else(|| "no outcome (not labelled, none recorded, or skipped)".to_string())?;
    let class = summary::true_class(label, a)
        .ok_or_else(|| "no true class (not labelled, none recorded)".to_string())?;
    let class_id = class_index(&class).ok_or_else(|| {
        format!(
            "true class {class:?} is not one of the model's ({})",
            CLASSES.join(", ")
        )
    })?;
    let executed = a
        .executed_grasp
        .as_ref()
        .ok_or_else(|| "no executed grasp".to_string())?;
    let depth = log.depth_image(a).map_err(|e| e.to_string())?;
    let k = a
        .intrinsics
        .as_ref()
        .ok_or_else(|| replay::ReplayError::NoCameraInfo.to_string())?;
    let pose = a
        .camera_pose
        .ok_or_else(|| replay::ReplayError::NoCameraPose.to_string())?;
    let settings = replay::for_attempt(settings, a);
    let t = replay::target(
        &depth,
        k,
        &pose,
        Some(executed),
        &replay::cell(log, a),
        &settings,
        seed,
    )
    .map_err(|e| e.to_string())?;
    let segment = t
        .candidates
        .first()
        .ok_or_else(|| "no segment near the executed grasp".to_string())?;
    // One permutation, from the attempt's own stream (replay draws eight for its vote).
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ a.attempt as u64);
    let prep = prepare::prepare(segment, &mut rng).map_err(|e| e.to_string())?;
    let geometry = prepare::geometry(&prep, Some(&t.plane));
    let sampled: Vec<Vector> = prep
        .source
        .iter()
        .map(|i| geom::vector(segment[*i]))
        .collect();
    let rotation = geom::rotation_f64(executed.orientation_xyzw);
    let grasp_pose = Pose::from_parts(geom::vector_f64(executed.position), rotation);
    let point = approach_point(&sampled, &grasp_pose)
        .ok_or_else(|| "the segment has no points".to_string())?;
    let quaternion = dataset::xyzw(rotation);
    let width = executed.width as f32;
    let pass = outcome == Outcome::Success;
    let labelled = Labelled {
        point,
        quaternion,
        width,
        pass,
        perturbed: false,
    };
    let executed_list = vec![labelled];
    let (quaternion_t, quality, width_t) = dataset::point_targets(&sampled, &executed_list);
    Ok(View {
        sample: Sample {
            points: prep.points,
            label: class_id,
            object: 0,
            test: false,
            pile: a.scenario.as_deref() == Some("pile"),
            quaternion: quaternion_t,
            quality,
            width: width_t,
            centre: prep.centre,
            scale: prep.scale,
            kept: executed_list.iter().filter(|l| l.pass).copied().collect(),
            executed: executed_list,
        },
        log: 0,
        attempt: a.attempt,
        outcome,
        labelled_by,
        geometry,
        executed_grasp: [
            quaternion[0],
            quaternion[1],
            quaternion[2],
            quaternion[3],
            width,
        ],
        executed_point: point,
    })
}

/// What an export came to, for the summary it prints.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Summary {
    pub views: usize,
    pub train: usize,
    pub test: usize,
    /// Views per class (the true class) and outcome: `[successes, failures]`.
    pub per_class: BTreeMap<String, [usize; 2]>,
    /// Views whose outcome is the operator's label, and those whose is the log's record.
    pub operator: usize,
    pub recorded: usize,
    pub held_out_logs: Vec<String>,
    pub skipped: Vec<Skipped>,
    /// Skipped attempts per kind of reason ([`reason_kind`]: the reason's headline, without the
    /// figures that follow its colon); each attempt's full reason is in `skipped`.
    pub skipped_by_reason: BTreeMap<String, usize>,
}

/// The summary of `views` and `skipped`, the logs named by `logs`.
pub fn summarise(views: &[View], skipped: &[Skipped], logs: &[String], test: &[bool]) -> Summary {
    let mut s = Summary {
        views: views.len(),
        train: views.iter().filter(|v| !v.sample.test).count(),
        test: views.iter().filter(|v| v.sample.test).count(),
        held_out_logs: logs
            .iter()
            .zip(test)
            .filter(|(_, t)| **t)
            .map(|(l, _)| l.clone())
            .collect(),
        skipped: skipped.to_vec(),
        ..Default::default()
    };
    for v in views {
        let c = s
            .per_class
            .entry(CLASSES[v.sample.label].to_string())
            .or_default();
        c[(v.outcome != Outcome::Success) as usize] += 1;
        match v.labelled_by {
            Source::Operator => s.operator += 1,
            Source::Recorded => s.recorded += 1,
        }
    }
    for k in skipped {
        *s.skipped_by_reason
            .entry(reason_kind(&k.reason).to_string())
            .or_default() += 1;
    }
    s
}

/// The kind of a skip's reason: its headline, before the first colon ("no object above the
/// table: 61 points stand on it, ..." is "no object above the table"), so that attempts skipped
/// for one cause count together.
pub fn reason_kind(reason: &str) -> &str {
    reason.split(':').next().unwrap_or(reason).trim()
}

/// Writes `views` to `path` ([`FORMAT`]; `logs` are the export's logs by index, `seed` the
/// perception seed). An export with no view is an error.
pub fn write(path: &Path, views: &[View], logs: &[String], seed: u64) -> Result<(), TrainingError> {
    if views.is_empty() {
        return Err(TrainingError::NothingToExport);
    }
    let samples: Vec<&Sample> = views.iter().map(|v| &v.sample).collect();
    let indices: Vec<usize> = (0..views.len()).collect();
    let mut tensors = dataset::tensors(&samples, &indices);
    let n = views.len();
    tensors.push((
        "outcome",
        safetensors::Dtype::I64,
        vec![n],
        dataset::i64_bytes(views.iter().map(|v| (v.outcome == Outcome::Success) as i64)),
    ));
    tensors.push((
        "labelled_by",
        safetensors::Dtype::U8,
        vec![n],
        views
            .iter()
            .map(|v| (v.labelled_by == Source::Operator) as u8)
            .collect(),
    ));
    tensors.push((
        "attempt",
        safetensors::Dtype::I64,
        vec![n],
        dataset::i64_bytes(views.iter().map(|v| v.attempt as i64)),
    ));
    tensors.push((
        "geometry",
        safetensors::Dtype::F32,
        vec![n, 6],
        dataset::f32_bytes(views.iter().flat_map(|v| v.geometry.iter())),
    ));
    tensors.push((
        "executed_grasp",
        safetensors::Dtype::F32,
        vec![n, 5],
        dataset::f32_bytes(views.iter().flat_map(|v| v.executed_grasp.iter())),
    ));
    tensors.push((
        "executed_point",
        safetensors::Dtype::I64,
        vec![n],
        dataset::i64_bytes(views.iter().map(|v| v.executed_point as i64)),
    ));
    let mut meta = HashMap::new();
    let mut put = |k: &str, v: String| meta.insert(k.to_string(), v);
    put("format", FORMAT.to_string());
    // The split is by log: the `object` tensor indexes the logs.
    put("objects", serde_json::to_string(logs).expect("json"));
    put("seed", seed.to_string());
    put("labels", "executed".to_string());
    put(
        "success",
        "the outcome of the attempt: the operator's label, else the log's record (labelled_by)"
            .to_string(),
    );
    put(
        "segmentation",
        "replay::target with the executed grasp (the segment replay classifies)".to_string(),
    );
    dataset::views_metadata(&mut meta);
    let bytes = dataset::serialize(&tensors, meta)?;
    dataset::write_bytes(path, &bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Rotation;

    #[test]
    fn skips_count_together_by_the_kind_of_reason() {
        let skip = |attempt, reason: &str| Skipped {
            log: "a.mcap".into(),
            attempt,
            reason: reason.into(),
        };
        let skipped = [
            skip(1, "no object above the table: 61 points stand on it"),
            skip(2, "no object above the table: 44 points stand on it"),
            skip(3, "no outcome (not labelled, none recorded, or skipped)"),
        ];
        let s = summarise(&[], &skipped, &["a.mcap".into()], &[false]);
        assert_eq!(s.skipped.len(), 3);
        assert_eq!(s.skipped_by_reason["no object above the table"], 2);
        assert_eq!(
            s.skipped_by_reason["no outcome (not labelled, none recorded, or skipped)"],
            1
        );
    }

    #[test]
    fn holdout_is_by_log_stable_and_takes_its_share() {
        let fps: Vec<String> = (0..10).map(|i| format!("fingerprint-{i}")).collect();
        let refs: Vec<&str> = fps.iter().map(String::as_str).collect();
        let h = holdout(&refs, 0.3);
        assert_eq!(h.iter().filter(|t| **t).count(), 3);
        // The same logs in another order: the same ones held out.
        let mut rev = refs.clone();
        rev.reverse();
        let hr = holdout(&rev, 0.3);
        for (i, f) in refs.iter().enumerate() {
            let j = rev.iter().position(|g| g == f).unwrap();
            assert_eq!(h[i], hr[j]);
        }
        // One of two at any positive share; none at zero.
        assert_eq!(holdout(&refs[..2], 0.01).iter().filter(|t| **t).count(), 1);
        assert!(holdout(&refs, 0.0).iter().all(|t| !t));
        assert!(holdout(&refs[..1], 0.5).iter().all(|t| !t));
    }

    #[test]
    fn approach_point_is_the_first_the_approach_meets() {
        // A column of points below a top-down grasp and one off to the side nearer its origin.
        let points = vec![
            Vector::new(0.0, 0.0, 0.05),
            Vector::new(0.0, 0.0, 0.08),
            Vector::new(0.0, 0.0, 0.02),
            Vector::new(0.03, 0.0, 0.1),
        ];
        // Gripper z points down (rotated half a turn about x), origin 10 cm up.
        let down = Rotation::from_rotation_x(std::f32::consts::PI);
        let pose = Pose::from_parts(Vector::new(0.0, 0.0, 0.1), down);
        assert_eq!(approach_point(&points, &pose), Some(1));
        // Nothing near the line: the nearest to the origin.
        let far = Pose::from_parts(Vector::new(0.2, 0.0, 0.1), down);
        assert_eq!(approach_point(&points, &far), Some(3));
        assert_eq!(approach_point(&[], &pose), None);
    }
}
