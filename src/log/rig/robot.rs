//! The robot's own body in the camera's view: which TF frames are its links (the topic map's
//! `[robot]`: the frames it names, else the path from the base frame to the tool frame and every
//! frame below the tool) and where they are at a given time ([`RobotLink`]s, with the radius of
//! body around each).

use super::{
    tf::TfBuffer,
    topics::{Frames, Robot},
};
use crate::log::types::RobotLink;

/// A link frame of the robot: its name, the link before it (by name) and its radius (metres).
pub type Link = (String, Option<String>, f64);

/// The link frames of the robot in `tf`, each with the link before it (a name among them) and
/// its radius; and a warning for each named link the tree does not have. The camera's frame and
/// the frames above it that are not on the arm stay out (a camera on the wrist is not the body).
pub fn links(
    tf: &TfBuffer,
    frames: &Frames,
    robot: &Robot,
    camera_frame: Option<&str>,
) -> (Vec<Link>, Vec<String>) {
    let mut warnings = Vec::new();
    if robot.keep {
        return (Vec::new(), warnings);
    }
    let parent_in = |name: &str, set: &[String]| {
        tf.ancestors(name)
            .into_iter()
            .skip(1)
            .find(|a| set.contains(a))
    };
    // A line from a link to the one before it is the body only where the tree describes the arm
    // joint by joint; a tree that goes from the base straight to the tool says nothing of the arm
    // between them.
    let mut lines = true;
    let names: Vec<String> = if !robot.links.is_empty() {
        let (known, missing): (Vec<&String>, Vec<&String>) =
            robot.links.iter().partition(|l| tf.knows(l));
        for m in missing {
            warnings.push(format!(
                "robot link {m:?} (topic map [robot] links) is not in the TF tree: its points stay in"
            ));
        }
        known.into_iter().cloned().collect()
    } else {
        if !tf.knows(&frames.tool) {
            return (Vec::new(), warnings);
        }
        let up = tf.ancestors(&frames.tool);
        let mut chain: Vec<String> = match up.iter().position(|f| *f == frames.base) {
            Some(i) => up[..=i].to_vec(),
            // The base is not above the tool: the tool's branch below what they share.
            None => {
                let above_base = tf.ancestors(&frames.base);
                up.into_iter()
                    .take_while(|f| !above_base.contains(f))
                    .collect()
            }
        };
        lines = chain.len() >= 3;
        let camera: Vec<String> = camera_frame.map(|c| tf.ancestors(c)).unwrap_or_default();
        for d in tf.descendants(&frames.tool) {
            if !camera.contains(&d) && !chain.contains(&d) {
                chain.push(d);
            }
        }
        chain
    };
    let out = names
        .iter()
        .map(|n| {
            let parent = if lines { parent_in(n, &names) } else { None };
            (n.clone(), parent, robot.radius_of(n))
        })
        .collect();
    if let Some(u) = &robot.urdf_radii {
        for n in names
            .iter()
            .filter(|n| u.meshes_only.contains(n) && !robot.radii.contains_key(*n))
        {
            warnings.push(format!(
                "robot link {n:?}: the URDF gives it only as meshes; {} m around it (topic map [robot] radius)",
                robot.radius
            ));
        }
    }
    (out, warnings)
}

/// The links at time `t`, in the base frame.
pub fn at(tf: &TfBuffer, base: &str, links: &[Link], t: u64) -> Vec<RobotLink> {
    let mut out: Vec<RobotLink> = Vec::new();
    let mut index = std::collections::HashMap::new();
    for (name, _, radius) in links {
        if let Ok(p) = tf.lookup(base, name, t) {
            let v = p.translation.vector;
            index.insert(name.clone(), out.len());
            out.push(RobotLink {
                name: name.clone(),
                position: [v.x, v.y, v.z],
                parent: None,
                radius: *radius,
            });
        }
    }
    for (name, parent, _) in links {
        if let (Some(&i), Some(p)) = (index.get(name), parent) {
            out[i].parent = index.get(p).copied();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ros::TransformStamped;

    fn tree() -> TfBuffer {
        let mut b = TfBuffer::default();
        for (parent, child, x) in [
            ("world", "base_link", 0.0),
            ("base_link", "shoulder", 0.1),
            ("shoulder", "forearm", 0.3),
            ("forearm", "tool0", 0.3),
            ("tool0", "finger", 0.05),
            ("forearm", "wrist_camera", 0.02),
            ("wrist_camera", "wrist_camera_optical", 0.0),
        ] {
            b.insert(
                0,
                &TransformStamped::new(parent, child, 0, [x, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
                true,
            );
        }
        b.finish();
        b
    }

    #[test]
    fn the_chain_from_base_to_tool_and_below_is_the_robot() {
        let tf = tree();
        let (links, warnings) = links(
            &tf,
            &Frames::default(),
            &Robot::default(),
            Some("wrist_camera_optical"),
        );
        assert!(warnings.is_empty());
        let names: Vec<&str> = links.iter().map(|l| l.0.as_str()).collect();
        assert_eq!(
            names,
            ["tool0", "forearm", "shoulder", "base_link", "finger"]
        );
        let placed = at(&tf, "base_link", &links, 0);
        let forearm = placed.iter().find(|l| l.name == "forearm").unwrap();
        assert!((forearm.position[0] - 0.4).abs() < 1e-12);
        assert_eq!(placed[forearm.parent.unwrap()].name, "shoulder");
        assert_eq!(
            placed
                .iter()
                .find(|l| l.name == "base_link")
                .unwrap()
                .parent,
            None
        );
    }

    #[test]
    fn a_urdf_sizes_the_links_it_gives_geometry_for() {
        let urdf = r#"<robot name="arm">
            <link name="shoulder"><collision><geometry><cylinder radius="0.08" length="0.2"/></geometry></collision></link>
            <link name="forearm"><collision><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
            <link name="finger"><collision><geometry><mesh filename="finger.stl"/></geometry></collision></link>
        </robot>"#;
        let robot = Robot {
            radii: [("forearm".to_string(), 0.03)].into(),
            urdf_radii: Some(crate::log::rig::urdf::radii(urdf).unwrap()),
            ..Default::default()
        };
        let (links, warnings) = links(&tree(), &Frames::default(), &robot, None);
        let radius = |n: &str| links.iter().find(|l| l.0 == n).unwrap().2;
        // The URDF's, the topic map's own over it, the default for the rest.
        assert_eq!(radius("shoulder"), 0.08);
        assert_eq!(radius("forearm"), 0.03);
        assert_eq!(radius("tool0"), Robot::default().radius);
        assert_eq!(radius("finger"), Robot::default().radius);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(warnings[0].contains("\"finger\"") && warnings[0].contains("meshes"));
    }

    #[test]
    fn named_links_the_tree_lacks_are_warned_of_and_keep_empties() {
        let tf = tree();
        let robot = Robot {
            links: vec!["forearm".into(), "elbow".into()],
            radii: [("forearm".to_string(), 0.04)].into(),
            ..Default::default()
        };
        let (links, warnings) = links(&tf, &Frames::default(), &robot, None);
        assert_eq!(links, vec![("forearm".to_string(), None, 0.04)]);
        assert!(warnings[0].contains("\"elbow\""), "{warnings:?}");
        let keep = Robot {
            keep: true,
            ..Default::default()
        };
        assert!(links_of(&tf, &keep).is_empty());
        // A tree from the base straight to the tool: spheres at both, no line between.
        let mut direct = TfBuffer::default();
        direct.insert(
            0,
            &TransformStamped::new(
                "base_link",
                "tool0",
                0,
                [0.3, 0.0, 0.4],
                [0.0, 0.0, 0.0, 1.0],
            ),
            true,
        );
        direct.finish();
        let (two, _) = super::links(&direct, &Frames::default(), &Robot::default(), None);
        assert_eq!(two.len(), 2);
        assert!(two.iter().all(|l| l.1.is_none()), "{two:?}");
        let no_tool = Frames {
            tool: "gripper".into(),
            ..Default::default()
        };
        assert!(
            super::links(&tf, &no_tool, &Robot::default(), None)
                .0
                .is_empty()
        );
    }

    fn links_of(tf: &TfBuffer, robot: &Robot) -> Vec<Link> {
        super::links(tf, &Frames::default(), robot, None).0
    }
}
