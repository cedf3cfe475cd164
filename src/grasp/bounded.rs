//! The best few of many items whose value is costly but bounded above by something cheap: the
//! grasps a planner or the model's selection would take, weighing (a linear program,
//! [`super::wrench`]) and ranking (a dozen more judgements, [`super::planner::robustness`]) only
//! those that could still be among them. The answer is the one a full evaluation gives, the
//! order included.

use rayon::prelude::*;

/// The `k` items of greatest value, greatest first, ties in index order: the first `k` of a
/// stable sort of all of them by value, greatest first. `bounds[i]` must be at least item `i`'s
/// value; `value(i)` is the value and what goes with it, `None` for an item left out (as if it
/// were not there). Values are computed in order of bound, greatest first, `chunk` at a time
/// (on all cores when `chunk` > 1), until the `k`-th greatest found exceeds every bound left.
pub fn top_k<T: Send>(
    bounds: &[f32],
    k: usize,
    chunk: usize,
    value: impl Fn(usize) -> Option<(f32, T)> + Sync,
) -> Vec<(usize, f32, T)> {
    let mut order: Vec<usize> = (0..bounds.len()).collect();
    order.sort_by(|a, b| bounds[*b].total_cmp(&bounds[*a]));
    let mut found: Vec<(usize, f32, T)> = Vec::new();
    if k == 0 {
        return found;
    }
    let chunk = chunk.max(1);
    let mut next = 0;
    while next < order.len() {
        // Every item left is bounded by the first of them: stop once the k-th found beats it
        // (strictly: an item left with an equal value and a lower index would come first).
        if found.len() >= k && found[k - 1].1 > bounds[order[next]] {
            break;
        }
        let take = &order[next..(next + chunk).min(order.len())];
        let got: Vec<(usize, f32, T)> = if take.len() > 1 {
            take.par_iter()
                .filter_map(|i| value(*i).map(|(v, t)| (*i, v, t)))
                .collect()
        } else {
            take.iter()
                .filter_map(|i| value(*i).map(|(v, t)| (*i, v, t)))
                .collect()
        };
        next += take.len();
        found.extend(got);
        found.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    }
    found.truncate(k);
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// The full evaluation [`top_k`] stands for.
    fn full(values: &[Option<f32>], k: usize) -> Vec<(usize, f32)> {
        let mut all: Vec<(usize, f32)> = values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| (i, v)))
            .collect();
        all.sort_by(|a, b| b.1.total_cmp(&a.1));
        all.truncate(k);
        all
    }

    #[test]
    fn gives_the_full_evaluations_answer_in_its_order() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..400 {
            let n = rng.random_range(0..40);
            // Coarse values so that ties are common, some items left out, bounds at or above.
            let values: Vec<Option<f32>> = (0..n)
                .map(|_| (rng.random::<f32>() > 0.2).then(|| rng.random_range(0..6) as f32 * 0.5))
                .collect();
            let bounds: Vec<f32> = values
                .iter()
                .map(|v| v.unwrap_or(1.0) + rng.random_range(0..3) as f32 * 0.5)
                .collect();
            let k = rng.random_range(0..5);
            let chunk = 1 + case % 4;
            let got: Vec<(usize, f32)> = top_k(&bounds, k, chunk, |i| values[i].map(|v| (v, ())))
                .into_iter()
                .map(|(i, v, _)| (i, v))
                .collect();
            assert_eq!(got, full(&values, k), "case {case}");
        }
    }

    #[test]
    fn skips_items_whose_bound_cannot_win() {
        // One clear winner: with tight bounds, only it and the next are evaluated.
        let values = [0.1f32, 0.9, 0.2, 0.3, 0.15];
        let bounds = [0.12f32, 0.95, 0.25, 0.4, 0.2];
        let calls = AtomicUsize::new(0);
        let got = top_k(&bounds, 1, 1, |i| {
            calls.fetch_add(1, Ordering::Relaxed);
            Some((values[i], ()))
        });
        assert_eq!(got[0].0, 1);
        assert_eq!(calls.load(Ordering::Relaxed), 1);
        // A bound equal to the best value is evaluated: it could tie and come first.
        let bounds = [0.9f32, 0.95, 0.25, 0.4, 0.2];
        let calls = AtomicUsize::new(0);
        let values = [0.9f32, 0.9, 0.2, 0.3, 0.15];
        let got = top_k(&bounds, 1, 1, |i| {
            calls.fetch_add(1, Ordering::Relaxed);
            Some((values[i], ()))
        });
        assert_eq!(got[0].0, 0);
        assert_eq!(calls.load(Ordering::Relaxed), 2);
    }
}
