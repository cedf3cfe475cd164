//! How the points standing on the table are split into objects ([`Segmentation`]): by voxel
//! connectivity ([`cloud::segment`]), into locally convex patches ([`segment::convex`]) or into
//! surfaces on the depth image's pixel grid ([`segment::surface`]), the last two for piles.

use super::{
    cloud::{self, Cloud},
    segment,
};

/// Voxel size of [`Segmentation::Voxel`] (metres).
pub const VOXEL: f32 = 0.01;

/// How perception finds the objects above the table; also the
/// `--segmentation` of `replay`, `simulate` and `evaluate` (each variant's doc is its help).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Segmentation {
    /// By the attempt's scenario: `surface` for a pile, `voxel` for an isolated object or when
    /// the log does not say (docs/perception.md has the figures).
    #[default]
    Auto,
    /// 1 cm voxels connected through their 26 neighbours (touching objects merge; a single
    /// object stays whole).
    Voxel,
    /// Locally convex patches (`perception::segment::convex`): touching objects come apart,
    /// curved ones (mugs, bowls) may split.
    Convex,
    /// Surfaces on the depth image's pixel grid (`perception::segment::surface`): cut at depth
    /// edges and concave folds between pixels, joined again where a seam is convex.
    Surface,
}

/// Segments smaller than this (points) are not taken for an object.
pub const MIN_OBJECT_POINTS: usize = 40;

impl Segmentation {
    /// The segmentation for an attempt of `scenario` (the log's `attempt_start`): [`Auto`]
    /// becomes [`Surface`] for `pile` and [`Voxel`] otherwise; the others stay as they are.
    ///
    /// [`Auto`]: Segmentation::Auto
    /// [`Surface`]: Segmentation::Surface
    /// [`Voxel`]: Segmentation::Voxel
    pub fn for_scenario(self, scenario: Option<&str>) -> Segmentation {
        match (self, scenario) {
            (Segmentation::Auto, Some("pile")) => Segmentation::Surface,
            (Segmentation::Auto, _) => Segmentation::Voxel,
            (s, _) => s,
        }
    }

    /// The objects among `cloud.points[above]` (the points standing on the table), seen from
    /// `eye` (the camera's position, same frame), largest first, each a list of point indices.
    /// [`Segmentation::Auto`] splits as `Voxel` (the scenario unknown; see [`Self::for_scenario`]).
    pub fn split(self, cloud: &Cloud, above: &[usize], eye: [f32; 3]) -> Vec<Vec<usize>> {
        let points = &cloud.points;
        match self {
            Segmentation::Auto | Segmentation::Voxel => {
                cloud::segment(points, above, VOXEL, MIN_OBJECT_POINTS)
            }
            Segmentation::Convex => segment::convex(
                points,
                above,
                eye,
                &segment::ConvexSettings {
                    min_points: MIN_OBJECT_POINTS,
                    ..Default::default()
                },
            ),
            Segmentation::Surface => segment::surface(
                points,
                &cloud.pixels,
                above,
                eye,
                cloud.stride,
                &segment::SurfaceSettings {
                    min_points: MIN_OBJECT_POINTS,
                    ..Default::default()
                },
            ),
        }
    }
}
