//! The table as a real sensor sees it, and the points to distrust.
//!
//! A real depth camera does not see a flat table flat: stereo and structured-light sensors bend a
//! plane by millimetres to centimetres over a metre, and their noise grows with range (about with
//! its square for stereo). So the table is not cut at a fixed height over one plane:
//!
//! - [`Ground::fit`] takes the RANSAC plane ([`super::cloud::fit_table`]) and fits a smooth
//!   quadratic height correction to the points near it (robustly: Tukey-weighted least squares,
//!   so the feet of objects standing on the table do not lift it), evaluated only inside the
//!   region the table was seen in;
//! - it measures the depth noise where it is: the spread (MAD) of the table points' residual
//!   heights in bands of range from the camera;
//! - a point stands on the table when it is more than [`Ground::cut`] above the corrected table:
//!   [`CUT_SIGMAS`] times the noise at its range, never less than [`super::TABLE_CUT`].
//!
//! [`veils`] finds the flying pixels of depth edges (mixed foreground and background readings
//! that float between them): a point on a surface seen nearly edge-on from both sides along a row
//! or a column. They are left out of the objects.

use nalgebra::{SMatrix, SVector};

use super::cloud::{Cloud, Plane};
use crate::log::Intrinsics;

/// Points within this of the RANSAC plane may be table (metres).
pub const BAND: f32 = 0.025;
/// A point stands on the table above this many standard deviations of the noise at its range.
pub const CUT_SIGMAS: f32 = 3.0;
/// A point this many standard deviations above the table still belongs to an object it touches
/// ([`super::thin`]).
pub const LOW_SIGMAS: f32 = 2.0;
/// Ranges (metres from the camera) the noise is measured in bands of.
const NOISE_BAND: f32 = 0.1;
/// How far apart (metres, along an image row) the table points are whose difference measures
/// the noise.
const NOISE_APART: f32 = 0.02;
/// Table points a band of range needs for its own noise figure.
const NOISE_MIN_POINTS: usize = 200;
/// Tukey's biweight constant, in robust standard deviations.
const TUKEY: f32 = 4.685;
/// Table points the correction needs; with fewer it stays flat.
const MIN_FIT_POINTS: usize = 60;
/// A point whose neighbours on both sides along a row or column lie this steeply (the depth step
/// per lateral step) is seen within about 10 degrees of edge-on.
const EDGE_ON: f32 = 5.67;

/// The table: the RANSAC plane, a quadratic correction of its height over the base frame's x, y,
/// and the depth noise by range.
#[derive(Debug, Clone, PartialEq)]
pub struct Ground {
    pub plane: Plane,
    /// Correction = c0 + c1 dx + c2 dy + c3 dx^2 + c4 dx dy + c5 dy^2, with (dx, dy) the offset
    /// from `centre`, clamped to `[lo, hi]` (where the table was seen).
    pub coefficients: [f32; 6],
    pub centre: [f32; 2],
    pub lo: [f32; 2],
    pub hi: [f32; 2],
    /// Standard deviation of the table's residual heights per band of range (metres), the
    /// band's centre first; empty where no band had points enough.
    pub noise: Vec<(f32, f32)>,
    /// The camera's position (base frame), ranges measured from it.
    pub eye: [f32; 3],
}

fn terms(dx: f32, dy: f32) -> SVector<f32, 6> {
    SVector::<f32, 6>::from([1.0, dx, dy, dx * dx, dx * dy, dy * dy])
}

/// The median of `v` (reordered); 0 when empty.
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let m = v.len() / 2;
    *v.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
}

impl Ground {
    /// A flat ground: the plane as it is, no noise measured.
    pub fn flat(plane: Plane, eye: [f32; 3]) -> Ground {
        Ground {
            plane,
            coefficients: [0.0; 6],
            centre: [0.0; 2],
            lo: [0.0; 2],
            hi: [0.0; 2],
            noise: Vec::new(),
            eye,
        }
    }

    /// Fits the correction and the noise to `points` near `plane`, seen from `eye`.
    pub fn fit(cloud: &Cloud, plane: Plane, eye: [f32; 3]) -> Ground {
        let points = &cloud.points;
        let near: Vec<usize> = (0..points.len())
            .filter(|i| plane.height(&points[*i]).abs() < BAND)
            .collect();
        let mut g = Ground::flat(plane, eye);
        if near.len() < MIN_FIT_POINTS {
            return g;
        }
        // At most ~20k points for the fit, evenly spread over the candidates.
        let step = near.len().div_ceil(20_000);
        let sample: Vec<[f32; 3]> = near.iter().step_by(step).map(|i| points[*i]).collect();
        let n = sample.len() as f32;
        g.centre = [
            sample.iter().map(|p| p[0]).sum::<f32>() / n,
            sample.iter().map(|p| p[1]).sum::<f32>() / n,
        ];
        let axis = |k: usize| {
            let mut v: Vec<f32> = sample.iter().map(|p| p[k]).collect();
            v.sort_unstable_by(f32::total_cmp);
            (v[v.len() / 100], v[v.len() - 1 - v.len() / 100])
        };
        let (x, y) = (axis(0), axis(1));
        g.lo = [x.0 - g.centre[0], y.0 - g.centre[1]];
        g.hi = [x.1 - g.centre[0], y.1 - g.centre[1]];
        let heights: Vec<f32> = sample.iter().map(|p| plane.height(p)).collect();
        let mut weights = vec![1.0f32; sample.len()];
        let mut c = SVector::<f32, 6>::zeros();
        for _ in 0..6 {
            let mut a = SMatrix::<f32, 6, 6>::zeros();
            let mut b = SVector::<f32, 6>::zeros();
            for ((p, h), w) in sample.iter().zip(&heights).zip(&weights) {
                if *w <= 0.0 {
                    continue;
                }
                let t = terms(p[0] - g.centre[0], p[1] - g.centre[1]);
                a += t * t.transpose() * *w;
                b += t * (*w * h);
            }
            let Some(solved) = a.lu().solve(&b) else {
                break;
            };
            c = solved;
            let mut r: Vec<f32> = sample
                .iter()
                .zip(&heights)
                .map(|(p, h)| (h - c.dot(&terms(p[0] - g.centre[0], p[1] - g.centre[1]))).abs())
                .collect();
            let scale = (1.4826 * median(&mut r.clone())).max(5e-4);
            for (w, r) in weights.iter_mut().zip(r.iter_mut()) {
                let u = *r / (TUKEY * scale);
                *w = if u < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
            }
        }
        g.coefficients = c.into();
        g.noise = if cloud.focal > 0.0 && cloud.pixels.len() == points.len() {
            g.local_noise(cloud, &near, step)
        } else {
            g.spread(&sample, &weights, step)
        };
        g
    }

    /// The noise per band of range as the spread (MAD) of the residual heights of the table
    /// points the fit kept (`sample`, each standing for `step` points).
    fn spread(&self, sample: &[[f32; 3]], weights: &[f32], step: usize) -> Vec<(f32, f32)> {
        let mut bands: std::collections::BTreeMap<i32, Vec<f32>> = Default::default();
        for (p, w) in sample.iter().zip(weights) {
            if *w > 0.0 {
                let band = (self.range(p) / NOISE_BAND).floor() as i32;
                bands.entry(band).or_default().push(self.residual(p));
            }
        }
        bands
            .into_iter()
            .filter(|(_, r)| r.len() * step >= NOISE_MIN_POINTS)
            .map(|(band, mut r)| {
                let m = median(&mut r);
                let mut dev: Vec<f32> = r.iter().map(|x| (x - m).abs()).collect();
                ((band as f32 + 0.5) * NOISE_BAND, 1.4826 * median(&mut dev))
            })
            .collect()
    }

    /// The noise per band of range from differences between table points [`NOISE_APART`] apart
    /// along image rows: what a bend of the table slower than that cannot add (the correction is
    /// quadratic; a real table and sensor bend on finer scales too). `near` are the points near
    /// the plane, every `step`-th of them used.
    fn local_noise(&self, cloud: &Cloud, near: &[usize], step: usize) -> Vec<(f32, f32)> {
        let s = cloud.stride.max(1);
        let at: std::collections::HashMap<(u32, u32), usize> =
            near.iter().map(|i| (cloud.pixels[*i], *i)).collect();
        let mut bands: std::collections::BTreeMap<i32, Vec<f32>> = Default::default();
        for &i in near.iter().step_by(step) {
            let p = &cloud.points[i];
            let r = self.residual(p);
            if r.abs() > BAND / 2.0 {
                continue;
            }
            let range = self.range(p);
            let cells = (NOISE_APART * cloud.focal / (range.max(0.05) * s as f32))
                .round()
                .max(1.0) as u32;
            let (u, v) = cloud.pixels[i];
            let Some(&j) = at.get(&(u + cells * s, v)) else {
                continue;
            };
            let d = r - self.residual(&cloud.points[j]);
            let band = (range / NOISE_BAND).floor() as i32;
            bands.entry(band).or_default().push(d);
        }
        bands
            .into_iter()
            .filter(|(_, d)| d.len() * step >= NOISE_MIN_POINTS)
            .map(|(band, mut d)| {
                let m = median(&mut d);
                let mut dev: Vec<f32> = d.iter().map(|x| (x - m).abs()).collect();
                // A difference of two readings has sqrt(2) times the noise of one.
                let sigma = 1.4826 * median(&mut dev) / std::f32::consts::SQRT_2;
                ((band as f32 + 0.5) * NOISE_BAND, sigma)
            })
            .collect()
    }

    /// Distance of `p` from the camera.
    pub fn range(&self, p: &[f32; 3]) -> f32 {
        let d = [p[0] - self.eye[0], p[1] - self.eye[1], p[2] - self.eye[2]];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// The correction of the plane's height at `p`'s place.
    pub fn correction(&self, p: &[f32; 3]) -> f32 {
        let dx = (p[0] - self.centre[0]).clamp(self.lo[0], self.hi[0]);
        let dy = (p[1] - self.centre[1]).clamp(self.lo[1], self.hi[1]);
        SVector::<f32, 6>::from(self.coefficients).dot(&terms(dx, dy))
    }

    /// Height of `p` above the corrected table.
    pub fn residual(&self, p: &[f32; 3]) -> f32 {
        self.plane.height(p) - self.correction(p)
    }

    /// The depth noise at `range` (metres): the nearest measured band's, else 0.
    pub fn noise_at(&self, range: f32) -> f32 {
        self.noise
            .iter()
            .min_by(|a, b| (a.0 - range).abs().total_cmp(&(b.0 - range).abs()))
            .map_or(0.0, |n| n.1)
    }

    /// How far above the corrected table a point at `p` must be to stand on it.
    pub fn cut(&self, p: &[f32; 3]) -> f32 {
        self.cuts(self.noise_at(self.range(p))).1
    }

    /// The low cut and the cut where the noise is `noise`: [`LOW_SIGMAS`] and [`CUT_SIGMAS`] of
    /// it, neither less than the fixed cut.
    fn cuts(&self, noise: f32) -> (f32, f32) {
        (
            (LOW_SIGMAS * noise).max(super::TABLE_CUT),
            (CUT_SIGMAS * noise).max(super::TABLE_CUT),
        )
    }

    /// Where `p` stands against the table: its height and the two cuts at its range.
    pub fn level(&self, p: &[f32; 3]) -> Level {
        let (low_cut, cut) = self.cuts(self.noise_at(self.range(p)));
        Level {
            height: self.residual(p),
            low_cut,
            cut,
        }
    }

    /// [`Ground::level`] of each of `points`.
    pub fn levels(&self, points: &[[f32; 3]]) -> Vec<Level> {
        points.iter().map(|p| self.level(p)).collect()
    }
}

/// A point's height above the corrected table and the cuts it is measured against there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    pub height: f32,
    /// Above this a point belongs to an object it touches ([`super::thin`]).
    pub low_cut: f32,
    /// Above this it stands on the table ([`Ground::cut`]).
    pub cut: f32,
}

impl Level {
    /// Whether the point stands on the table.
    pub fn stands(&self) -> bool {
        self.height > self.cut
    }

    /// Whether it is a little above the table: between the low cut and the cut, not standing on
    /// the table by itself but part of an object it touches.
    pub fn low(&self) -> bool {
        self.height > self.low_cut && !self.stands()
    }
}

/// Indices of the points whose level `keep` holds.
pub fn indices(levels: &[Level], keep: impl Fn(usize, &Level) -> bool) -> Vec<usize> {
    (0..levels.len())
        .filter(|i| keep(*i, &levels[*i]))
        .collect()
}

/// Per point of `cloud` (taken every `cloud.stride`-th pixel of a frame seen with `k`, `depth_m`
/// its readings): whether it is a flying pixel, its neighbours before and after it along its row
/// or its column both stepping away in depth, the same way, more than `EDGE_ON` times the
/// lateral step.
pub fn veils(cloud: &Cloud, k: &Intrinsics, depth_m: &[f32]) -> Vec<bool> {
    let (w, h) = (k.width as i64, k.height as i64);
    let s = cloud.stride.max(1) as i64;
    let z = |u: i64, v: i64| -> Option<f32> {
        if u < 0 || v < 0 || u >= w || v >= h {
            return None;
        }
        let z = depth_m[(v * w + u) as usize];
        (z.is_finite() && z > 0.0).then_some(z)
    };
    let f = k.fx.min(k.fy) as f32;
    cloud
        .pixels
        .iter()
        .map(|&(u, v)| {
            let (u, v) = (u as i64, v as i64);
            let Some(c) = z(u, v) else { return false };
            let limit = EDGE_ON * c * s as f32 / f;
            let ramp = |a: Option<f32>, b: Option<f32>| match (a, b) {
                (Some(a), Some(b)) => {
                    let (before, after) = (c - a, b - c);
                    before.abs() > limit && after.abs() > limit && before.signum() == after.signum()
                }
                _ => false,
            };
            ramp(z(u - s, v), z(u + s, v)) || ramp(z(u, v - s), z(u, v + s))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points without their pixels: the noise is the residuals' spread.
    fn cloud_of(points: &[[f32; 3]]) -> Cloud {
        Cloud {
            points: points.to_vec(),
            ..Default::default()
        }
    }

    fn flat_plane() -> Plane {
        Plane {
            normal: [0.0, 0.0, 1.0],
            d: 0.0,
        }
    }

    /// A table 1 m square whose height bends by 1.2 cm towards +x, with a 5 cm box on it.
    fn bent_table() -> Vec<[f32; 3]> {
        let mut pts = Vec::new();
        for i in 0..100 {
            for j in 0..100 {
                let (x, y) = (i as f32 * 0.01, -0.5 + j as f32 * 0.01);
                pts.push([x, y, 0.012 * x * x]);
            }
        }
        for i in 0..10 {
            for j in 0..10 {
                for k in 1..10 {
                    pts.push([
                        0.5 + i as f32 * 0.005,
                        j as f32 * 0.005,
                        0.003 + k as f32 * 0.005,
                    ]);
                }
            }
        }
        pts
    }

    #[test]
    fn a_bent_table_is_cut_where_a_plane_would_keep_it() {
        let pts = bent_table();
        let eye = [0.0, 0.0, 0.6];
        let g = Ground::fit(&cloud_of(&pts), flat_plane(), eye);
        // The plane keeps the far end of the table (up to 1.2 cm high) as standing on it.
        let by_plane = pts
            .iter()
            .filter(|p| p[2] > super::super::TABLE_CUT)
            .count();
        assert!(by_plane > 2000, "{by_plane}");
        // The corrected table keeps only the box.
        let above = indices(&g.levels(&pts), |_, l| l.stands());
        let table_kept = above.iter().filter(|i| **i < 10_000).count();
        assert!(table_kept < 50, "table points kept: {table_kept}");
        assert!(above.len() - table_kept > 700, "{}", above.len());
        assert!((g.correction(&[0.9, 0.0, 0.0]) - 0.012 * 0.81).abs() < 1e-3);
    }

    #[test]
    fn the_cut_follows_the_noise_measured_at_each_range() {
        // A flat table whose noise grows with range: 1 mm near, 4 mm far.
        let mut pts = Vec::new();
        let mut state = 12345u64;
        let mut gauss = || {
            // Box-Muller from a small LCG: deterministic noise.
            let mut u = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64).max(1e-12)
            };
            let (a, b) = (u(), u());
            ((-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()) as f32
        };
        for i in 0..150 {
            for j in 0..60 {
                let x = 0.2 + i as f32 * 0.006;
                let sigma = if x < 0.6 { 0.001 } else { 0.004 };
                pts.push([x, -0.3 + j as f32 * 0.01, sigma * gauss()]);
            }
        }
        let g = Ground::fit(&cloud_of(&pts), flat_plane(), [0.0, 0.0, 0.0]);
        let near = g.noise_at(0.35);
        let far = g.noise_at(0.95);
        assert!((0.0007..0.0014).contains(&near), "near {near}");
        assert!((0.003..0.0055).contains(&far), "far {far}");
        assert_eq!(g.cut(&[0.35, 0.0, 0.0]), super::super::TABLE_CUT);
        assert!(g.cut(&[0.95, 0.0, 0.0]) > 0.009);
    }

    /// A table 1 m x 0.6 m bending `wave` metres up and down every 40 cm, with 1 mm of white
    /// noise, seen from 10 m (one band of range); a point per pixel, 1 cm apart.
    fn wavy(wave: f32) -> Cloud {
        let mut state = 99u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f32 / (1u64 << 53) as f32
        };
        let mut cloud = Cloud {
            stride: 1,
            focal: 1000.0,
            ..Default::default()
        };
        for i in 0..100u32 {
            for j in 0..60u32 {
                let x = i as f32 * 0.01;
                // Uniform noise of 1 mm standard deviation.
                let noise = (uniform() - 0.5) * 0.001 * 12f32.sqrt();
                let bend = wave * (std::f32::consts::TAU * x / 0.4).sin();
                cloud.points.push([x, -0.3 + j as f32 * 0.01, bend + noise]);
                cloud.pixels.push((i, j));
            }
        }
        cloud
    }

    #[test]
    fn a_wavy_table_is_not_taken_for_noise() {
        let eye = [0.5, 0.0, 10.0];
        let flat = Ground::fit(&wavy(0.0), flat_plane(), eye).noise_at(10.0);
        let bent = Ground::fit(&wavy(0.005), flat_plane(), eye).noise_at(10.0);
        assert!((0.0008..0.0013).contains(&flat), "flat {flat}");
        assert!((bent - flat).abs() < 0.0005, "flat {flat}, wavy {bent}");
    }

    #[test]
    fn few_table_points_leave_the_plane_as_it_is() {
        let pts = vec![[0.0, 0.0, 0.0]; 10];
        let g = Ground::fit(&cloud_of(&pts), flat_plane(), [0.0; 3]);
        assert_eq!(g.coefficients, [0.0; 6]);
        assert!(g.noise.is_empty());
        assert_eq!(g.cut(&pts[0]), super::super::TABLE_CUT);
    }

    #[test]
    fn flying_pixels_between_a_box_and_the_table_are_found() {
        // A row of depths: table at 1 m, a box at 0.8 m, and two readings between them at its
        // edge.
        let k = Intrinsics {
            width: 12,
            height: 1,
            fx: 600.0,
            fy: 600.0,
            cx: 6.0,
            cy: 0.5,
            distortion_model: String::new(),
            d: vec![],
            frame_id: String::new(),
        };
        let depth = vec![1.0, 1.0, 1.0, 1.0, 0.93, 0.86, 0.8, 0.8, 0.8, 0.8, 1.0, 1.0];
        let cloud = Cloud {
            points: vec![[0.0; 3]; 12],
            pixels: (0..12).map(|u| (u, 0)).collect(),
            stride: 1,
            ..Default::default()
        };
        let v = veils(&cloud, &k, &depth);
        let flying: Vec<usize> = (0..12).filter(|i| v[*i]).collect();
        // The two ramp readings; the clean step on the right has none.
        assert_eq!(flying, vec![4, 5]);
    }
}
