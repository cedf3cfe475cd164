//! Replays in the Rerun viewer (cargo feature `rerun`): `graspcaps replay LOG --rerun FILE.rrd`
//! or `--rerun-connect ADDR`. Per attempt, on the `attempt` sequence timeline and the `log_time`
//! timeline (the log's own times): the camera (pose and pinhole) with its depth image, the scene
//! cloud, the object cloud coloured by smoothed fitness, the points perception took out as the
//! robot's body (magenta) and the workspace that bounded the target (a yellow box), the chosen
//! grasp and the executed grasp
//! as the gripper's three boxes, the tool pose at the grasp, and the gripper-width and joint
//! series. Entities live in the base frame (`world`); [`ENTITIES`] lists them.

use std::{collections::BTreeSet, path::PathBuf, time::Duration};

use nalgebra::Isometry3;
use rerun::{RecordingStream, RecordingStreamBuilder};

use crate::{
    geom,
    grasp::gripper::{Gripper, WorldBox},
    log::TrialLog,
    perception::cloud,
    replay::Replay,
};

/// What went wrong exporting to Rerun: the file or viewer address, and what.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{}: cannot write the recording: {problem}", path.display())]
    File { path: PathBuf, problem: String },
    #[error(
        "{url}: cannot connect to a Rerun viewer ({problem}); expected an address like rerun+http://127.0.0.1:9876/proxy"
    )]
    Connect { url: String, problem: String },
    #[error("rerun: {0}")]
    Stream(String),
}

/// Where the recording goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Sink {
    /// An `.rrd` file.
    File(PathBuf),
    /// A running viewer's gRPC proxy, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

/// The entities an export writes (per attempt; `plots/joints/NAME` once per joint).
pub const ENTITIES: [&str; 12] = [
    "world/camera",
    "world/camera/depth",
    "world/scene",
    "world/object",
    "world/robot",
    "world/workspace",
    "world/grasp/chosen",
    "world/grasp/executed",
    "world/tool",
    "plots/gripper_width",
    "plots/joints",
    "attempts",
];

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Exported {
    pub attempts: usize,
    /// Entity paths written.
    pub entities: BTreeSet<String>,
    /// Log calls made.
    pub calls: usize,
    /// Attempts without a depth frame, camera or replay, with why (they are still on the
    /// timeline with whatever they have).
    pub problems: Vec<String>,
}

fn err(e: impl std::fmt::Display) -> ExportError {
    ExportError::Stream(e.to_string())
}

/// Opens a recording stream to `sink`.
pub fn open(sink: &Sink) -> Result<RecordingStream, ExportError> {
    let b = RecordingStreamBuilder::new("graspcaps");
    match sink {
        Sink::File(p) => b.save(p).map_err(|e| ExportError::File {
            path: p.clone(),
            problem: e.to_string(),
        }),
        Sink::Connect(url) => b
            .connect_grpc_opts(url.clone())
            .map_err(|e| ExportError::Connect {
                url: url.clone(),
                problem: e.to_string(),
            }),
    }
}

/// Flushes the stream, waiting at most `timeout` (a viewer that went away must not hang us).
pub fn finish(rec: &RecordingStream, timeout: Duration) -> Result<(), ExportError> {
    rec.flush_with_timeout(timeout).map_err(err)
}

/// A rigid transform (camera or tool pose in the base frame) as Rerun's.
fn transform(pose: &Isometry3<f64>) -> rerun::Transform3D {
    let p = geom::pose(pose);
    rerun::Transform3D::from_translation_rotation(
        geom::array(p.translation),
        rerun::Quaternion::from_xyzw(geom::xyzw(p.rotation)),
    )
}

fn boxes(b: [WorldBox; 3], colour: [u8; 3], label: &str) -> rerun::Boxes3D {
    rerun::Boxes3D::from_centers_and_half_sizes(
        b.map(|x| x.centre()),
        b.map(|x| geom::array(x.half_extents)),
    )
    .with_quaternions(b.map(|x| rerun::Quaternion::from_xyzw(x.xyzw())))
    .with_colors([rerun::Color::from_rgb(colour[0], colour[1], colour[2]); 3])
    .with_labels([label, "", ""])
}

struct Writer<'a> {
    rec: &'a RecordingStream,
    out: Exported,
}

impl Writer<'_> {
    fn log(&mut self, path: &str, what: &impl rerun::AsComponents) -> Result<(), ExportError> {
        self.rec.log(path, what).map_err(err)?;
        self.out.entities.insert(path.to_string());
        self.out.calls += 1;
        Ok(())
    }
}

/// Writes every attempt of `log`, with `replay`'s predictions, to `rec`.
pub fn export(
    rec: &RecordingStream,
    log: &TrialLog,
    replay: &Replay,
) -> Result<Exported, ExportError> {
    let mut w = Writer {
        rec,
        out: Exported::default(),
    };
    let gripper = Gripper::default();
    for a in &log.attempts {
        let t = a.depth_time_ns.unwrap_or(a.start_ns);
        rec.set_time_sequence("attempt", a.attempt as i64);
        rec.set_timestamp_nanos_since_epoch("log_time", t as i64);
        let p = replay.attempts.iter().find(|p| p.attempt == a.attempt);
        let mut text = format!(
            "attempt {} ({})",
            a.attempt,
            a.scenario.as_deref().unwrap_or("unknown scenario")
        );
        if let Some(p) = p {
            text += &format!(
                ": predicted {} {:?}",
                p.predicted_class.as_deref().unwrap_or("nothing"),
                p.votes.iter().filter(|(_, n)| *n > 0).collect::<Vec<_>>()
            );
            if let Some(problem) = &p.problem {
                text += &format!(" ({problem})");
            }
        }
        if let Some(o) = a.outcome {
            text += &format!("; recorded outcome {o}");
        }
        w.log("attempts", &rerun::TextLog::new(text))?;
        match (a.camera_pose, &a.intrinsics) {
            (Some(pose), Some(k)) => {
                w.log("world/camera", &transform(&pose))?;
                w.log(
                    "world/camera",
                    &rerun::Pinhole::from_focal_length_and_resolution(
                        [k.fx as f32, k.fy as f32],
                        [k.width as f32, k.height as f32],
                    )
                    .with_principal_point([k.cx as f32, k.cy as f32]),
                )?;
                match log.depth_image(a) {
                    Ok(d) => {
                        let metres: Vec<u8> = d
                            .depth_m
                            .iter()
                            .flat_map(|v| if v.is_finite() { *v } else { 0.0 }.to_le_bytes())
                            .collect();
                        w.log(
                            "world/camera/depth",
                            &rerun::DepthImage::from_data_type_and_bytes(
                                metres,
                                [d.width, d.height],
                                rerun::ChannelDatatype::F32,
                            )
                            .with_meter(1.0),
                        )?;
                        match cloud::depth_to_cloud(&d, k, &pose, 2) {
                            Ok(c) => w.log(
                                "world/scene",
                                &rerun::Points3D::new(c.points)
                                    .with_colors([rerun::Color::from_rgb(150, 150, 150)])
                                    .with_radii([0.0015]),
                            )?,
                            Err(e) => w.out.problems.push(format!("attempt {}: {e}", a.attempt)),
                        }
                    }
                    Err(e) => w.out.problems.push(format!("attempt {}: {e}", a.attempt)),
                }
            }
            _ => w.out.problems.push(format!(
                "attempt {}: no camera pose or camera info",
                a.attempt
            )),
        }
        match p {
            Some(p) => {
                if !p.points.is_empty() {
                    w.log(
                        "world/object",
                        &rerun::Points3D::new(p.points.iter().copied())
                            .with_colors(p.fitness.iter().map(|f| {
                                let c = crate::grasp::fitness_colour(*f);
                                rerun::Color::from_rgb(c[0], c[1], c[2])
                            }))
                            .with_radii([0.002]),
                    )?;
                }
                if p.robot.is_empty() {
                    w.log("world/robot", &rerun::Clear::flat())?;
                } else {
                    w.log(
                        "world/robot",
                        &rerun::Points3D::new(p.robot.iter().copied())
                            .with_colors([rerun::Color::from_rgb(220, 40, 220)])
                            .with_radii([0.002]),
                    )?;
                }
                match &p.workspace {
                    Some(ws) => {
                        let centre = [0, 1, 2].map(|k| ((ws.min[k] + ws.max[k]) / 2.0) as f32);
                        let half = [0, 1, 2].map(|k| ((ws.max[k] - ws.min[k]) / 2.0) as f32);
                        w.log(
                            "world/workspace",
                            &rerun::Boxes3D::from_centers_and_half_sizes([centre], [half])
                                .with_colors([rerun::Color::from_rgb(230, 200, 40)])
                                .with_labels(["workspace"]),
                        )?
                    }
                    None => w.log("world/workspace", &rerun::Clear::flat())?,
                }
                match &p.grasp {
                    Some(g) => w.log(
                        "world/grasp/chosen",
                        &boxes(
                            gripper.world_boxes(g.position, g.orientation_xyzw, g.width),
                            [40, 200, 80],
                            &format!("chosen q={:.2}", g.quality),
                        ),
                    )?,
                    None => w.log("world/grasp/chosen", &rerun::Clear::flat())?,
                }
            }
            None => w
                .out
                .problems
                .push(format!("attempt {}: not replayed", a.attempt)),
        }
        match &a.executed_grasp {
            Some(e) => w.log(
                "world/grasp/executed",
                &boxes(
                    gripper.world_boxes(e.position, e.orientation_xyzw, e.width),
                    [60, 120, 230],
                    "executed",
                ),
            )?,
            None => w.log("world/grasp/executed", &rerun::Clear::flat())?,
        }
        if let Some(tool) = a.tool_pose {
            rec.set_timestamp_nanos_since_epoch("log_time", a.grasp_ns.unwrap_or(t) as i64);
            w.log("world/tool", &transform(&tool))?;
            for (name, v) in &a.joints_at_grasp {
                w.log(&format!("plots/joints/{name}"), &rerun::Scalars::single(*v))?;
                w.out.entities.insert("plots/joints".into());
            }
        }
        for (ns, width) in &a.gripper_trace {
            rec.set_timestamp_nanos_since_epoch("log_time", *ns as i64);
            w.log("plots/gripper_width", &rerun::Scalars::single(*width))?;
        }
        w.out.attempts += 1;
    }
    Ok(w.out)
}
