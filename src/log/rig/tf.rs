//! A small TF buffer: the transforms of `/tf` and `/tf_static` as a tree of frames, looked up at a
//! time with interpolation (linear in translation, slerp in rotation), clamped to the recorded span.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3};

use crate::{geom, log::ros::TransformStamped};

#[derive(Debug, Clone, Default)]
struct Edge {
    parent: String,
    /// (time ns, transform parent <- child); static edges hold one sample.
    samples: Vec<(u64, Isometry3<f64>)>,
    is_static: bool,
}

/// Transforms by child frame (TF trees give each child one parent).
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
    sorted: bool,
}

/// Converts a ROS transform to an isometry (parent <- child).
pub fn isometry(t: &TransformStamped) -> Isometry3<f64> {
    let (tr, q) = (&t.transform.translation, &t.transform.rotation);
    Isometry3::from_parts(
        Translation3::new(tr.x, tr.y, tr.z),
        geom::unit_quaternion([q.x, q.y, q.z, q.w]),
    )
}

fn strip(frame: &str) -> &str {
    frame.trim_start_matches('/')
}

/// Two frames in trees of their own: no transform joins them.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no TF path from {base} to {frame} (their trees end at {} and {})", .roots.0, .roots.1)]
pub struct NoPath {
    pub base: String,
    pub frame: String,
    /// Where each one's tree ends.
    pub roots: (String, String),
}

impl TfBuffer {
    /// Adds a transform observed at `time_ns`.
    pub fn insert(&mut self, time_ns: u64, t: &TransformStamped, is_static: bool) {
        let child = strip(&t.child_frame_id).to_string();
        let edge = self.edges.entry(child).or_default();
        edge.parent = strip(&t.header.frame_id).to_string();
        if is_static {
            edge.is_static = true;
            edge.samples = vec![(0, isometry(t))];
        } else if !edge.is_static {
            edge.samples.push((time_ns, isometry(t)));
            self.sorted = false;
        }
    }

    /// Sorts samples by time; called once after loading.
    pub fn finish(&mut self) {
        for e in self.edges.values_mut() {
            e.samples.sort_by_key(|s| s.0);
        }
        self.sorted = true;
    }

    pub fn frames(&self) -> impl Iterator<Item = &str> {
        self.edges.keys().map(String::as_str)
    }

    /// Whether `frame` is in the tree (as a child or as a parent).
    pub fn knows(&self, frame: &str) -> bool {
        let f = strip(frame);
        self.edges.contains_key(f) || self.edges.values().any(|e| e.parent == f)
    }

    /// `frame` and the frames above it up to its tree's root, `frame` first.
    pub fn ancestors(&self, frame: &str) -> Vec<String> {
        let mut out = vec![strip(frame).to_string()];
        while out.len() < 64 {
            match self.edges.get(out.last().expect("non-empty")) {
                Some(e) if !out.contains(&e.parent) => out.push(e.parent.clone()),
                _ => break,
            }
        }
        out
    }

    /// The frames below `frame` (its children, theirs, ...), by name.
    pub fn descendants(&self, frame: &str) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        let mut next = vec![strip(frame).to_string()];
        while let Some(f) = next.pop() {
            let mut children: Vec<&String> = self
                .edges
                .iter()
                .filter(|(child, e)| e.parent == f && !out.contains(child))
                .map(|(child, _)| child)
                .collect();
            children.sort();
            for c in children {
                out.push(c.clone());
                next.push(c.clone());
            }
            if out.len() > 4096 {
                break;
            }
        }
        out.sort();
        out
    }

    fn sample(edge: &Edge, t: u64) -> Isometry3<f64> {
        let s = &edge.samples;
        let i = s.partition_point(|x| x.0 <= t);
        if i == 0 {
            return s[0].1;
        }
        if i == s.len() {
            return s[i - 1].1;
        }
        let (t0, a) = s[i - 1];
        let (t1, b) = s[i];
        let f = (t - t0) as f64 / (t1 - t0).max(1) as f64;
        let tr = a.translation.vector.lerp(&b.translation.vector, f);
        let rot = a.rotation.slerp(&b.rotation, f);
        Isometry3::from_parts(Translation3::from(tr), rot)
    }

    /// `root <- frame` and the root's name.
    fn to_root(&self, frame: &str, t: u64) -> (String, Isometry3<f64>) {
        let mut pose = Isometry3::identity();
        let mut current = strip(frame).to_string();
        for _ in 0..64 {
            match self.edges.get(&current) {
                Some(edge) if !edge.samples.is_empty() => {
                    pose = Self::sample(edge, t) * pose;
                    current = edge.parent.clone();
                }
                _ => break,
            }
        }
        (current, pose)
    }

    /// The pose of `frame` in `base` (`base <- frame`) at time `t`.
    pub fn lookup(&self, base: &str, frame: &str, t: u64) -> Result<Isometry3<f64>, NoPath> {
        debug_assert!(self.sorted || self.edges.is_empty());
        let (root_a, base_pose) = self.to_root(base, t);
        let (root_b, frame_pose) = self.to_root(frame, t);
        if root_a != root_b {
            return Err(NoPath {
                base: base.into(),
                frame: frame.into(),
                roots: (root_a, root_b),
            });
        }
        Ok(base_pose.inverse() * frame_pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::{Header, Quaternion as Q, Transform, Vector3};

    fn tf(parent: &str, child: &str, x: f64, qz: f64, qw: f64) -> TransformStamped {
        TransformStamped {
            header: Header {
                frame_id: parent.into(),
                ..Default::default()
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x, y: 0.0, z: 0.0 },
                rotation: Q {
                    x: 0.0,
                    y: 0.0,
                    z: qz,
                    w: qw,
                },
            },
        }
    }

    #[test]
    fn chains_and_interpolates() {
        let mut b = TfBuffer::default();
        b.insert(0, &tf("base_link", "camera_link", 1.0, 0.0, 1.0), true);
        b.insert(0, &tf("camera_link", "camera_optical", 0.0, 0.0, 1.0), true);
        b.insert(100, &tf("base_link", "tool0", 0.0, 0.0, 1.0), false);
        b.insert(200, &tf("base_link", "tool0", 2.0, 0.0, 1.0), false);
        b.finish();
        let cam = b.lookup("base_link", "/camera_optical", 5).unwrap();
        assert!((cam.translation.x - 1.0).abs() < 1e-12);
        let tool = b.lookup("base_link", "tool0", 150).unwrap();
        assert!((tool.translation.x - 1.0).abs() < 1e-12);
        assert!((b.lookup("base_link", "tool0", 900).unwrap().translation.x - 2.0).abs() < 1e-12);
        // Camera seen from the tool: 1 - 1 = 0 at t=150.
        assert!(
            b.lookup("tool0", "camera_optical", 150)
                .unwrap()
                .translation
                .x
                .abs()
                < 1e-12
        );
        assert!(
            b.lookup("base_link", "nowhere", 0)
                .unwrap_err()
                .to_string()
                .contains("no TF path")
        );
    }

    #[test]
    fn ancestors_and_descendants_walk_the_tree() {
        let mut b = TfBuffer::default();
        b.insert(0, &tf("base_link", "shoulder", 0.1, 0.0, 1.0), true);
        b.insert(0, &tf("shoulder", "tool0", 0.1, 0.0, 1.0), true);
        b.insert(0, &tf("tool0", "finger_l", 0.0, 0.0, 1.0), true);
        b.insert(0, &tf("tool0", "finger_r", 0.0, 0.0, 1.0), true);
        b.insert(0, &tf("base_link", "camera", 0.0, 0.0, 1.0), true);
        b.finish();
        assert_eq!(b.ancestors("tool0"), ["tool0", "shoulder", "base_link"]);
        assert_eq!(b.descendants("tool0"), ["finger_l", "finger_r"]);
        assert!(b.knows("base_link") && b.knows("finger_r") && !b.knows("elbow"));
        assert_eq!(b.ancestors("elbow"), ["elbow"]);
    }

    #[test]
    fn rotation_is_applied_along_the_chain() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let mut b = TfBuffer::default();
        b.insert(0, &tf("base", "a", 1.0, s, s), true); // 90 degrees about z
        b.insert(0, &tf("a", "b", 1.0, 0.0, 1.0), true);
        b.finish();
        let p = b.lookup("base", "b", 0).unwrap();
        assert!((p.translation.x - 1.0).abs() < 1e-9 && (p.translation.y - 1.0).abs() < 1e-9);
    }
}
