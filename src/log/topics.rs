//! Which topics, joints and frames a trial log uses: the defaults of the trial-log contract
//! (`docs/trial-log.md`), overridable from a TOML file because real rigs name things differently.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::LogError;

/// The topic map. Every field has the contract's default; a TOML file overrides any subset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TopicMap {
    pub topics: Topics,
    pub gripper: Gripper,
    pub frames: Frames,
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gripper {
    /// Joint whose position is the gripper opening width in metres.
    pub joint: String,
    /// Width change (metres) that counts as the gripper closing or re-opening when attempts are
    /// split from the gripper trace.
    pub close_delta_m: f64,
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
            close_delta_m: 0.005,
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

impl TopicMap {
    /// Parses a topic map from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let map: TopicMap = toml::from_str(text).map_err(|e| e.to_string())?;
        if !(map.gripper.close_delta_m.is_finite() && map.gripper.close_delta_m > 0.0) {
            return Err(format!(
                "gripper.close_delta_m must be a positive number, not {}",
                map.gripper.close_delta_m
            ));
        }
        Ok(map)
    }

    /// Loads a topic map file.
    pub fn load(path: &Path) -> Result<Self, LogError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| LogError::new(path, format!("cannot read topic map: {e}")))?;
        Self::from_toml(&text).map_err(|e| LogError::new(path, format!("invalid topic map: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                .contains("depht")
        );
        assert!(TopicMap::from_toml("[gripper]\nclose_delta_m = -1.0\n").is_err());
    }
}
