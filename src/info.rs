//! `graspcaps info`: what a log holds (channels, time span, attempts, warnings), as a value that
//! renders to text for people and JSON for scripts; and the work cell replay will use (the
//! workspace: the topic map's, else the table's extent in the first attempt's frame; the robot's
//! links). Built from an opened [`TrialLog`].

use serde::Serialize;

use crate::{
    log::{ChannelInfo, Outcome, ReadMode, SegmentedBy, TrialLog, rig::topics::Workspace},
    perception,
};

/// The workspace replay bounds targets by, and where it comes from.
#[derive(Debug, Clone, Serialize)]
pub struct WorkspaceInfo {
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// `topic map`, or `default: the table's extent in attempt N's frame`.
    pub source: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct AttemptRow {
    pub attempt: u32,
    pub scenario: Option<String>,
    pub classes: Vec<String>,
    pub outcome: Option<Outcome>,
    pub depth_time_ns: Option<u64>,
    pub segmented_by: SegmentedBy,
}

#[derive(Debug, Clone, Serialize)]
pub struct Info {
    pub file: String,
    pub read_mode: ReadMode,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: Option<f64>,
    pub segmented_by: Option<SegmentedBy>,
    /// Where depth frames come from (see [`crate::log::found::Found::depth_topic`]).
    pub depth_topic: Option<String>,
    #[serde(skip)]
    mapped_depth_topic: String,
    pub channels: Vec<ChannelInfo>,
    pub attempts: Vec<AttemptRow>,
    pub warnings: Vec<String>,
    /// The workspace (none where the log has no frame a table could be found in).
    pub workspace: Option<WorkspaceInfo>,
    /// The robot's links in the TF tree at the first attempt (the topic map's `[robot]`).
    pub robot_links: Vec<LinkInfo>,
}

/// A robot link taken out of the frames: its TF frame and the radius of body around it.
#[derive(Debug, Clone, Serialize)]
pub struct LinkInfo {
    pub name: String,
    pub radius_m: f64,
}

/// The topic map's workspace, else the table's extent in the first attempt whose frame shows a
/// table.
fn workspace(log: &TrialLog) -> Option<WorkspaceInfo> {
    let from = |w: Workspace, source: String| WorkspaceInfo {
        min: w.min,
        max: w.max,
        source,
    };
    if let Some(w) = log.topics.workspace {
        return Some(from(w, "topic map".into()));
    }
    log.attempts.iter().find_map(|a| {
        let depth = log.depth_image(a).ok()?;
        let seen = perception::perceive(&depth, a.intrinsics.as_ref()?, a.camera_pose.as_ref()?, 1)
            .ok()?;
        let w = seen.workspace?;
        Some(from(
            w,
            format!(
                "default: the table's extent in attempt {}'s frame",
                a.attempt
            ),
        ))
    })
}

impl Info {
    pub fn of(log: &TrialLog) -> Self {
        Info {
            file: log.path().display().to_string(),
            read_mode: log.mode(),
            start_ns: log.start_ns,
            end_ns: log.end_ns,
            duration_s: log
                .start_ns
                .zip(log.end_ns)
                .map(|(a, b)| (b - a) as f64 / 1e9),
            segmented_by: log.segmented_by,
            depth_topic: log.depth_topic.clone(),
            mapped_depth_topic: log.topics.topics.depth.clone(),
            channels: log.channels.clone(),
            attempts: log
                .attempts
                .iter()
                .map(|a| AttemptRow {
                    attempt: a.attempt,
                    scenario: a.scenario.clone(),
                    classes: a.classes.clone(),
                    outcome: a.outcome,
                    depth_time_ns: a.depth_time_ns,
                    segmented_by: a.segmented_by,
                })
                .collect(),
            warnings: log.warnings.clone(),
            workspace: workspace(log),
            robot_links: log
                .attempts
                .first()
                .map(|a| {
                    a.robot
                        .iter()
                        .map(|l| LinkInfo {
                            name: l.name.clone(),
                            radius_m: l.radius,
                        })
                        .collect()
                })
                .unwrap_or_default(),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("info serialises")
    }

    /// Human-readable report.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "{}", self.file);
        let _ = writeln!(s, "  read: {}", self.read_mode);
        match (self.start_ns, self.end_ns, self.duration_s) {
            (Some(a), Some(b), Some(d)) => {
                let _ = writeln!(s, "  time span: {a} .. {b} ns ({d:.3} s)");
            }
            _ => {
                let _ = writeln!(s, "  time span: no messages");
            }
        }
        let w = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(5)
            .max(5);
        let sw = self
            .channels
            .iter()
            .map(|c| c.schema.len())
            .max()
            .unwrap_or(6)
            .max(6);
        let _ = writeln!(s, "  channels ({}):", self.channels.len());
        let _ = writeln!(
            s,
            "    {:<w$}  {:<sw$}  {:<9}  {:>8}",
            "topic", "schema", "encoding", "messages"
        );
        for c in &self.channels {
            let _ = writeln!(
                s,
                "    {:<w$}  {:<sw$}  {:<9}  {:>8}",
                c.topic, c.schema, c.message_encoding, c.message_count
            );
        }
        if let Some(d) = self
            .depth_topic
            .as_ref()
            .filter(|d| **d != self.mapped_depth_topic)
        {
            let _ = writeln!(s, "  depth: from {d} (compressed)");
        }
        match self.segmented_by {
            Some(by) => {
                let _ = writeln!(s, "  attempts ({}, split by {by}):", self.attempts.len());
                let _ = writeln!(
                    s,
                    "    {:>3}  {:<9}  {:<28}  {:<8}  depth frame (ns)",
                    "#", "scenario", "classes", "outcome"
                );
                for a in &self.attempts {
                    let classes = if a.classes.is_empty() {
                        "-".to_string()
                    } else {
                        a.classes.join(",")
                    };
                    let _ = writeln!(
                        s,
                        "    {:>3}  {:<9}  {:<28}  {:<8}  {}",
                        a.attempt,
                        a.scenario.as_deref().unwrap_or("-"),
                        classes,
                        a.outcome.map_or("-".to_string(), |o| o.to_string()),
                        a.depth_time_ns
                            .map_or("none".to_string(), |t| t.to_string())
                    );
                }
            }
            None => {
                let _ = writeln!(s, "  attempts: none (no events and no gripper trace)");
            }
        }
        match &self.workspace {
            Some(w) => {
                let f = |v: &[f64; 3]| format!("[{:.3}, {:.3}, {:.3}]", v[0], v[1], v[2]);
                let _ = writeln!(
                    s,
                    "  workspace: min {} max {} m ({})",
                    f(&w.min),
                    f(&w.max),
                    w.source
                );
            }
            None => {
                let _ = writeln!(s, "  workspace: none (no frame shows a table)");
            }
        }
        if !self.robot_links.is_empty() {
            let _ = writeln!(
                s,
                "  robot: {} links taken out of the frames ({})",
                self.robot_links.len(),
                self.robot_links
                    .iter()
                    .map(|l| format!("{} {:.3} m", l.name, l.radius_m))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        if self.warnings.is_empty() {
            let _ = writeln!(s, "  warnings: none");
        } else {
            let _ = writeln!(s, "  warnings ({}):", self.warnings.len());
            for w in &self.warnings {
                let _ = writeln!(s, "    - {w}");
            }
        }
        s
    }
}
