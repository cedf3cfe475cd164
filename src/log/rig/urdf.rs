//! The robot's link radii from its URDF (the topic map's `[robot] urdf`): the radius of body
//! around each link frame that [`super::robot`] removes from the camera's points.
//!
//! A link's radius is the largest of its `<collision>` geometries (its `<visual>` ones when it
//! has no collision geometry): a sphere's or a cylinder's (or capsule's) radius, or half the
//! diagonal of a box's two smaller sides (the cross-section a capsule along its longest side must
//! cover). The geometry's offset inside the link is not used: the body is taken as a capsule
//! around the line between link origins, as without a URDF. A link given only as meshes has no
//! size here; it keeps the topic map's `radius` and is named in the warnings.

use std::collections::BTreeMap;

/// The radius per link a URDF gives, and a warning per link whose geometry has no size.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UrdfRadii {
    pub radii: BTreeMap<String, f64>,
    pub meshes_only: Vec<String>,
}

/// Reads the link radii of a URDF document; the problem (with its line) when it is not one.
pub fn radii(text: &str) -> Result<UrdfRadii, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| format!("not XML: {e}"))?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(format!(
            "not a URDF: the root element is <{}>, not <robot>",
            root.tag_name().name()
        ));
    }
    let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row;
    let mut out = UrdfRadii::default();
    for link in root.children().filter(|n| n.has_tag_name("link")) {
        let name = link
            .attribute("name")
            .ok_or_else(|| format!("line {}: a <link> without a name", line(link)))?;
        let of = |tag: &str| -> Vec<roxmltree::Node> {
            link.children()
                .filter(|n| n.has_tag_name(tag))
                .flat_map(|n| n.children().filter(|g| g.has_tag_name("geometry")))
                .flat_map(|g| g.children().filter(|s| s.is_element()))
                .collect()
        };
        let mut shapes = of("collision");
        if shapes.is_empty() {
            shapes = of("visual");
        }
        let mut radius: Option<f64> = None;
        for s in &shapes {
            let number = |attr: &str| -> Result<f64, String> {
                let v = s.attribute(attr).ok_or_else(|| {
                    format!(
                        "line {}: link {name:?}: <{}> without {attr}",
                        line(*s),
                        s.tag_name().name()
                    )
                })?;
                positive(v).ok_or_else(|| {
                    format!(
                        "line {}: link {name:?}: <{}> {attr}={v:?} is not a positive length in metres",
                        line(*s),
                        s.tag_name().name()
                    )
                })
            };
            let r = match s.tag_name().name() {
                "sphere" | "cylinder" | "capsule" => Some(number("radius")?),
                "box" => {
                    let size = s.attribute("size").unwrap_or("");
                    let mut sides: Vec<f64> =
                        size.split_whitespace().filter_map(positive).collect();
                    if sides.len() != 3 || size.split_whitespace().count() != 3 {
                        return Err(format!(
                            "line {}: link {name:?}: <box> size={size:?} is not three positive lengths in metres",
                            line(*s)
                        ));
                    }
                    sides.sort_by(f64::total_cmp);
                    Some(sides[0].hypot(sides[1]) / 2.0)
                }
                _ => None,
            };
            radius = match (radius, r) {
                (Some(a), Some(b)) => Some(a.max(b)),
                (a, b) => a.or(b),
            };
        }
        match radius {
            Some(r) => {
                out.radii.insert(name.to_string(), r);
            }
            None if !shapes.is_empty() => out.meshes_only.push(name.to_string()),
            None => {}
        }
    }
    Ok(out)
}

fn positive(v: &str) -> Option<f64> {
    v.trim()
        .parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: &str = r#"<?xml version="1.0"?>
<robot name="arm">
  <link name="base_link">
    <visual><geometry><box size="0.3 0.2 0.1"/></geometry></visual>
  </link>
  <link name="forearm">
    <collision><geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
    <collision><geometry><sphere radius="0.07"/></geometry></collision>
    <visual><geometry><sphere radius="0.5"/></geometry></visual>
  </link>
  <link name="hand">
    <collision><geometry><mesh filename="package://arm/hand.stl"/></geometry></collision>
  </link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="forearm"/></joint>
</robot>"#;

    #[test]
    fn links_get_the_radius_of_their_collision_geometry() {
        let r = radii(ARM).unwrap();
        // The box's two smaller sides 0.1 and 0.2: half their diagonal.
        assert!((r.radii["base_link"] - 0.05f64.hypot(0.1)).abs() < 1e-12);
        // Collision over visual, the larger of two shapes.
        assert_eq!(r.radii["forearm"], 0.07);
        assert_eq!(r.meshes_only, vec!["hand".to_string()]);
        assert!(!r.radii.contains_key("tool0") && !r.radii.contains_key("hand"));
    }

    #[test]
    fn a_urdf_that_does_not_parse_says_where() {
        let e = radii("<robot><link name=\"a\"></robot>").unwrap_err();
        assert!(e.starts_with("not XML"), "{e}");
        let e = radii("<sdf/>").unwrap_err();
        assert!(e.contains("root element is <sdf>"), "{e}");
        let bad = ARM.replace("radius=\"0.07\"", "radius=\"-1\"");
        let e = radii(&bad).unwrap_err();
        assert!(
            e.contains("line 8") && e.contains("forearm") && e.contains("radius=\"-1\""),
            "{e}"
        );
        let e = radii(&ARM.replace("0.3 0.2 0.1", "0.3 0.2")).unwrap_err();
        assert!(
            e.contains("base_link") && e.contains("three positive lengths"),
            "{e}"
        );
        let e = radii("<robot><link/></robot>").unwrap_err();
        assert!(e.contains("without a name"), "{e}");
    }
}
