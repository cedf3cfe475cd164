//! Perception: from a depth frame to the network's input. Owns depth-to-cloud ([`cloud`]),
//! table removal, object segmentation ([`segment`], chosen by [`Segmentation`]), the depth image
//! kept beside a scene ([`DepthView`]), and the pre-processing the model contract fixes
//! ([`prepare`]): centring, scaling into [-1, 1]^3, sampling 1024 points and putting them in the
//! canonical order.
//!
//! [`perceive`] is the one front end: `replay` runs it on a log's depth frame and the simulator on
//! its rendered ones, so both cut a frame the same way.

pub mod cloud;
pub mod prepare;
pub mod segment;
pub mod segmentation;
pub mod view;

use nalgebra::Isometry3;

use crate::log::{DepthImage, Intrinsics};

pub use segmentation::{MIN_OBJECT_POINTS, Segmentation};
pub use view::DepthView;

/// Every `STRIDE`-th pixel of a depth frame, in both directions, becomes a point.
pub const STRIDE: u32 = 2;
/// RANSAC tries of the table fit ([`cloud::fit_table`]).
pub const TABLE_FIT_ITERATIONS: usize = 300;
/// Points more than this above the fitted table stand on it (metres).
pub const TABLE_CUT: f32 = 0.004;

/// What perception could not find in a frame, or could not take from it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    #[error("depth frame is {}x{} but the camera info says {}x{}", .depth.0, .depth.1, .info.0, .info.1)]
    SizeMismatch { depth: (u32, u32), info: (u32, u32) },
    #[error("the depth frame has no valid readings (all zero or NaN)")]
    NoReadings,
    #[error("no table plane found among {points} points{}", holes(*.valid))]
    NoTable { points: usize, valid: f64 },
    #[error(
        "no object above the table: {above} points stand on it, the largest piece has {largest} (an object needs {MIN_OBJECT_POINTS}){}",
        holes(*.valid)
    )]
    NoObject {
        above: usize,
        largest: usize,
        valid: f64,
    },
    #[error("the object cloud is empty")]
    EmptyCloud,
    #[error("the object cloud has NaN or infinite points")]
    NonFiniteCloud,
}

/// What an error adds about a frame whose share `valid` of the sampled pixels has a reading:
/// nothing, or how much of it has none when that is most of it.
fn holes(valid: f64) -> String {
    if valid < 0.2 {
        format!(
            " ({:.0}% of the frame has no reading)",
            100.0 * (1.0 - valid)
        )
    } else {
        String::new()
    }
}

/// One depth frame as perception sees it: the cloud of every [`STRIDE`]-th pixel in the base
/// frame, the table fitted to it, and the points standing on the table.
#[derive(Debug, Clone)]
pub struct Perceived {
    /// Base-frame points of every [`STRIDE`]-th pixel with a reading, and their pixels.
    pub cloud: cloud::Cloud,
    pub table: cloud::Plane,
    /// Indices of the points more than [`TABLE_CUT`] above the table.
    pub above: Vec<usize>,
    /// The camera's position (base frame).
    pub eye: [f32; 3],
    /// Share of the sampled pixels with a reading.
    pub valid: f64,
}

impl Perceived {
    /// The objects standing on the table as `segmentation` cuts them, largest first, each a list
    /// of point indices.
    pub fn segments(&self, segmentation: Segmentation) -> Vec<Vec<usize>> {
        segmentation.split(&self.cloud, &self.above, self.eye)
    }

    /// The segments, or an error saying how close the frame came to holding an object.
    pub fn objects(&self, segmentation: Segmentation) -> Result<Vec<Vec<usize>>, PerceptionError> {
        let segments = self.segments(segmentation);
        if segments.is_empty() {
            let largest = cloud::segment(&self.cloud.points, &self.above, segmentation::VOXEL, 1)
                .first()
                .map_or(0, |c| c.len());
            return Err(PerceptionError::NoObject {
                above: self.above.len(),
                largest,
                valid: self.valid,
            });
        }
        Ok(segments)
    }

    /// The points of `indices`.
    pub fn points(&self, indices: &[usize]) -> Vec<[f32; 3]> {
        indices.iter().map(|i| self.cloud.points[*i]).collect()
    }
}

/// Perceives a depth frame seen with intrinsics `k` from `camera_pose` (base <- optical): the
/// cloud, the table (RANSAC driven by `seed`) and what stands on it. An error says what was
/// missing: readings or the table.
pub fn perceive(
    depth: &DepthImage,
    k: &Intrinsics,
    camera_pose: &Isometry3<f64>,
    seed: u64,
) -> Result<Perceived, PerceptionError> {
    let c = cloud::depth_to_cloud(depth, k, camera_pose, STRIDE)?;
    let s = STRIDE as f64;
    let valid = c.points.len() as f64 / ((depth.width as f64 / s) * (depth.height as f64 / s));
    let table = cloud::fit_table(&c.points, TABLE_FIT_ITERATIONS, seed).ok_or(
        PerceptionError::NoTable {
            points: c.points.len(),
            valid,
        },
    )?;
    let above = cloud::above_table(&c.points, &table, TABLE_CUT);
    let t = camera_pose.translation.vector;
    Ok(Perceived {
        cloud: c,
        table,
        above,
        eye: [t.x as f32, t.y as f32, t.z as f32],
        valid,
    })
}
