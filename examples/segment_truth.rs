//! How much of the segment replay classifies belongs to the grasped object, for a simulated log:
//! `cargo run --release --example segment_truth -- LOG.mcap > truth.json`.
//!
//! For every attempt, the target segment `replay` cuts out (`replay::target`, the attempt's
//! scenario's segmentation, replay's seed) is looked up in the log's instance-id image
//! (`sim::perceive::segment_truth`; `/graspcaps/sim/instances`, simulator-only). It prints one JSON
//! object: per attempt, the segment's size, the share of its points on the grasped object (`own`),
//! and the share of that object's points above the table the segment holds (`seen`); when the pile
//! holds two copies of the grasped object's model, the copy seen nearest the executed grasp. An analysis
//! of where pile classification errors come from (`docs/perception.md`).

use std::path::Path;

use graspcaps::{
    grasp::Settings,
    log::{ReadOptions, TrialLog, rig::writer::INSTANCES_TOPIC, ros},
    perception::DepthView,
    replay,
    sim::perceive,
};

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: segment_truth LOG.mcap"))?;
    let log = TrialLog::open(Path::new(&path), &ReadOptions::default())?;
    let bytes = std::fs::read(&path)?;
    let mut instances = Vec::new();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        if m.channel.topic == INSTANCES_TOPIC {
            let img: ros::Image = ros::cdr::decode(&m.data)?;
            let ids: Vec<u16> = img
                .data
                .chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                .collect();
            instances.push((img.header.stamp.as_ns() as u64, ids));
        }
    }
    let mut rows = Vec::new();
    for a in &log.attempts {
        let depth = log.depth_image(a)?;
        let (Some(k), Some(pose)) = (a.intrinsics.as_ref(), a.camera_pose) else {
            anyhow::bail!("{path}: attempt {} has no camera info or pose", a.attempt);
        };
        let Some((_, ids)) = instances.iter().find(|(t, _)| *t == depth.stamp_ns) else {
            anyhow::bail!("{path}: attempt {} has no instance image", a.attempt);
        };
        if ids.len() != depth.width as usize * depth.height as usize {
            anyhow::bail!(
                "{path}: attempt {}: the instance image is not the depth frame's size",
                a.attempt
            );
        }
        // The log names the grasped object by its catalogue id; a pile may hold two copies of
        // one model, so the grasped instance is the copy seen nearest the executed grasp.
        let copies: Vec<u16> = a
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| a.object_id.as_ref() == Some(&o.id))
            .map(|(i, _)| i as u16 + 1)
            .collect();
        let settings = Settings {
            segmentation: Settings::default()
                .segmentation
                .for_scenario(a.scenario.as_deref()),
            ..Settings::default()
        };
        let t = replay::target(
            &depth,
            k,
            &pose,
            a.executed_grasp.as_ref(),
            &replay::cell(&log, a),
            &settings,
            1,
        )
        .map_err(|e| anyhow::anyhow!("{path}: attempt {}: {e}", a.attempt))?;
        let segment = &t.candidates[0];
        let view = DepthView::of_frame(depth, k, &pose);
        let grasped = match (copies.as_slice(), a.executed_grasp.as_ref()) {
            ([one], _) => Some(*one),
            ([], _) => None,
            (_, None) => copies.first().copied(),
            (_, Some(g)) => {
                let near = |id: u16| {
                    t.scene
                        .iter()
                        .filter(|p| perceive::instance_at(p, &view, ids) == Some(id))
                        .map(|p| {
                            (0..3)
                                .map(|j| (p[j] as f64 - g.position[j]).powi(2))
                                .sum::<f64>()
                        })
                        .fold(f64::MAX, f64::min)
                };
                copies
                    .iter()
                    .copied()
                    .min_by(|x, y| near(*x).total_cmp(&near(*y)))
            }
        };
        let truth = grasped.and_then(|g| perceive::segment_truth(segment, &t.scene, &view, ids, g));
        rows.push(serde_json::json!({
            "attempt": a.attempt,
            "object_id": a.object_id,
            "segment_points": segment.len(),
            "candidates": t.candidates.len(),
            "own": truth.map(|t| t.0),
            "seen": truth.map(|t| t.1),
        }));
    }
    println!("{}", serde_json::json!({ "log": path, "attempts": rows }));
    Ok(())
}
