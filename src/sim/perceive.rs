//! A rendered frame through perception's front end ([`perception::perceive`], as `replay` runs
//! it), with the truth kept: for every point of the cloud the index of the object its pixel hit
//! (-1 for the table). The segmentation benchmark scores segments against that truth, the pile
//! planner finds the object under a grasp, and the dataset's pile views take the segment replay
//! would see of their object.

use nalgebra::Isometry3;
use parry3d::math::Vector;

use super::camera::{Camera, Frame};
use crate::{
    geom,
    log::{DepthImage, Intrinsics},
    perception::{self, DepthView, Segmentation},
};

/// A frame as perception sees it, with the truth (module doc).
#[derive(Debug, Clone)]
pub struct Perceived {
    /// What perception sees: the cloud, the table, the points above it.
    pub seen: perception::Perceived,
    /// Per point of the cloud: the object its pixel hit, -1 for the table.
    pub truth: Vec<i32>,
}

impl std::ops::Deref for Perceived {
    type Target = perception::Perceived;
    fn deref(&self) -> &perception::Perceived {
        &self.seen
    }
}

impl Perceived {
    /// The segments of the points above the table, as replay cuts the frame with
    /// `segmentation`, largest first.
    pub fn segments(&self, segmentation: Segmentation) -> Vec<Vec<usize>> {
        self.seen.segments(segmentation)
    }

    /// Point `i` as a vector.
    pub fn point(&self, i: usize) -> Vector {
        geom::vector(self.cloud.points[i])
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
    (cam.k().clone(), geom::isometry(&cam.pose))
}

/// Perceives a full rendered frame (`camera::render`); `None` when it has no readings or no
/// table plane is found (`seed` drives the plane fit, as replay's attempt seed does).
pub fn perceive(frame: &Frame, cam: &Camera, seed: u64) -> Option<Perceived> {
    if frame.origin != (0, 0) || frame.width != cam.k().width || frame.height != cam.k().height {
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
    let seen = perception::perceive(&depth, &k, &pose, seed).ok()?;
    let truth = seen
        .cloud
        .pixels
        .iter()
        .map(|(u, v)| frame.hits[(v * frame.width + u) as usize].map_or(-1, |h| h.object))
        .collect();
    Some(Perceived { seen, truth })
}

/// The simulator's instance id (object index + 1, 0 for the table) at the pixel of base-frame
/// point `p` in the instance-id image `ids` of the frame `view` shows ([`DepthView::pixel`]);
/// `None` outside the frame.
pub fn instance_at(p: &[f32; 3], view: &DepthView, ids: &[u16]) -> Option<u16> {
    view.pixel(geom::vector(*p))
        .and_then(|(i, _)| ids.get(i).copied())
}

/// How much of `segment` (base-frame points) is object `id`'s, by the simulator's instance-id image
/// `ids` of the frame `view` shows (the same pixel grid; object index + 1, 0 for the table), and
/// how much of that object's points in `scene` the segment holds: the shares `(own, seen)`. Each
/// point is looked up at its pixel ([`DepthView::pixel`]). `None` for an empty segment.
pub fn segment_truth(
    segment: &[[f32; 3]],
    scene: &[[f32; 3]],
    view: &DepthView,
    ids: &[u16],
    id: u16,
) -> Option<(f64, f64)> {
    if segment.is_empty() {
        return None;
    }
    let id_at = |p: &[f32; 3]| instance_at(p, view, ids);
    let own = segment.iter().filter(|p| id_at(p) == Some(id)).count();
    let everywhere = scene.iter().filter(|p| id_at(p) == Some(id)).count();
    Some((
        own as f64 / segment.len() as f64,
        own as f64 / everywhere.max(1) as f64,
    ))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::{
        perception::{cloud, segment},
        sim::{camera, objects::builtin_catalog, scene},
    };

    /// The first catalogue object alone on the table (seed 4), its full frame and what
    /// perception sees of it.
    fn isolated() -> (scene::Scene, Camera, Frame, Perceived) {
        let cat = builtin_catalog();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let s = scene::isolated(Arc::clone(&cat[0]), &mut rng).unwrap();
        let cam = Camera::rig();
        let f = camera::render(&s, &cam, Some(4));
        let p = perceive(&f, &cam, 4).unwrap();
        (s, cam, f, p)
    }

    #[test]
    fn an_isolated_object_is_seen_above_the_table_and_its_points_carry_its_id() {
        let (s, cam, _, p) = isolated();
        assert_eq!(p.cloud.points.len(), p.truth.len());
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

    #[test]
    fn segment_truth_finds_the_object_under_its_points() {
        let (_, cam, f, p) = isolated();
        let ids = f.instance_ids();
        let view = camera::depth_view(&f, &cam);
        let pts =
            |idx: &[usize]| -> Vec<[f32; 3]> { idx.iter().map(|i| p.cloud.points[*i]).collect() };
        let object: Vec<usize> = p
            .above
            .iter()
            .copied()
            .filter(|i| p.truth[*i] == 0)
            .collect();
        let scene = pts(&p.above);
        let truth = |seg: &[[f32; 3]], id| segment_truth(seg, &scene, &view, &ids, id);
        // The object's own points: all its own, all of it.
        let (own, seen) = truth(&pts(&object), 1).unwrap();
        assert!(own > 0.99 && seen > 0.99, "{own} {seen}");
        // Half of them: all its own, half of it; another id owns none.
        let (own, seen) = truth(&pts(&object[..object.len() / 2]), 1).unwrap();
        assert!(own > 0.99 && (0.45..0.55).contains(&seen), "{own} {seen}");
        assert_eq!(truth(&pts(&object), 2).unwrap().0, 0.0);
        assert!(truth(&[], 1).is_none());
    }

    /// Piles of five objects of the catalogue as perception sees them (seeds `first..`).
    fn piles(first: u64, n: u64) -> Vec<Perceived> {
        let cat = builtin_catalog();
        (first..first + n)
            .filter_map(|seed| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let objects = (0..5)
                    .map(|_| Arc::clone(&cat[rand::Rng::random_range(&mut rng, 0..cat.len())]))
                    .collect();
                let pile = scene::pile(objects, &mut rng).ok()?;
                let cam = Camera::rig();
                perceive(&camera::render(&pile, &cam, Some(seed)), &cam, seed)
            })
            .collect()
    }

    fn matched(frames: &[Perceived], segmentation: Segmentation) -> segment::Score {
        let mut total = segment::Score::default();
        for f in frames {
            total.add(&segment::score(
                &f.segments(segmentation),
                &f.truth,
                &f.above,
                40,
            ));
        }
        total
    }

    #[test]
    fn surfaces_part_touching_objects_of_piles_better_than_voxels_and_convex_patches() {
        let frames = piles(1000, 6);
        assert_eq!(frames.len(), 6);
        let voxel = matched(&frames, Segmentation::Voxel);
        let convex = matched(&frames, Segmentation::Convex);
        let surface = matched(&frames, Segmentation::Surface);
        assert!(surface.objects >= 25, "{surface:?}");
        assert!(surface.matched > convex.matched, "{surface:?} {convex:?}");
        assert!(convex.matched > voxel.matched, "{convex:?} {voxel:?}");
        assert!(surface.matched * 100 >= surface.objects * 85, "{surface:?}");
        assert!(surface.under_segmented < voxel.under_segmented);
        // Every segment is a set of distinct points above the table, no point in two.
        for f in &frames {
            let segs = f.segments(Segmentation::Surface);
            let mut seen = std::collections::HashSet::new();
            for s in &segs {
                assert!(s.len() >= crate::perception::MIN_OBJECT_POINTS);
                assert!(s.windows(2).all(|w| w[0] < w[1]));
                for i in s {
                    assert!(f.above.binary_search(i).is_ok());
                    assert!(seen.insert(*i));
                }
            }
        }
    }

    #[test]
    fn surfaces_keep_a_single_object_whole() {
        let cat = builtin_catalog();
        let cam = Camera::rig();
        let mut total = segment::Score::default();
        for (k, model) in cat.iter().enumerate() {
            let seed = 40 + k as u64;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let s = scene::isolated(Arc::clone(model), &mut rng).unwrap();
            let p = perceive(&camera::render(&s, &cam, Some(seed)), &cam, seed).unwrap();
            let segs = p.segments(Segmentation::Surface);
            total.add(&segment::score(&segs, &p.truth, &p.above, 40));
        }
        assert_eq!(total.objects, cat.len());
        // Every object of the catalogue, alone: at least 93% matched (85 of 90 at the fold
        // threshold 0.04, 87 at 0.02; voxel connectivity keeps them all, which is why isolated
        // attempts are cut that way).
        assert!(total.matched * 100 >= total.objects * 93, "{total:?}");
        assert!(total.mean_iou() > 0.9, "{total:?}");
    }

    #[test]
    fn surfaces_of_too_few_points_are_no_object() {
        let cloud = cloud::Cloud {
            points: vec![[0.0, 0.0, 0.1], [0.003, 0.0, 0.1], [0.0, 0.003, 0.1]],
            pixels: vec![(10, 10), (12, 10), (10, 12)],
            stride: 2,
            ..Default::default()
        };
        assert!(
            Segmentation::Surface
                .split(&cloud, &[0, 1, 2], [0.0, 0.0, 1.0])
                .is_empty()
        );
        assert!(
            Segmentation::Surface
                .split(&cloud, &[], [0.0, 0.0, 1.0])
                .is_empty()
        );
    }
}
