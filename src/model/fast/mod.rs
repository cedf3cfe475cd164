//! Our versions of the tract ops that dominated a GraspCaps forward pass in profiles of the
//! shipped model (callgrind, then perf): tract's generic `Reduce`, its `TopK`, and the gather of
//! every point's k neighbours followed by a max over them.
//!
//! - [`SelectTopk`]: the DGCNN's k-NN takes, for every point, the k largest of its row of
//!   k-NN scores; tract's own `TopK` sorts every whole row through indexed array access. This one
//!   thresholds each contiguous `f32` row (see [`topk::select`]) and sorts only the few it keeps.
//!   Ties keep ONNX's order (the lower index first).
//! - [`KnnTopk`]: a whole k-NN, its score product and its unsorted `SelectTopk`, as one op that
//!   scores a few rows at a time in the cache and selects there, never writing the `N x N`
//!   scores; the same neighbours as the unfused plan, bit for bit ([`fuse_knn`]).
//! - [`GatherMax`]: `Gather` of rows, reshaped to `[.., k, C]`, then max over the k axis, as one
//!   pass that never writes the gathered rows.
//! - [`WholeConcat`]: a concatenation that a matrix product reads, kept whole so that tract does
//!   not split the product into one per piece.
//! - [`AxisReduce`]: max or sum of `f32` over one axis (the sums of squares and of routing
//!   terms), as running element-wise updates over contiguous slices; tract's generic reducer
//!   visits every output element through an ndarray view.
//!
//! [`speed_up`] swaps them into a typed model where they apply ([`fuse_knn`] after declutter);
//! anything else keeps tract's op. `SelectTopk`, `KnnTopk` and `GatherMax` split their rows over
//! the executor the plan runs under (tract's thread pool, through
//! `tract_linalg::multithread::par_chunks_mut`), as tract's own ops do.

mod concat;
mod gather;
mod knn;
mod reduce;
mod topk;

pub use concat::WholeConcat;
use concat::keep_concats_whole;
pub use gather::GatherMax;
use gather::{fold_index_offsets, fuse_gather_max};
pub use knn::{KnnTopk, fuse_knn, fuses_here};
pub use reduce::{AxisReduce, Reduction, reduce_axis};
pub use topk::{SelectTopk, select, unsort_topk_before_max};

use tract_onnx::prelude::*;
use tract_onnx::tract_core::ops::{
    array::Topk,
    binary::TypedBinOp,
    change_axes::{AxisOp, IntoShape},
    nn::{Reduce, Reducer},
};

/// Whether `node` only reshapes: its output holds its input's elements in the same row-major
/// order (an `AxisOp::Move` is a transpose, so it does not qualify).
fn keeps_element_order(node: &TypedNode) -> bool {
    node.op_as::<AxisOp>()
        .is_some_and(|op| !matches!(op, AxisOp::Move(..)))
        || node.op_as::<IntoShape>().is_some()
}

/// Whether `node` adds to its input `ours` a tensor that is the same along runs of `k`: a sum
/// of two, where `ours`'s last axis is the run of `k` (no reshape before has cut the runs) and
/// the other operand is a scalar or has a last axis of 1 (the DGCNN's per-cloud row offsets).
fn adds_along_runs(
    model: &TypedModel,
    node: &TypedNode,
    ours: usize,
    k: usize,
) -> TractResult<bool> {
    let is_add = node
        .op_as::<TypedBinOp>()
        .is_some_and(|b| b.0.name() == "Add");
    if !is_add || node.inputs.len() != 2 {
        return Ok(false);
    }
    let mine = model.outlet_fact(node.inputs[ours])?;
    let other = model.outlet_fact(node.inputs[1 - ours])?;
    Ok(mine.shape.last() == Some(&k.to_dim())
        && (other.rank() == 0 || other.shape.last() == Some(&1.to_dim())))
}

/// tract's `into_optimized` with our ops: [`speed_up`], tract's declutter, then (once the shape
/// arithmetic that also read the k-NN indices is folded away) [`unsort_topk_before_max`] and
/// the k-NN row offsets folded into the [`GatherMax`] that reads them, each k-NN fused into one
/// [`KnnTopk`] ([`fuse_knn`]), then tract's codegen.
/// Plans of [`crate::model::Model`] are built by this.
pub fn into_optimized(model: TypedModel) -> TractResult<TypedModel> {
    into_optimized_with(model, true)
}

/// [`into_optimized`], with each k-NN fused into one [`KnnTopk`] ([`fuse_knn`]) or not.
pub fn into_optimized_with(mut model: TypedModel, knn: bool) -> TractResult<TypedModel> {
    speed_up(&mut model)?;
    model.declutter()?;
    unsort_topk_before_max(&mut model)?;
    fold_index_offsets(&mut model)?;
    if knn {
        fuse_knn(&mut model)?;
    }
    model.optimize()?;
    Ok(model)
}

/// Replaces tract's `TopK` by [`SelectTopk`] and its single-axis `f32` max and sum by
/// [`AxisReduce`], then fuses gathers feeding a max into [`GatherMax`], where they apply;
/// returns how many ops were replaced or fused. Our ops split their rows over the executor
/// the plan runs under, as tract's own do.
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
            sorted: true,
        });
        swapped += 1;
    }
    Ok(swapped + fuse_gather_max(model)? + keep_concats_whole(model)?)
}
