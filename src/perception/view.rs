//! A depth image with its pinhole and the camera's pose in the world: what perception cut a
//! scene from, kept so that grasps can tell space the camera saw to be free from space hidden
//! behind a surface ([`DepthView::seen_free`]).

use nalgebra::Isometry3;
use parry3d::math::{Pose, Vector};

use crate::{
    geom,
    log::{DepthImage, Intrinsics},
};

/// The depth image the scene was seen in, for telling seen free space from space hidden behind a
/// surface.
#[derive(Debug, Clone)]
pub struct DepthView {
    /// Metres along the optical axis, NaN where there is no reading; row-major.
    pub depth: Vec<f32>,
    pub width: u32,
    pub height: u32,
    /// Pixel of `depth[0]` in the full image (for a rendered rectangle).
    pub origin: (u32, u32),
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    /// The camera's optical frame (z forward, x right, y down) in the world.
    pub camera: Pose,
}

/// Depth by which a seen surface must lie in front of a point for the point to count as hidden
/// (metres; the sensor's noise is a few millimetres).
pub const HIDDEN_MARGIN: f32 = 0.006;

impl DepthView {
    /// A log's depth frame as a view: its pixels (taken, not copied), the pinhole of its camera
    /// info, and the optical frame's pose in the world (base <- optical).
    pub fn of_frame(depth: DepthImage, k: &Intrinsics, camera: &Isometry3<f64>) -> DepthView {
        let size = (depth.width, depth.height);
        DepthView::new(depth.depth_m, size, (0, 0), k, geom::pose(camera))
    }

    /// The `width x height` rectangle `depth` (metres, row-major) whose top-left pixel is
    /// `origin` in the image of a camera with intrinsics `k` at `camera` (optical frame in the
    /// world).
    pub fn new(
        depth: Vec<f32>,
        (width, height): (u32, u32),
        origin: (u32, u32),
        k: &Intrinsics,
        camera: Pose,
    ) -> DepthView {
        DepthView {
            depth,
            width,
            height,
            origin,
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            camera,
        }
    }

    /// Whether the camera saw past `q` (`Some(true)`: the pixel's surface lies behind it), saw a
    /// surface in front of it (`Some(false)`: `q` is hidden), or cannot tell (`None`: outside
    /// the image or no reading).
    pub fn seen_free(&self, q: Vector) -> Option<bool> {
        let (i, z) = self.pixel(q)?;
        let d = self.depth[i];
        d.is_finite().then_some(d > z - HIDDEN_MARGIN)
    }

    /// The pixel world point `q` falls on, as its index in this view's row-major `width x height`
    /// grid, and `q`'s depth along the optical axis; `None` behind the camera or outside the view.
    pub fn pixel(&self, q: Vector) -> Option<(usize, f32)> {
        let c = self.camera.inverse_transform_point(q);
        if c.z <= 0.0 {
            return None;
        }
        let u = (self.fx * c.x / c.z + self.cx).round() - self.origin.0 as f32;
        let v = (self.fy * c.y / c.z + self.cy).round() - self.origin.1 as f32;
        if u < 0.0 || v < 0.0 || u >= self.width as f32 || v >= self.height as f32 {
            return None;
        }
        Some((v as usize * self.width as usize + u as usize, c.z))
    }
}
