//! Faster versions of the two tract ops that dominate a GraspCaps forward pass (measured with
//! callgrind on the shipped model: tract's `Reduce` about 31% of the instructions, its `TopK`
//! 13%, matrix products under 8%).
//!
//! - [`SelectTopk`]: the DGCNN's k-NN takes, for every point, the k = 20 largest of its row of
//!   negative squared distances; tract's own `TopK` sorts every whole row through indexed array
//!   access. This one partitions each contiguous `f32` row with `select_nth_unstable_by` and
//!   sorts only the k it keeps. Ties keep ONNX's order (the lower index first).
//! - [`AxisReduce`]: max or sum of `f32` over one axis (the max over the k neighbours, the sums
//!   of squares and of routing terms), as running element-wise updates over contiguous slices;
//!   tract's generic reducer visits every output element through an ndarray view.
//!
//! [`speed_up`] swaps them into a typed model where they apply; anything else keeps tract's op.

use std::cmp::Ordering;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::{
        array::Topk,
        nn::{Reduce, Reducer},
    },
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

/// Which reduction [`AxisReduce`] computes.
#[derive(Debug, Clone, Copy, Hash, PartialEq, Eq)]
pub enum Reduction {
    Max,
    Sum,
}

/// Max or sum of an `f32` tensor over one axis, keeping it with length 1 (as tract's `Reduce`).
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct AxisReduce {
    pub axis: usize,
    pub reduction: Reduction,
}

/// Reduces `data` of shape `[outer, n, inner]` over its middle axis into `out` (`outer x inner`).
pub fn reduce_axis(
    data: &[f32],
    outer: usize,
    n: usize,
    inner: usize,
    r: Reduction,
    out: &mut Vec<f32>,
) {
    out.clear();
    if n == 0 {
        let empty = match r {
            Reduction::Max => f32::NEG_INFINITY,
            Reduction::Sum => 0.0,
        };
        out.resize(outer * inner, empty);
        return;
    }
    for o in 0..outer {
        let block = &data[o * n * inner..(o + 1) * n * inner];
        if inner == 1 {
            out.push(match r {
                Reduction::Max => block.iter().copied().fold(f32::NEG_INFINITY, f32::max),
                Reduction::Sum => block.iter().sum(),
            });
            continue;
        }
        let start = out.len();
        out.extend_from_slice(&block[..inner]);
        let acc = &mut out[start..];
        for row in block[inner..].chunks_exact(inner) {
            match r {
                Reduction::Max => acc.iter_mut().zip(row).for_each(|(a, b)| *a = a.max(*b)),
                Reduction::Sum => acc.iter_mut().zip(row).for_each(|(a, b)| *a += *b),
            }
        }
    }
}

impl Op for AxisReduce {
    fn name(&self) -> StaticName {
        "AxisReduce".into()
    }
    op_as_typed_op!();
}

impl EvalOp for AxisReduce {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let x = &inputs[0];
        let shape: TVec<usize> = x.shape().into();
        let outer: usize = shape[..self.axis].iter().product();
        let inner: usize = shape[self.axis + 1..].iter().product();
        let plain = x.try_as_plain_ram()?;
        let mut out = Vec::with_capacity(outer * inner);
        reduce_axis(
            plain.as_slice()?,
            outer,
            shape[self.axis],
            inner,
            self.reduction,
            &mut out,
        );
        let mut out_shape = shape.clone();
        out_shape[self.axis] = 1;
        Ok(tvec!(Tensor::from_shape(&out_shape, &out)?.into_tvalue()))
    }
}

impl TypedOp for AxisReduce {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let mut fact = inputs[0].without_value();
        fact.shape.set(self.axis, 1.to_dim());
        Ok(tvec!(fact))
    }
    tract_onnx::tract_core::as_op!();
}

/// Replaces tract's `TopK` by [`SelectTopk`] and its single-axis `f32` max and sum by
/// [`AxisReduce`] where they apply; returns how many ops were replaced.
pub fn speed_up(model: &mut TypedModel) -> TractResult<usize> {
    let mut swapped = 0;
    for id in 0..model.nodes().len() {
        let node = &model.nodes()[id];
        if let Some(op) = node.op_as::<Reduce>() {
            let input = model.outlet_fact(node.inputs[0])?;
            let reduction = match op.reducer {
                Reducer::Max => Reduction::Max,
                Reducer::Sum => Reduction::Sum,
                _ => continue,
            };
            if input.datum_type != f32::datum_type() || op.axes.len() != 1 {
                continue;
            }
            let axis = op.axes[0];
            model.node_mut(id).op = Box::new(AxisReduce { axis, reduction });
            swapped += 1;
            continue;
        }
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
    fn axis_reductions_equal_a_plain_loop() {
        // A [2, 3, 4] tensor, reduced over each axis.
        let data: Vec<f32> = (0..24).map(|i| ((i * 7) % 11) as f32 - 5.0).collect();
        let shape = [2usize, 3, 4];
        let at = |i: usize, j: usize, k: usize| data[(i * 3 + j) * 4 + k];
        let mut out = Vec::new();
        for axis in 0..3 {
            let outer: usize = shape[..axis].iter().product();
            let inner: usize = shape[axis + 1..].iter().product();
            for r in [Reduction::Max, Reduction::Sum] {
                reduce_axis(&data, outer, shape[axis], inner, r, &mut out);
                let mut expected = Vec::new();
                let dims = |a: usize| if a == axis { 1 } else { shape[a] };
                for i in 0..dims(0) {
                    for j in 0..dims(1) {
                        for k in 0..dims(2) {
                            let vals: Vec<f32> = (0..shape[axis])
                                .map(|t| match axis {
                                    0 => at(t, j, k),
                                    1 => at(i, t, k),
                                    _ => at(i, j, t),
                                })
                                .collect();
                            expected.push(match r {
                                Reduction::Max => vals.iter().copied().fold(f32::MIN, f32::max),
                                Reduction::Sum => vals.iter().sum(),
                            });
                        }
                    }
                }
                assert_eq!(out, expected, "axis {axis} {r:?}");
            }
        }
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
