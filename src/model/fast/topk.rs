//! [`SelectTopk`]: the DGCNN's k-NN takes, for every point, the k largest of its row of k-NN
//! scores; tract's own `TopK` sorts every whole row through indexed array access. This one
//! thresholds each contiguous `f32` row ([`select`]) and sorts only the few it keeps (none when
//! only an order-blind max reads them, [`unsort_topk_before_max`]). Ties keep ONNX's order (the
//! lower index first).

use super::GatherMax;
use tract_linalg::multithread::par_chunks_mut;
use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
};

/// `TopK` along the last axis of an `f32` tensor, with a constant `k`.
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct SelectTopk {
    pub k: usize,
    pub largest: bool,
    /// Whether each row's k come best first (ONNX's `sorted`). When only an order-blind max
    /// reads the indices and nothing reads the values ([`unsort_topk_before_max`]), they come
    /// in no particular order, and the values output is left zero.
    pub sorted: bool,
}

/// Leaves in `best` (reused scratch) the `k` largest (or smallest) of `row`, best first, ties
/// by lower index. Each entry packs a rank in its high 32 bits and the index in its low 32
/// (`entry as u32`), so that plain integer order is the wanted order. Values compare as
/// `f32::total_cmp` does, so NaNs have a place in the order (as in a sort by it).
///
/// One pass keeps the values that reach a threshold at least k values reach, so it loses none
/// of the best k; those few are then selected and, when `sorted`, sorted. The threshold comes
/// from a guess of where the best values are:
/// - `guess`: indices that probably hold them (for a k-NN row, the previous row's neighbours:
///   neighbouring points in the canonical order share most of theirs). The worst of the first
///   k is the threshold, when they are k distinct indices of the row.
/// - otherwise `hint`, where in the row the best values probably are (for a k-NN row, the point
///   itself: the canonical order keeps neighbours close in index). The k-th best of the 2k
///   values around it is the threshold.
///
/// Any guess and hint give the same answer; a good one keeps the kept set small. Unsorted, the
/// set is the same and only its order is unspecified.
pub fn select(
    row: &[f32],
    k: usize,
    largest: bool,
    sorted: bool,
    hint: usize,
    guess: &[u32],
    best: &mut Vec<u64>,
) {
    best.clear();
    let n = row.len();
    let k = k.min(n);
    if k == 0 {
        return;
    }
    // Signed keys that order as wanted: `order_key`, reversed (bitwise not) for the largest.
    let flip = if largest { -1 } else { 0 };
    let guessed = guess
        .get(..k)
        .filter(|g| g.iter().all(|&j| (j as usize) < n))
        .map(|g| g.iter().map(|&j| key(row[j as usize], flip)).max());
    if let Some(Some(threshold)) = guessed {
        keep_reaching(row, flip, threshold, best);
    }
    // Fewer than k kept: the guess repeated an index. Fall back on the window.
    if best.len() < k {
        let window = (2 * k).min(n);
        let start = hint.saturating_sub(k).min(n - window);
        best.clear();
        best.extend((start..start + window).map(|j| pack(key(row[j], flip), j)));
        best.select_nth_unstable(k - 1);
        let threshold = unpack_key(best[k - 1]);
        best.clear();
        keep_reaching(row, flip, threshold, best);
    }
    if best.len() > k {
        best.select_nth_unstable(k - 1);
        best.truncate(k);
    }
    if sorted {
        best.sort_unstable();
    }
}

/// `v`'s key: `order_key`, bitwise negated when `flip` is -1 (which reverses the order).
fn key(v: f32, flip: i32) -> i32 {
    order_key(v) ^ flip
}

/// A key and an index in one integer that orders by key, then index.
fn pack(key: i32, j: usize) -> u64 {
    (u64::from((key as u32) ^ 0x8000_0000) << 32) | j as u64
}

fn unpack_key(entry: u64) -> i32 {
    (((entry >> 32) as u32) ^ 0x8000_0000) as i32
}

/// Pushes onto `best` every value of `row` whose key is at most `threshold`, packed, in index
/// order: a bit mask per 64 values, then its set bits.
fn keep_reaching(row: &[f32], flip: i32, threshold: i32, best: &mut Vec<u64>) {
    for (b, block) in row.chunks(64).enumerate() {
        let mut bits = reaching_bits(block, flip, threshold);
        while bits != 0 {
            let j = b * 64 + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            best.push(pack(key(row[j], flip), j));
        }
    }
}

/// Bit `i` set where the key of `block[i]` is at most `threshold`; `block` holds at most 64.
/// Four values at a time with SSE2 (every x86_64 has it), the rest one by one.
fn reaching_bits(block: &[f32], flip: i32, threshold: i32) -> u64 {
    debug_assert!(block.len() <= 64);
    let mut bits = 0u64;
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        let quads = block.chunks_exact(4);
        // SAFETY: SSE2 is part of the x86_64 baseline, and each load reads the 4 f32 of `q`.
        unsafe {
            let t = _mm_set1_epi32(threshold);
            let f = _mm_set1_epi32(flip);
            let low = _mm_set1_epi32(0x7fff_ffff);
            for q in quads {
                let v = _mm_loadu_si128(q.as_ptr().cast());
                // order_key: flip the magnitude bits of negative values; then `flip`.
                let keys = _mm_xor_si128(
                    _mm_xor_si128(v, _mm_and_si128(_mm_srai_epi32(v, 31), low)),
                    f,
                );
                let over = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpgt_epi32(keys, t))) as u64;
                bits |= (!over & 0xf) << done;
                done += 4;
            }
        }
    }
    for (i, &v) in block.iter().enumerate().skip(done) {
        bits |= u64::from(key(v, flip) <= threshold) << i;
    }
    bits
}

/// An integer that orders as `f32::total_cmp` orders the floats (the transform `total_cmp`
/// itself uses).
fn order_key(v: f32) -> i32 {
    let bits = v.to_bits() as i32;
    bits ^ (((bits >> 31) as u32) >> 1) as i32
}

impl Op for SelectTopk {
    fn name(&self) -> StaticName {
        "SelectTopk".into()
    }
    op_as_typed_op!();
}

impl EvalOp for SelectTopk {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let x = &inputs[0];
        let shape: TVec<usize> = x.shape().into();
        let n = *shape
            .last()
            .ok_or_else(|| anyhow::anyhow!("TopK of a scalar"))?;
        let plain = x.try_as_plain_ram()?;
        let data: &[f32] = plain.as_slice()?;
        let k = self.k.min(n);
        let rows = data.len().checked_div(n).unwrap_or(0);
        let mut indices = vec![0i64; rows * k];
        if k > 0 {
            // Runs of whole rows on the plan's executor (tract's pool), each writing its own rows
            // of indices; short work runs inline.
            par_chunks_mut(&mut indices, k, data.len(), |first, idxs| {
                let mut best = Vec::with_capacity(4 * k);
                let mut guess: Vec<u32> = Vec::with_capacity(k);
                for (r, out) in idxs.chunks_exact_mut(k).enumerate() {
                    let row = first + r;
                    // Square distance matrices: row r's best are near column r, and mostly
                    // those of row r - 1 (unless that row is another matrix's).
                    if row % n == 0 {
                        guess.clear();
                    }
                    let row_data = &data[row * n..(row + 1) * n];
                    select(
                        row_data,
                        k,
                        self.largest,
                        self.sorted,
                        row % n,
                        &guess,
                        &mut best,
                    );
                    guess.clear();
                    guess.extend(best.iter().map(|e| *e as u32));
                    for (o, &j) in out.iter_mut().zip(&guess) {
                        *o = i64::from(j);
                    }
                }
                Ok(())
            })?;
        }
        let mut out_shape = shape.clone();
        *out_shape.last_mut().expect("rank checked") = k;
        let values = if self.sorted {
            let values: Vec<f32> = indices
                .chunks_exact(k.max(1))
                .enumerate()
                .flat_map(|(row, idxs)| idxs.iter().map(move |&i| data[row * n + i as usize]))
                .collect();
            tract_ndarray::ArrayD::from_shape_vec(&*out_shape, values)?.into_tensor()
        } else {
            Tensor::zero::<f32>(&out_shape)?
        };
        let indices = tract_ndarray::ArrayD::from_shape_vec(&*out_shape, indices)?.into_tensor();
        Ok(tvec!(values.into_tvalue(), indices.into_tvalue()))
    }
}

impl TypedOp for SelectTopk {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let mut values = inputs[0].without_value();
        let rank = values.rank();
        values.shape.set(rank - 1, self.k.to_dim());
        let mut indices = values.clone();
        indices.datum_type = i64::datum_type();
        Ok(tvec!(values, indices))
    }
    tract_onnx::tract_core::as_op!();
}

/// Whether the values at `outlet` reach only the indices input of a [`GatherMax`] whose runs
/// are `k` long, through ops that keep the row-major order of the elements and do not vary
/// along the runs: reshapes, and adding, while the last axis is still the run of k, a tensor
/// whose last axis has length 1 (the DGCNN's per-cloud row offsets). Then a permutation within each run of `k` is a permutation within
/// one max, which does not change it.
fn only_a_max_reads(model: &TypedModel, outlet: OutletId, k: usize) -> TractResult<bool> {
    let successors = model.outlet_successors(outlet);
    let [inlet] = successors else {
        return Ok(false);
    };
    if model.outputs.contains(&outlet) {
        return Ok(false);
    }
    let node = model.node(inlet.node);
    if let Some(g) = node.op_as::<GatherMax>() {
        return Ok(inlet.slot == 1 && g.k == k);
    }
    let keeps_order = super::keeps_element_order(node);
    let flat_along_k = super::adds_along_runs(model, node, inlet.slot, k)?;
    if !(keeps_order || flat_along_k) || node.outputs.len() != 1 {
        return Ok(false);
    }
    only_a_max_reads(model, OutletId::new(node.id, 0), k)
}

/// Lets a [`SelectTopk`] skip sorting when its values go unread and only an order-blind max
/// reads its indices (`only_a_max_reads`).
pub fn unsort_topk_before_max(model: &mut TypedModel) -> TractResult<usize> {
    let mut unsorted = 0;
    for id in 0..model.nodes().len() {
        let Some(topk) = model.nodes()[id].op_as::<SelectTopk>() else {
            continue;
        };
        let k = topk.k;
        let values = OutletId::new(id, 0);
        if model.outlet_successors(values).is_empty()
            && !model.outputs.contains(&values)
            && !model.outputs.contains(&OutletId::new(id, 1))
            && only_a_max_reads(model, OutletId::new(id, 1), k)?
            && let Some(op) = model.node_mut(id).op_as_mut::<SelectTopk>()
        {
            op.sorted = false;
            unsorted += 1;
        }
    }
    Ok(unsorted)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fast::into_optimized;
    use tract_onnx::tract_core::ops::{
        array::{Gather, Topk},
        change_axes::AxisOp,
        nn::{Reduce, Reducer},
    };

    /// The reference: a stable sort of the whole row.
    fn by_sorting(row: &[f32], k: usize, largest: bool) -> Vec<u32> {
        let mut idx: Vec<u32> = (0..row.len() as u32).collect();
        idx.sort_by(|a, b| {
            let (x, y) = (row[*a as usize], row[*b as usize]);
            if largest {
                y.total_cmp(&x)
            } else {
                x.total_cmp(&y)
            }
        });
        idx.truncate(k);
        idx
    }

    #[test]
    fn selection_equals_a_full_sort_with_ties_by_index() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // Few distinct values, so ties are common.
            ((state >> 33) % 50) as f32 - 25.0
        };
        let mut best = Vec::new();
        for n in [1usize, 5, 20, 21, 100, 256, 1024] {
            let mut row: Vec<f32> = (0..n).map(|_| next()).collect();
            if n > 20 {
                // NaNs and signed zeros take their places in the total order.
                row[3] = f32::NAN;
                row[7] = -f32::NAN;
                row[9] = -0.0;
                row[10] = 0.0;
            }
            for k in [0usize, 1, 3, 20, n, n + 5] {
                for largest in [true, false] {
                    let want = by_sorting(&row, k.min(n), largest);
                    let kk = k.min(n) as u32;
                    let n32 = n as u32;
                    // No guess; the answer itself; the worst indices; one index repeated;
                    // one out of the row; too few.
                    let mut worst = by_sorting(&row, n, largest);
                    worst.reverse();
                    let guesses: [Vec<u32>; 6] = [
                        vec![],
                        want.clone(),
                        worst,
                        vec![0; k],
                        (0..kk).map(|j| if j == 0 { n32 } else { j }).collect(),
                        want.iter().copied().take(k.saturating_sub(1)).collect(),
                    ];
                    for hint in [0, n / 2, n - 1, n + 3] {
                        for (g, guess) in guesses.iter().enumerate() {
                            let case =
                                format!("n {n} k {k} largest {largest} hint {hint} guess {g}");
                            select(&row, k, largest, true, hint, guess, &mut best);
                            let idx: Vec<u32> = best.iter().map(|e| *e as u32).collect();
                            assert_eq!(idx, want, "{case}");
                            // Unsorted: the same set, in some order.
                            select(&row, k, largest, false, hint, guess, &mut best);
                            let mut idx: Vec<u32> = best.iter().map(|e| *e as u32).collect();
                            let mut want = want.clone();
                            idx.sort_unstable();
                            want.sort_unstable();
                            assert_eq!(idx, want, "unsorted: {case}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn order_keys_order_as_total_cmp() {
        let values = [
            f32::NEG_INFINITY,
            -f32::NAN,
            -3.5,
            -f32::MIN_POSITIVE,
            -0.0,
            0.0,
            1e-40,
            2.0,
            f32::MAX,
            f32::INFINITY,
            f32::NAN,
        ];
        for a in values {
            for b in values {
                assert_eq!(order_key(a).cmp(&order_key(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
    }

    /// x [3, 6] -> TopK(k = 2) -> indices plus a row offset -> flattened -> gather of the rows
    /// of `data` [18, 2] -> [3, 2, 2] -> max over the k axis; with `values_read`, the values
    /// are an output too.
    fn knn_then_max(values_read: bool) -> TypedModel {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([3, 6])).unwrap();
        let data = m.add_source("data", f32::fact([18, 2])).unwrap();
        let k = m.add_const("k", tensor0(2i64)).unwrap();
        let topk = Topk {
            axis: 1,
            largest: true,
            fallback_k: 2.to_dim(),
        };
        let t = m.wire_node("topk", topk, &[x, k]).unwrap();
        let offsets = m
            .add_const("offsets", tensor2(&[[0i64], [6], [12]]))
            .unwrap();
        let idx = m
            .wire_node(
                "offset",
                tract_onnx::tract_core::ops::math::add(),
                &[t[1], offsets],
            )
            .unwrap();
        let flat = AxisOp::Reshape(0, tvec![3.to_dim(), 2.to_dim()], tvec![6.to_dim()]);
        let idx = m.wire_node("flat", flat, &idx).unwrap();
        let g = m
            .wire_node("gather", Gather::new(0), &[data, idx[0]])
            .unwrap();
        let split = AxisOp::Reshape(0, tvec![6.to_dim()], tvec![3.to_dim(), 2.to_dim()]);
        let g = m.wire_node("split", split, &g).unwrap();
        let reduce = Reduce {
            axes: tvec![1],
            reducer: Reducer::Max,
        };
        let out = m.wire_node("max", reduce, &g).unwrap();
        let outputs = if values_read {
            vec![out[0], t[0]]
        } else {
            vec![out[0]]
        };
        m.select_output_outlets(&outputs).unwrap();
        m
    }

    #[test]
    fn topk_is_left_unsorted_only_where_just_a_max_reads_it() {
        let x = tensor2(&[
            [0.5f32, 3., -1., 2., 9., 4.],
            [1., 1., 1., 0., 2., 2.],
            [-3., -2., -1., -4., -5., -6.],
        ]);
        let data: Vec<f32> = (0..36).map(|i| ((i * 5) % 13) as f32).collect();
        let data = Tensor::from_shape(&[18, 2], &data).unwrap();
        for values_read in [false, true] {
            let stock = knn_then_max(values_read).into_optimized().unwrap();
            let ours = into_optimized(knn_then_max(values_read)).unwrap();
            let topks: Vec<&SelectTopk> = ours
                .nodes()
                .iter()
                .filter_map(|n| n.op_as::<SelectTopk>())
                .collect();
            assert_eq!(topks.len(), 1);
            assert_eq!(topks[0].sorted, values_read, "values read: {values_read}");
            // The row offsets are folded into the gather (one per run of k), and the sum is gone.
            let gathers: Vec<&GatherMax> = ours
                .nodes()
                .iter()
                .filter_map(|n| n.op_as::<GatherMax>())
                .collect();
            assert_eq!(gathers.len(), 1);
            assert_eq!(gathers[0].offsets.as_deref(), Some(&[0i64, 6, 12][..]));
            assert!(
                !ours.nodes().iter().any(|n| n.name == "offset"),
                "the offsets' sum is still in the plan"
            );
            let inputs = || tvec![x.clone().into(), data.clone().into()];
            let want = stock.into_runnable().unwrap().run(inputs()).unwrap();
            let got = ours.into_runnable().unwrap().run(inputs()).unwrap();
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(
                    g.to_plain_array_view::<f32>().unwrap(),
                    w.to_plain_array_view::<f32>().unwrap()
                );
            }
        }
    }
}
