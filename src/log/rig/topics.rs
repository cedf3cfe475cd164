//! Which topics, joints and frames a trial log uses: the defaults of the trial-log contract
//! (`docs/trial-log.md`), overridable from a TOML file because real rigs name things differently.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::log::types::{DecodeError, LogError};

/// The topic map. Every field has the contract's default; a TOML file overrides any subset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TopicMap {
    pub topics: Topics,
    pub gripper: Gripper,
    pub frames: Frames,
    /// What can be a target (`[workspace]`); without it, the table's extent in each frame.
    pub workspace: Option<Workspace>,
    pub robot: Robot,
}

/// A box in the base frame (metres) that bounds what can be a target: a segment is one only when
/// most of it lies inside.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Workspace {
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// The robot's own body, removed from what the camera sees before segmentation: every point
/// within `radius` (or the link's own in `radii`) of a link frame's origin or of the line from it
/// to the previous link's. Links are the TF frames on the path from the base frame to the tool
/// frame and every frame below the tool (fingers), unless `links` names them. A URDF (`urdf`,
/// relative to the topic map's folder) gives the radii of the links it sizes
/// ([`super::urdf`]); `radii` overrides those, `radius` is the rest's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Robot {
    /// The link frames; empty: the base-to-tool chain and the frames below the tool.
    pub links: Vec<String>,
    /// Metres around each link.
    pub radius: f64,
    /// Per-link radii (metres), overriding `radius`.
    pub radii: std::collections::BTreeMap<String, f64>,
    /// Leave the robot's points in.
    pub keep: bool,
    /// The robot's URDF, whose link geometry sizes the links.
    pub urdf: Option<std::path::PathBuf>,
    /// What [`TopicMap::load`] read from `urdf`.
    #[serde(skip)]
    pub urdf_radii: Option<super::urdf::UrdfRadii>,
}

impl Robot {
    /// A link's radius: the topic map's own for it, else the URDF's, else `radius`.
    pub fn radius_of(&self, link: &str) -> f64 {
        self.radii
            .get(link)
            .or_else(|| self.urdf_radii.as_ref().and_then(|u| u.radii.get(link)))
            .copied()
            .unwrap_or(self.radius)
    }
}

impl Default for Robot {
    fn default() -> Self {
        Robot {
            links: Vec::new(),
            radius: 0.06,
            radii: Default::default(),
            keep: false,
            urdf: None,
            urdf_radii: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Topics {
    pub depth: String,
    pub camera_info: String,
    pub joint_states: String,
    pub tf: String,
    pub tf_static: String,
    pub events: String,
}

/// How the gripper's opening is read from joint states: the one-joint form (`joint`, whose
/// position is the opening in metres), or `joints` whose positions are summed, then
/// `opening = sum x scale + offset` (a Franka Hand's two fingers at half the opening each; a
/// Robotiq 2F-85's knuckle angle in radians, 0 = open).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gripper {
    /// Joint whose position is the gripper opening width in metres (when `joints` is empty).
    pub joint: String,
    /// Joints whose positions are summed into the opening; all must be in a message.
    pub joints: Vec<String>,
    pub scale: f64,
    /// Metres.
    pub offset: f64,
    /// Width change (metres) that counts as the gripper closing or re-opening when attempts are
    /// split from the gripper trace.
    pub close_delta_m: f64,
    /// The grip the gripper squeezes with (newtons; the Franka Hand's rated 70 N by default): what
    /// replay's judge assumes a grasp must hold its target's weight with.
    pub force_n: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Frames {
    /// The robot base frame that grasps and camera poses are expressed in.
    pub base: String,
    /// The tool (gripper) frame.
    pub tool: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            depth: "/camera/depth/image_raw".into(),
            camera_info: "/camera/depth/camera_info".into(),
            joint_states: "/joint_states".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
            events: "/graspcaps/events".into(),
        }
    }
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper {
            joint: "gripper_finger_joint".into(),
            joints: Vec::new(),
            scale: 1.0,
            offset: 0.0,
            close_delta_m: 0.005,
            force_n: 70.0,
        }
    }
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            base: "base_link".into(),
            tool: "tool0".into(),
        }
    }
}

impl Gripper {
    /// The opening in metres from a joint state's names and positions, when it has every joint.
    pub fn opening(&self, names: &[String], positions: &[f64]) -> Option<f64> {
        let position = |j: &str| {
            names
                .iter()
                .position(|n| n == j)
                .and_then(|i| positions.get(i).copied())
        };
        if self.joints.is_empty() {
            return position(&self.joint);
        }
        let mut sum = 0.0;
        for j in &self.joints {
            sum += position(j)?;
        }
        let w = sum * self.scale + self.offset;
        w.is_finite().then_some(w)
    }

    /// A readable description of the mapping, for warnings.
    pub fn describe(&self) -> String {
        if self.joints.is_empty() {
            format!("{:?} joint", self.joint)
        } else {
            format!("gripper joints {:?}", self.joints)
        }
    }
}

impl TopicMap {
    /// Parses a topic map from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, DecodeError> {
        let raw: toml::Table =
            toml::from_str(text).map_err(|e| DecodeError::Invalid(e.to_string()))?;
        let map: TopicMap = raw
            .clone()
            .try_into()
            .map_err(|e| DecodeError::Invalid(e.to_string()))?;
        if let Some(g) = raw.get("gripper").and_then(|g| g.as_table())
            && g.contains_key("joint")
            && g.contains_key("joints")
        {
            return Err(DecodeError::Invalid(
                "gripper: give either joint (one joint) or joints, not both".into(),
            ));
        }
        let g = &map.gripper;
        if !(g.scale.is_finite() && g.scale != 0.0 && g.offset.is_finite()) {
            return Err(DecodeError::Invalid(format!(
                "gripper.scale must be a non-zero number and gripper.offset a number, not {} and {}",
                g.scale, g.offset
            )));
        }
        if g.joints.is_empty() && (g.scale != 1.0 || g.offset != 0.0) {
            return Err(DecodeError::Invalid("gripper.scale and gripper.offset apply to gripper.joints; with the one-joint form the position is the opening in metres".into()));
        }
        if let Some(w) = &map.workspace {
            let finite = w.min.iter().chain(&w.max).all(|v| v.is_finite());
            if !finite || (0..3).any(|k| w.min[k] >= w.max[k]) {
                return Err(DecodeError::Invalid(format!(
                    "workspace: min {:?} must be below max {:?} on every axis (metres, base frame): this box is empty or inverted",
                    w.min, w.max
                )));
            }
        }
        let r = &map.robot;
        if let Some((name, bad)) = std::iter::once(("radius", r.radius))
            .chain(r.radii.iter().map(|(k, v)| (k.as_str(), *v)))
            .find(|(_, v)| !(v.is_finite() && *v >= 0.0 && *v <= 1.0))
        {
            return Err(DecodeError::Invalid(format!(
                "robot: {name} = {bad} is not a radius (metres, 0 to 1)"
            )));
        }
        if !(map.gripper.force_n.is_finite() && map.gripper.force_n > 0.0) {
            return Err(DecodeError::Invalid(format!(
                "gripper.force_n must be a positive number of newtons (the grip), not {}",
                map.gripper.force_n
            )));
        }
        if !(map.gripper.close_delta_m.is_finite() && map.gripper.close_delta_m > 0.0) {
            return Err(DecodeError::Invalid(format!(
                "gripper.close_delta_m must be a positive number, not {}",
                map.gripper.close_delta_m
            )));
        }
        Ok(map)
    }

    /// Loads a topic map file.
    pub fn load(path: &Path) -> Result<Self, LogError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| LogError::new(path, format!("cannot read topic map: {e}")))?;
        let mut map = Self::from_toml(&text)
            .map_err(|e| LogError::new(path, format!("invalid topic map: {e}")))?;
        if let Some(urdf) = &map.robot.urdf {
            let urdf = path.parent().unwrap_or(Path::new(".")).join(urdf);
            let text = std::fs::read_to_string(&urdf).map_err(|e| {
                LogError::new(
                    &urdf,
                    format!(
                        "cannot read the URDF ({}: [robot] urdf): {e}",
                        path.display()
                    ),
                )
            })?;
            let radii = super::urdf::radii(&text).map_err(|e| {
                LogError::new(
                    &urdf,
                    format!("invalid URDF ({}: [robot] urdf): {e}", path.display()),
                )
            })?;
            map.robot.urdf_radii = Some(radii);
        }
        Ok(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_urdf_is_read_beside_the_topic_map_and_a_broken_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let map = dir.path().join("rig.toml");
        std::fs::write(&map, "[robot]\nurdf = \"arm.urdf\"\n").unwrap();
        let e = TopicMap::load(&map).unwrap_err().to_string();
        assert!(
            e.contains("arm.urdf") && e.contains("cannot read the URDF"),
            "{e}"
        );
        std::fs::write(
            dir.path().join("arm.urdf"),
            "<robot><link name=\"forearm\"><collision><geometry><sphere radius=\"0.05\"/>",
        )
        .unwrap();
        let e = TopicMap::load(&map).unwrap_err().to_string();
        assert!(
            e.contains("arm.urdf") && e.contains("invalid URDF") && e.contains("not XML"),
            "{e}"
        );
        std::fs::write(
            dir.path().join("arm.urdf"),
            "<robot><link name=\"forearm\"><collision><geometry><sphere radius=\"0.05\"/></geometry></collision></link></robot>",
        )
        .unwrap();
        let m = TopicMap::load(&map).unwrap();
        assert_eq!(m.robot.radius_of("forearm"), 0.05);
        assert_eq!(m.robot.radius_of("elbow"), m.robot.radius);
    }

    #[test]
    fn partial_toml_overrides_only_what_it_names() {
        let m = TopicMap::from_toml(
            "[topics]\ndepth = \"/xtion/depth\"\n[gripper]\njoint = \"finger\"\n",
        )
        .unwrap();
        assert_eq!(m.topics.depth, "/xtion/depth");
        assert_eq!(m.topics.tf, "/tf");
        assert_eq!(m.gripper.joint, "finger");
        assert_eq!(m.gripper.close_delta_m, 0.005);
    }

    #[test]
    fn typos_and_bad_values_are_errors() {
        assert!(
            TopicMap::from_toml("[topics]\ndepht = \"/x\"\n")
                .unwrap_err()
                .to_string()
                .contains("depht")
        );
        assert!(TopicMap::from_toml("[gripper]\nclose_delta_m = -1.0\n").is_err());
        for bad in ["0.0", "-5.0", "nan"] {
            let e = TopicMap::from_toml(&format!("[gripper]\nforce_n = {bad}\n")).unwrap_err();
            assert!(e.to_string().contains("gripper.force_n"), "{e}");
        }
        assert_eq!(
            TopicMap::from_toml("[gripper]\nforce_n = 140.0\n")
                .unwrap()
                .gripper
                .force_n,
            140.0
        );
        assert!(
            TopicMap::from_toml("[gripper]\njoint = \"a\"\njoints = [\"b\"]\n")
                .unwrap_err()
                .to_string()
                .contains("not both")
        );
        assert!(TopicMap::from_toml("[gripper]\njoints = [\"a\"]\nscale = 0.0\n").is_err());
        assert!(TopicMap::from_toml("[gripper]\nscale = 2.0\n").is_err());
    }

    #[test]
    fn a_workspace_must_be_a_box_and_radii_lengths() {
        let m =
            TopicMap::from_toml("[workspace]\nmin = [0.2, -0.4, -0.02]\nmax = [0.9, 0.4, 0.4]\n")
                .unwrap();
        let w = m.workspace.unwrap();
        assert!(w.contains([0.5, 0.0, 0.1]) && !w.contains([1.0, 0.0, 0.1]));
        for bad in [
            "[workspace]\nmin = [0.9, -0.4, 0.0]\nmax = [0.2, 0.4, 0.4]\n",
            "[workspace]\nmin = [0.2, 0.0, 0.0]\nmax = [0.9, 0.0, 0.4]\n",
        ] {
            let e = TopicMap::from_toml(bad).unwrap_err().to_string();
            assert!(e.contains("empty or inverted"), "{e}");
        }
        assert!(
            TopicMap::from_toml("[workspace]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n").is_err()
        );
        assert!(TopicMap::from_toml("[workspace]\nmin = [0.0, 0.0, 0.0]\n").is_err());
        let r = TopicMap::from_toml("[robot]\nradius = 0.05\nradii = { wrist_3_link = 0.04 }\n")
            .unwrap()
            .robot;
        assert_eq!((r.radius, r.radii["wrist_3_link"]), (0.05, 0.04));
        let e = TopicMap::from_toml("[robot]\nradii = { forearm = -1.0 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("forearm"), "{e}");
    }

    #[test]
    fn the_opening_sums_the_mapped_joints() {
        let names: Vec<String> = ["x", "fr3_finger_joint1", "fr3_finger_joint2"]
            .map(String::from)
            .to_vec();
        let franka = TopicMap::from_toml(
            "[gripper]\njoints = [\"fr3_finger_joint1\", \"fr3_finger_joint2\"]\n",
        )
        .unwrap()
        .gripper;
        let w = franka.opening(&names, &[9.0, 0.02, 0.0175]).unwrap();
        assert!((w - 0.0375).abs() < 1e-12, "{w}");
        // A message without every joint gives no opening.
        assert_eq!(franka.opening(&names[..2], &[9.0, 0.02]), None);
        let robotiq = TopicMap::load(&std::path::PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/topics/realsense-robotiq-2f85.toml"
        )))
        .unwrap()
        .gripper;
        let knuckle = ["robotiq_85_left_knuckle_joint".to_string()];
        let open = robotiq.opening(&knuckle, &[0.0]).unwrap();
        let closed = robotiq.opening(&knuckle, &[0.8]).unwrap();
        assert!(
            (open - 0.085).abs() < 1e-9 && closed.abs() < 1e-9,
            "{open} {closed}"
        );
        let one = TopicMap::default().gripper;
        assert_eq!(
            one.opening(&["gripper_finger_joint".into()], &[0.04]),
            Some(0.04)
        );
    }
}
