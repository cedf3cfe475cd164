//! Statistics every layer may use: success counts with their 95% Wilson score intervals
//! ([`Rate`]) and the exact McNemar test of paired outcomes. Pure functions of counts.

use serde::Serialize;

/// A success count with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    pub successes: u32,
    pub attempts: u32,
    /// Successes / attempts; `None` with no attempts.
    pub rate: Option<f64>,
    /// 95% Wilson score interval.
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// z for a two-sided 95% interval.
pub const Z95: f64 = 1.959963984540054;

/// The Wilson score interval for `k` successes in `n` trials.
pub fn wilson(k: u32, n: u32, z: f64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// The exact two-sided McNemar test of paired outcomes: the p-value of `b` pairs where only the
/// first succeeded against `c` where only the second did, under equal success rates (the
/// discordant pairs binomial with p = 1/2).
pub fn mcnemar(b: u32, c: u32) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let ln_all = n as f64 * std::f64::consts::LN_2;
    let (mut ln_choose, mut tail) = (0.0f64, 0.0f64);
    for i in 0..=b.min(c) {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_choose - ln_all).exp();
    }
    (2.0 * tail).min(1.0)
}

impl Rate {
    pub fn of(successes: u32, attempts: u32) -> Self {
        let ci = wilson(successes, attempts, Z95);
        Rate {
            successes,
            attempts,
            rate: (attempts > 0).then(|| successes as f64 / attempts as f64),
            low: ci.map(|c| c.0),
            high: ci.map(|c| c.1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_binomial_tail() {
        assert_eq!(mcnemar(0, 0), 1.0);
        assert!((mcnemar(5, 0) - 0.0625).abs() < 1e-12);
        // 1 against 9: 2 x (1 + 10) / 1024.
        assert!((mcnemar(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar(9, 1) - mcnemar(1, 9)).abs() < 1e-12);
        assert_eq!(mcnemar(4, 4), 1.0);
        // Large counts stay finite and in range.
        let p = mcnemar(400, 520);
        assert!(p > 0.0 && p < 0.001, "{p}");
    }

    #[test]
    fn wilson_matches_known_values() {
        // Reference values (Wilson 1927; e.g. statsmodels proportion_confint(method="wilson")).
        let (lo, hi) = wilson(81, 263, Z95).unwrap();
        assert!(
            (lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 10, Z95).unwrap();
        assert!(lo.abs() < 1e-12 && (hi - 0.2775).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = wilson(10, 10, Z95).unwrap();
        assert!(
            (lo - 0.7225).abs() < 5e-4 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(5, 10, Z95).unwrap();
        assert!((lo - 0.2366).abs() < 5e-4 && (hi - 0.7634).abs() < 5e-4);
        assert_eq!(wilson(0, 0, Z95), None);
    }
}
