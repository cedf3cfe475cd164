//! A rendered frame through the replay's perception, with the truth kept: the cloud of every 2nd
//! pixel (as `replay` builds it), the table fitted to it, the points above the table, and for
//! every point the index of the object its pixel hit (-1 for the table). The segmentation
//! benchmark scores segments against that truth, and the dataset's pile views take the segment
//! replay would see of their object.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use parry3d::math::Vector;

use super::camera::{Camera, Frame};
use crate::{
    grasp::Segmentation,
    log::{DepthImage, Intrinsics},
    perception::cloud,
};

/// The stride `replay` back-projects depth frames with.
pub const STRIDE: u32 = 2;

/// A frame as perception sees it (module doc).
#[derive(Debug, Clone)]
pub struct Perceived {
    /// Base-frame points of every [`STRIDE`]-th pixel with a reading.
    pub points: Vec<[f32; 3]>,
    /// Indices of the points above the fitted table (4 mm, as replay).
    pub above: Vec<usize>,
    /// Per point: the object its pixel hit, -1 for the table.
    pub truth: Vec<i32>,
    /// The camera's position (base frame).
    pub eye: [f32; 3],
}

impl Perceived {
    /// The segments of the points above the table, as replay cuts the frame with
    /// `segmentation`, largest first.
    pub fn segments(&self, segmentation: Segmentation) -> Vec<Vec<usize>> {
        segmentation.split(&self.points, &self.above, self.eye)
    }

    /// Point `i` as a vector.
    pub fn point(&self, i: usize) -> Vector {
        let p = self.points[i];
        Vector::new(p[0], p[1], p[2])
    }

    /// How many of `segment`'s points belong to `object`.
    pub fn overlap(&self, segment: &[usize], object: usize) -> usize {
        segment
            .iter()
            .filter(|i| self.truth[**i] == object as i32)
            .count()
    }
}

/// The camera as a log records it: intrinsics and the optical frame's pose (base <- optical).
pub fn log_camera(cam: &Camera) -> (Intrinsics, Isometry3<f64>) {
    let k = Intrinsics {
        width: cam.k.width,
        height: cam.k.height,
        fx: cam.k.fx as f64,
        fy: cam.k.fy as f64,
        cx: cam.k.cx as f64,
        cy: cam.k.cy as f64,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        frame_id: "camera".into(),
    };
    let (t, q) = (cam.pose.translation, cam.pose.rotation);
    let pose = Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    );
    (k, pose)
}

/// Perceives a full rendered frame (`camera::render`); `None` when it has no readings or no
/// table plane is found (`seed` drives the plane fit, as replay's attempt seed does).
pub fn perceive(frame: &Frame, cam: &Camera, seed: u64) -> Option<Perceived> {
    if frame.origin != (0, 0) || frame.width != cam.k.width || frame.height != cam.k.height {
        return None;
    }
    let depth = DepthImage {
        width: frame.width,
        height: frame.height,
        frame_id: "camera".into(),
        stamp_ns: 0,
        depth_m: frame.depth_m.clone(),
    };
    let (k, pose) = log_camera(cam);
    let c = cloud::depth_to_cloud(&depth, &k, &pose, STRIDE).ok()?;
    let plane = cloud::fit_table(&c.points, 300, seed)?;
    let above = cloud::above_table(&c.points, &plane, 0.004);
    let truth = c
        .pixels
        .iter()
        .map(|(u, v)| frame.hits[(v * frame.width + u) as usize].map_or(-1, |h| h.object))
        .collect();
    let t = cam.pose.translation;
    Some(Perceived {
        points: c.points,
        above,
        truth,
        eye: [t.x, t.y, t.z],
    })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::sim::{camera, objects::builtin_catalog, scene};

    #[test]
    fn an_isolated_object_is_seen_above_the_table_and_its_points_carry_its_id() {
        let cat = builtin_catalog();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let s = scene::isolated(Arc::clone(&cat[0]), &mut rng).unwrap();
        let cam = Camera::rig();
        let f = camera::render(&s, &cam, Some(4));
        let p = perceive(&f, &cam, 4).unwrap();
        assert_eq!(p.points.len(), p.truth.len());
        let on_object = p.above.iter().filter(|i| p.truth[**i] == 0).count();
        assert!(on_object > 100, "{on_object} object points above the table");
        // Nearly every point above the table is the object's (a few noisy table points may be).
        assert!(on_object * 10 >= p.above.len() * 9);
        let segs = p.segments(Segmentation::Convex);
        assert!(!segs.is_empty());
        assert!(p.overlap(&segs[0], 0) * 2 > segs[0].len());
        // A cropped frame is not what replay sees.
        let rect = camera::object_rect(&s, &cam, 0, 4);
        assert!(perceive(&camera::render_rect(&s, &cam, rect, Some(4)), &cam, 4).is_none());
    }
}
