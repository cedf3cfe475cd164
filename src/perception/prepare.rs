//! The model's input contract, applied identically by the dataset writer, training and the Rust
//! runner (`docs/model.md`):
//!
//! 1. **centre**: subtract the centre `(mean x, mean y, (min z + max z) / 2)` of the object cloud in
//!    the base frame (z up), so the cloud sits at x = y = 0;
//! 2. **scale**: divide by the largest absolute coordinate, so the cloud fits in [-1, 1]^3;
//! 3. **sample** [`POINTS`] points: a random subset without replacement when there are more,
//!    every point plus random repeats (each jittered by 0.002 in normalised units) when fewer;
//! 4. **order** the points canonically: by the Morton (Z-order) code of their coordinates
//!    quantised to 10 bits each over [-1, 1], ties broken by x, then y, then z.
//!
//! Output point i of every per-point head refers to input point i of this order.
//!
//! A model that also takes the segment's metric geometry (the normalisation hides it) gets
//! [`geometry`] of the same prepared points.

use nalgebra::Vector3;
use rand::{Rng, seq::index::sample};
use rand_distr::{Distribution, Normal};

use super::{PerceptionError, cloud::Plane};

/// Points per network input.
pub const POINTS: usize = 1024;

/// A cloud in the model's normalised frame, with the transform back to metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// Normalised points in canonical order.
    pub points: Vec<[f32; 3]>,
    /// For each point, the index of the source point it came from.
    pub source: Vec<usize>,
    pub centre: [f32; 3],
    pub scale: f32,
}

impl Prepared {
    /// A normalised point back in metres (base frame).
    pub fn to_metres(&self, p: [f32; 3]) -> [f32; 3] {
        [
            p[0] * self.scale + self.centre[0],
            p[1] * self.scale + self.centre[1],
            p[2] * self.scale + self.centre[2],
        ]
    }
}

/// Centre and scale of a cloud per the contract; `None` for an empty or non-finite cloud.
pub fn centre_and_scale(points: &[[f32; 3]]) -> Option<([f32; 3], f32)> {
    if points.is_empty() || points.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p[0] as f64).sum::<f64>() / n;
    let my = points.iter().map(|p| p[1] as f64).sum::<f64>() / n;
    let (zmin, zmax) = points
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[2]), b.max(p[2])));
    let c = [mx as f32, my as f32, (zmin + zmax) / 2.0];
    let scale = points
        .iter()
        .flat_map(|p| {
            [
                (p[0] - c[0]).abs(),
                (p[1] - c[1]).abs(),
                (p[2] - c[2]).abs(),
            ]
        })
        .fold(0.0f32, f32::max)
        .max(1e-6);
    Some((c, scale))
}

fn spread(v: u32) -> u64 {
    // Spreads 10 bits so that two zero bits follow each.
    let mut x = (v & 0x3ff) as u64;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

/// The Morton code of a normalised point.
pub fn morton(p: [f32; 3]) -> u64 {
    let q = |v: f32| (((v.clamp(-1.0, 1.0) + 1.0) / 2.0) * 1023.0).round() as u32;
    spread(q(p[0])) | (spread(q(p[1])) << 1) | (spread(q(p[2])) << 2)
}

/// Sorts points (with their source indices) into the canonical order.
pub fn canonical_order(points: &mut [([f32; 3], usize)]) {
    points.sort_by(|a, b| {
        morton(a.0)
            .cmp(&morton(b.0))
            .then(a.0[0].total_cmp(&b.0[0]))
            .then(a.0[1].total_cmp(&b.0[1]))
            .then(a.0[2].total_cmp(&b.0[2]))
    });
}

/// Applies the whole contract to an object cloud (metres, base frame). Errors on an empty cloud
/// or one with non-finite points.
pub fn prepare(points: &[[f32; 3]], rng: &mut impl Rng) -> Result<Prepared, PerceptionError> {
    let (centre, scale) = centre_and_scale(points).ok_or(if points.is_empty() {
        PerceptionError::EmptyCloud
    } else {
        PerceptionError::NonFiniteCloud
    })?;
    let norm = |p: &[f32; 3]| {
        [
            (p[0] - centre[0]) / scale,
            (p[1] - centre[1]) / scale,
            (p[2] - centre[2]) / scale,
        ]
    };
    let mut chosen: Vec<([f32; 3], usize)> = if points.len() >= POINTS {
        sample(rng, points.len(), POINTS)
            .into_iter()
            .map(|i| (norm(&points[i]), i))
            .collect()
    } else {
        let jitter = Normal::new(0.0f32, 0.002).expect("positive sigma");
        let mut v: Vec<([f32; 3], usize)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (norm(p), i))
            .collect();
        while v.len() < POINTS {
            let i = rng.random_range(0..points.len());
            let p = norm(&points[i]);
            let j = [jitter.sample(rng), jitter.sample(rng), jitter.sample(rng)];
            v.push((
                [
                    (p[0] + j[0]).clamp(-1.0, 1.0),
                    (p[1] + j[1]).clamp(-1.0, 1.0),
                    (p[2] + j[2]).clamp(-1.0, 1.0),
                ],
                i,
            ));
        }
        v
    };
    canonical_order(&mut chosen);
    Ok(Prepared {
        points: chosen.iter().map(|c| c.0).collect(),
        source: chosen.iter().map(|c| c.1).collect(),
        centre,
        scale,
    })
}

/// The segment geometry a geometry model takes beside its points, in this order (`docs/model.md`;
/// the ONNX metadata's `graspcaps.geometry` names them).
pub const GEOMETRY: [&str; 6] = [
    "top_m",
    "bottom_m",
    "height_m",
    "spread_major_m",
    "spread_minor_m",
    "log_scale",
];

/// The metric geometry of a prepared cloud's points (back in metres): with the height
/// `h = n . p - d` above the table plane (`None`: the base frame's z = 0, the simulator's table)
/// and `q = p - h n` the point moved onto the plane, the highest and lowest height, their
/// difference, the square roots of the two largest eigenvalues of the covariance of `q` (the
/// spreads along the table), and the log of the largest absolute coordinate after centring the
/// points per the contract. In float64, as `models/training/net.py`'s `segment_geometry`.
pub fn geometry(prep: &Prepared, table: Option<&Plane>) -> [f32; 6] {
    let (normal, d) = table.map_or((Vector3::z(), 0.0), |t| {
        (
            Vector3::new(t.normal[0] as f64, t.normal[1] as f64, t.normal[2] as f64),
            t.d as f64,
        )
    });
    let metres: Vec<Vector3<f64>> = prep
        .points
        .iter()
        .map(|p| Vector3::from_fn(|i, _| p[i] as f64 * prep.scale as f64 + prep.centre[i] as f64))
        .collect();
    let n = metres.len().max(1) as f64;
    let heights: Vec<f64> = metres.iter().map(|p| normal.dot(p) - d).collect();
    let on_plane: Vec<Vector3<f64>> = metres
        .iter()
        .zip(&heights)
        .map(|(p, h)| p - normal * *h)
        .collect();
    let cov = super::cloud::scatter(&on_plane).1 / n;
    let mut ev: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    let (top, bottom) = heights
        .iter()
        .fold((f64::MIN, f64::MAX), |(a, b), h| (a.max(*h), b.min(*h)));
    let (zlo, zhi) = metres
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.z), b.max(p.z)));
    let mean = metres.iter().sum::<Vector3<f64>>() / n;
    let centre = Vector3::new(mean.x, mean.y, (zlo + zhi) / 2.0);
    let scale = metres
        .iter()
        .map(|p| (p - centre).abs().max())
        .fold(0.0, f64::max);
    [
        top,
        bottom,
        top - bottom,
        ev[2].max(0.0).sqrt(),
        ev[1].max(0.0).sqrt(),
        scale.max(1e-9).ln(),
    ]
    .map(|v| v as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn cloud(n: usize) -> Vec<[f32; 3]> {
        (0..n)
            .map(|i| {
                let t = i as f32 / n as f32;
                [
                    0.5 + 0.04 * (t * 40.0).sin(),
                    -0.1 + 0.03 * (t * 31.0).cos(),
                    0.02 + 0.1 * t,
                ]
            })
            .collect()
    }

    #[test]
    fn geometry_measures_the_segment_above_the_table_in_metres() {
        // A 10 x 4 cm slab from 2 to 10 cm above the table, on a grid.
        let mut slab = Vec::new();
        for i in 0..=20 {
            for j in 0..=8 {
                for k in 0..=8 {
                    slab.push([
                        0.3 + 0.005 * i as f32,
                        -0.1 + 0.005 * j as f32,
                        0.02 + 0.01 * k as f32,
                    ]);
                }
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let p = prepare(&slab, &mut rng).unwrap();
        let g = geometry(&p, None);
        let close = |a: f32, b: f32, tol: f32| (a - b).abs() <= tol;
        assert!(
            close(g[0], 0.10, 1e-5) && close(g[1], 0.02, 1e-5) && close(g[2], 0.08, 1e-5),
            "{g:?}"
        );
        // Spreads of a uniform grid: about length / sqrt(12).
        assert!(
            close(g[3], 0.1 / 12f32.sqrt(), 0.003) && close(g[4], 0.04 / 12f32.sqrt(), 0.003),
            "{g:?}"
        );
        assert!(
            close(g[5], p.scale.ln(), 0.01),
            "{g:?} against scale {}",
            p.scale
        );
        // The same slab on a table 0.7 m up: the heights are above the table, not the base.
        let raised: Vec<[f32; 3]> = slab.iter().map(|q| [q[0], q[1], q[2] + 0.7]).collect();
        let p = prepare(&raised, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let table = Plane {
            normal: [0.0, 0.0, 1.0],
            d: 0.7,
        };
        let h = geometry(&p, Some(&table));
        for (a, b) in h.iter().zip(&g) {
            assert!(close(*a, *b, 1e-4), "{h:?} against {g:?}");
        }
        assert!(close(geometry(&p, None)[1], 0.72, 1e-4));
    }

    #[test]
    fn normalised_into_the_unit_cube_centred_at_xy_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [3000, 1024, 300, 1] {
            let p = prepare(&cloud(n), &mut rng).unwrap();
            assert_eq!(p.points.len(), POINTS);
            assert!(p.points.iter().flatten().all(|v| (-1.0..=1.0).contains(v)));
            let max = p
                .points
                .iter()
                .flatten()
                .fold(0.0f32, |m, v| m.max(v.abs()));
            if n > 1 {
                assert!(max > 0.99, "scaled to touch the cube: {max}");
            }
            // Back to metres lands on the source point (up to jitter for repeats).
            let back = p.to_metres(p.points[0]);
            let src = cloud(n)[p.source[0]];
            assert!(
                back.iter()
                    .zip(src)
                    .all(|(a, b)| (a - b).abs() < 0.01 * p.scale + 1e-5)
            );
        }
    }

    #[test]
    fn order_is_canonical_whatever_the_input_order() {
        let c = cloud(1024);
        let mut rev = c.clone();
        rev.reverse();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let a = prepare(&c, &mut rng).unwrap();
        let b = prepare(&rev, &mut rng).unwrap();
        assert_eq!(a.points, b.points);
        assert!(a.points.windows(2).all(|w| morton(w[0]) <= morton(w[1])));
        assert_eq!(morton([-1.0, -1.0, -1.0]), 0);
        assert_eq!(morton([1.0, 1.0, 1.0]), (1u64 << 30) - 1);
        assert_eq!(morton([1.0, -1.0, -1.0]), spread(1023));
    }

    #[test]
    fn empty_and_nan_clouds_are_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let e = prepare(&[], &mut rng).unwrap_err();
        assert_eq!(e, PerceptionError::EmptyCloud);
        assert!(e.to_string().contains("empty"));
        let e = prepare(&[[f32::NAN, 0.0, 0.0]], &mut rng).unwrap_err();
        assert!(e.to_string().contains("NaN"), "{e}");
    }
}
