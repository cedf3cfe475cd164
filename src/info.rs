//! `graspcaps info`: what a log holds (channels, time span, attempts, warnings), as a value that
//! renders to text for people and JSON for scripts. Pure: built from an opened [`TrialLog`].

use serde::Serialize;

use crate::log::{ChannelInfo, Outcome, ReadMode, SegmentedBy, TrialLog};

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
    /// Where depth frames come from (see [`TrialLog::depth_topic`]).
    pub depth_topic: Option<String>,
    #[serde(skip)]
    mapped_depth_topic: String,
    pub channels: Vec<ChannelInfo>,
    pub attempts: Vec<AttemptRow>,
    pub warnings: Vec<String>,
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
