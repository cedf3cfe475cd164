//! A faster ONNX `TopK` for tract. The DGCNN's k-NN takes, for every point, the k = 20 largest of
//! its row of negative squared distances; tract's own `TopK` sorts every whole row through
//! indexed array access. [`SelectTopk`] partitions each contiguous `f32` row with
//! `select_nth_unstable_by` and sorts only the k it keeps. [`speed_up`] swaps it into a typed
//! model wherever tract's op runs on the last axis of `f32` with a constant k; anything else
//! keeps tract's op. Ties keep ONNX's order (the lower index first).

use std::cmp::Ordering;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::array::Topk,
};

/// `TopK` along the last axis of an `f32` tensor, with a constant `k`.
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct SelectTopk {
    pub k: usize,
    pub largest: bool,
}

/// Writes the indices of the `k` largest (or smallest) of `row` into `idx` (reused scratch) and
/// returns them in order: best first, ties by lower index.
pub fn select(row: &[f32], k: usize, largest: bool, idx: &mut Vec<u32>) {
    idx.clear();
    idx.extend(0..row.len() as u32);
    let cmp = |a: &u32, b: &u32| -> Ordering {
        let (x, y) = (row[*a as usize], row[*b as usize]);
        let by_value = if largest {
            y.total_cmp(&x)
        } else {
            x.total_cmp(&y)
        };
        by_value.then(a.cmp(b))
    };
    let k = k.min(row.len());
    if k == 0 {
        idx.clear();
        return;
    }
    if k < idx.len() {
        idx.select_nth_unstable_by(k - 1, cmp);
        idx.truncate(k);
    }
    idx.sort_unstable_by(cmp);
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
        let rows = if n == 0 { 0 } else { data.len() / n };
        let mut values = Vec::with_capacity(rows * k);
        let mut indices = Vec::with_capacity(rows * k);
        let mut idx = Vec::with_capacity(n);
        for r in 0..rows {
            let row = &data[r * n..(r + 1) * n];
            select(row, k, self.largest, &mut idx);
            values.extend(idx.iter().map(|i| row[*i as usize]));
            indices.extend(idx.iter().map(|i| *i as i64));
        }
        let mut out_shape = shape.clone();
        *out_shape.last_mut().expect("rank checked") = k;
        Ok(tvec!(
            Tensor::from_shape(&out_shape, &values)?.into_tvalue(),
            Tensor::from_shape(&out_shape, &indices)?.into_tvalue()
        ))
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

/// Replaces tract's `TopK` by [`SelectTopk`] where it applies; returns how many were replaced.
pub fn speed_up(model: &mut TypedModel) -> TractResult<usize> {
    let mut swapped = 0;
    for id in 0..model.nodes().len() {
        let node = &model.nodes()[id];
        let Some(op) = node.op_as::<Topk>() else {
            continue;
        };
        let input = model.outlet_fact(node.inputs[0])?;
        let k = model.outlet_fact(node.inputs[1])?.konst.clone();
        let last = input.rank().checked_sub(1);
        if input.datum_type != f32::datum_type() || Some(op.axis) != last {
            continue;
        }
        let Some(k) = k else { continue };
        let k = k.cast_to_scalar::<i64>()?;
        if k < 0 {
            continue;
        }
        let largest = op.largest;
        model.node_mut(id).op = Box::new(SelectTopk {
            k: k as usize,
            largest,
        });
        swapped += 1;
    }
    Ok(swapped)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let mut idx = Vec::new();
        for n in [1usize, 5, 20, 21, 256, 1024] {
            let row: Vec<f32> = (0..n).map(|_| next()).collect();
            for k in [0usize, 1, 3, 20, n, n + 5] {
                for largest in [true, false] {
                    select(&row, k, largest, &mut idx);
                    assert_eq!(
                        idx,
                        by_sorting(&row, k.min(n), largest),
                        "n {n} k {k} largest {largest}"
                    );
                }
            }
        }
    }
}
