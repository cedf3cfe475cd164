//! What the attempt view marks on the depth frame, as pixels of the frame: the segment that was
//! classified, the points taken out as the robot's body, and the workspace box's edges, each
//! projected through the attempt's camera (pinhole). Data only: [`super::ui`] draws it.

use nalgebra::Isometry3;

use crate::{
    log::{Intrinsics, rig::topics::Workspace},
    replay::AttemptReplay,
};

/// Pixels (u, v) of the depth frame to mark.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DepthMarks {
    pub segment: Vec<(u32, u32)>,
    pub robot: Vec<(u32, u32)>,
    pub workspace: Vec<(u32, u32)>,
}

/// Samples along each workspace edge.
const EDGE_SAMPLES: usize = 64;

/// The 12 edges of the workspace box (base frame).
pub fn workspace_edges(w: &Workspace) -> Vec<([f32; 3], [f32; 3])> {
    let corner =
        |i: usize| [0, 1, 2].map(|a| if i >> a & 1 == 1 { w.max[a] } else { w.min[a] } as f32);
    let mut out = Vec::new();
    for i in 0..8usize {
        for bit in [1usize, 2, 4] {
            if i & bit == 0 {
                out.push((corner(i), corner(i | bit)));
            }
        }
    }
    out
}

/// The marks of `pred` on its attempt's frame.
pub fn depth_marks(k: &Intrinsics, pose: &Isometry3<f64>, pred: &AttemptReplay) -> DepthMarks {
    let of = |pts: &[[f32; 3]]| -> Vec<(u32, u32)> {
        pts.iter()
            .filter_map(|p| k.project(pose, [p[0] as f64, p[1] as f64, p[2] as f64]))
            .collect()
    };
    let mut workspace = Vec::new();
    for (a, b) in pred
        .workspace
        .as_ref()
        .map(workspace_edges)
        .unwrap_or_default()
    {
        for s in 0..=EDGE_SAMPLES {
            let t = s as f32 / EDGE_SAMPLES as f32;
            let p = [0, 1, 2].map(|x| (a[x] + (b[x] - a[x]) * t) as f64);
            workspace.extend(k.project(pose, p));
        }
    }
    DepthMarks {
        segment: of(&pred.points),
        robot: of(&pred.robot),
        workspace,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::rig::topics::Workspace;

    fn k() -> Intrinsics {
        Intrinsics {
            width: 640,
            height: 480,
            fx: 500.0,
            fy: 500.0,
            cx: 320.0,
            cy: 240.0,
            distortion_model: String::new(),
            d: vec![],
            frame_id: String::new(),
        }
    }

    /// A camera 1 m above the origin looking straight down.
    fn pose() -> Isometry3<f64> {
        Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.0),
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            ),
        )
    }

    #[test]
    fn points_and_the_workspace_land_where_the_camera_sees_them() {
        assert_eq!(k().project(&pose(), [0.0, 0.0, 0.0]), Some((320, 240)));
        // 0.1 m along +x, 1 m away: 50 pixels right; +y is down the image's -v (the camera is
        // turned about x).
        assert_eq!(k().project(&pose(), [0.1, 0.1, 0.0]), Some((370, 190)));
        assert_eq!(k().project(&pose(), [0.0, 0.0, 2.0]), None);
        assert_eq!(k().project(&pose(), [5.0, 0.0, 0.0]), None);
        let pred = AttemptReplay {
            points: vec![[0.0, 0.0, 0.0]],
            robot: vec![[0.1, 0.1, 0.0], [0.0, 0.0, 2.0]],
            workspace: Some(Workspace {
                min: [-0.2, -0.2, 0.0],
                max: [0.2, 0.2, 0.3],
            }),
            ..Default::default()
        };
        let m = depth_marks(&k(), &pose(), &pred);
        assert_eq!(m.segment, vec![(320, 240)]);
        assert_eq!(m.robot, vec![(370, 190)]);
        // The box's floor edges at 1 m are 100 pixels from the centre; its top's at 0.7 m, 143.
        assert!(m.workspace.contains(&(420, 340)) && m.workspace.contains(&(220, 140)));
        assert!(m.workspace.iter().any(|p| p.0 >= 462));
        assert!(
            m.workspace
                .iter()
                .all(|p| !(250..390).contains(&p.0) || !(170..310).contains(&p.1))
        );
    }
}
