//! Our versions of the tract ops that dominated a GraspCaps forward pass in profiles of the
//! shipped model (callgrind, then perf): tract's generic `Reduce`, its `TopK`, and the gather of
//! every point's k neighbours followed by a max over them.
//!
//! - [`SelectTopk`]: the DGCNN's k-NN takes, for every point, the k largest of its row of
//!   k-NN scores; tract's own `TopK` sorts every whole row through indexed array access. This one
//!   thresholds each contiguous `f32` row (see [`select`]) and sorts only the few it keeps.
//!   Ties keep ONNX's order (the lower index first).
//! - [`GatherMax`]: `Gather` of rows, reshaped to `[.., k, C]`, then max over the k axis, as one
//!   pass that never writes the gathered rows.
//! - [`WholeConcat`]: a concatenation that a matrix product reads, kept whole so that tract does
//!   not split the product into one per piece.
//! - [`AxisReduce`]: max or sum of `f32` over one axis (the sums of squares and of routing
//!   terms), as running element-wise updates over contiguous slices; tract's generic reducer
//!   visits every output element through an ndarray view.
//!
//! [`speed_up`] swaps them into a typed model where they apply; anything else keeps tract's op.
//! `SelectTopk` and `GatherMax` split their rows over the executor the plan runs under (tract's
//! thread pool, through `tract_linalg::multithread::par_chunks_mut`), as tract's own ops do.

use tract_linalg::multithread::par_chunks_mut;
use tract_onnx::prelude::*;
use tract_onnx::tract_core::model::TypedModelPatch;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::{
        array::{Gather, Topk, TypedConcat},
        binary::TypedBinOp,
        change_axes::{AxisOp, IntoShape},
        einsum::EinSum,
        nn::{Reduce, Reducer},
    },
};

/// `TopK` along the last axis of an `f32` tensor, with a constant `k`.
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct SelectTopk {
    pub k: usize,
    pub largest: bool,
    /// Whether each row's k come best first (ONNX's `sorted`). When only an order-blind max
    /// reads the indices (see [`speed_up`]), they come in no particular order.
    pub sorted: bool,
}

/// Leaves in `best` (reused scratch) the `k` largest (or smallest) of `row`, best first, ties
/// by lower index. Each entry packs a rank in its high 32 bits and the index in its low 32
/// (`entry as u32`), so that plain integer order is the wanted order. Values compare as
/// `f32::total_cmp` does, so NaNs have a place in the order (as in a sort by it).
///
/// `hint` is where in the row the best values probably are (for a k-NN row, the point itself:
/// the canonical point order keeps neighbours close in index). The k-th best of the 2k values
/// around it is a threshold that at least k values reach, so one pass that keeps only the values
/// reaching it loses none of the best k; those few are then selected and, when `sorted`, sorted.
/// Any hint gives the same answer; a good one keeps the kept set small. Unsorted, the set is the
/// same and only its order is unspecified.
pub fn select(
    row: &[f32],
    k: usize,
    largest: bool,
    sorted: bool,
    hint: usize,
    best: &mut Vec<u64>,
) {
    best.clear();
    let n = row.len();
    let k = k.min(n);
    if k == 0 {
        return;
    }
    // The rank: 0 for the best value; `order_key` made unsigned, reversed for the largest.
    let flip = if largest { u32::MAX } else { 0 };
    let rank = |v: f32| ((order_key(v) as u32) ^ 0x8000_0000) ^ flip;
    let pack = |j: usize| (u64::from(rank(row[j])) << 32) | j as u64;
    let window = (2 * k).min(n);
    let start = hint.saturating_sub(k).min(n - window);
    best.extend((start..start + window).map(pack));
    best.select_nth_unstable(k - 1);
    let threshold = (best[k - 1] >> 32) as u32;
    best.clear();
    // Few values reach the threshold, so most blocks of 16 can be passed over on their best
    // rank (an integer min, which vectorises).
    const BLOCK: usize = 16;
    for (b, block) in row.chunks(BLOCK).enumerate() {
        let top = block.iter().map(|&v| rank(v)).fold(u32::MAX, u32::min);
        if top > threshold {
            continue;
        }
        for (j, &v) in (b * BLOCK..).zip(block) {
            let r = rank(v);
            if r <= threshold {
                best.push((u64::from(r) << 32) | j as u64);
            }
        }
    }
    if best.len() > k {
        best.select_nth_unstable(k - 1);
        best.truncate(k);
    }
    if sorted {
        best.sort_unstable();
    }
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
                for (r, out) in idxs.chunks_exact_mut(k).enumerate() {
                    let row = first + r;
                    // Square distance matrices: row r's best are near column r.
                    let row_data = &data[row * n..(row + 1) * n];
                    select(row_data, k, self.largest, self.sorted, row % n, &mut best);
                    for (o, entry) in out.iter_mut().zip(&best) {
                        *o = i64::from(*entry as u32);
                    }
                }
                Ok(())
            })?;
        }
        let values: Vec<f32> = indices
            .chunks_exact(k.max(1))
            .enumerate()
            .flat_map(|(row, idxs)| idxs.iter().map(move |&i| data[row * n + i as usize]))
            .collect();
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

/// The max over each run of `k` consecutive gathered rows: `Gather(data [R, C], idx [M])`
/// reshaped to `[.., k, C]` and max-reduced over the `k` axis, in one pass that never writes
/// the `M x C` gathered rows (the DGCNN's max over each point's k neighbours).
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct GatherMax {
    pub k: usize,
    /// The shape of the reduction it replaces (with the `k` axis kept at length 1).
    pub shape: TVec<usize>,
}

/// Writes into `out` (`idx.len() / k` rows of `c`) the element-wise max of each run of `k` rows
/// of `data` (rows of `c`) that `idx` names; negative indices count from the end, as in ONNX.
pub fn gather_max(
    data: &[f32],
    c: usize,
    idx: &[i64],
    k: usize,
    out: &mut [f32],
) -> TractResult<()> {
    let rows = data.len().checked_div(c).unwrap_or(0);
    let row = |i: i64| -> TractResult<&[f32]> {
        let r = if i < 0 { i + rows as i64 } else { i };
        anyhow::ensure!(
            (0..rows as i64).contains(&r),
            "gather index {i} out of range for {rows} rows"
        );
        Ok(&data[r as usize * c..(r as usize + 1) * c])
    };
    for (group, acc) in idx.chunks_exact(k).zip(out.chunks_exact_mut(c)) {
        acc.copy_from_slice(row(group[0])?);
        for &i in &group[1..] {
            acc.iter_mut()
                .zip(row(i)?)
                .for_each(|(a, b)| *a = a.max(*b));
        }
    }
    Ok(())
}

impl Op for GatherMax {
    fn name(&self) -> StaticName {
        "GatherMax".into()
    }
    op_as_typed_op!();
}

impl EvalOp for GatherMax {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        let (data, idx) = (&inputs[0], &inputs[1]);
        let c = data.shape()[1];
        let data = data.try_as_plain_ram()?;
        let data: &[f32] = data.as_slice()?;
        let idx = idx.try_as_plain_ram()?;
        let idx: &[i64] = idx.as_slice()?;
        let groups = idx.len() / self.k;
        anyhow::ensure!(
            groups * self.k == idx.len() && groups * c == self.shape.iter().product::<usize>(),
            "GatherMax: {} indices do not make runs of {} for output {:?}",
            idx.len(),
            self.k,
            self.shape
        );
        let mut out = vec![0f32; groups * c];
        if c > 0 && groups > 0 {
            let k = self.k;
            par_chunks_mut(&mut out, c, idx.len() * c, |first, o| {
                let rows = o.len() / c;
                gather_max(data, c, &idx[first * k..(first + rows) * k], k, o)
            })?;
        }
        Ok(tvec!(Tensor::from_shape(&self.shape, &out)?.into_tvalue()))
    }
}

impl TypedOp for GatherMax {
    fn output_facts(&self, _inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        Ok(tvec!(f32::fact(&*self.shape)))
    }
    tract_onnx::tract_core::as_op!();
}

/// Where a max reduction reads, through shape-only ops, the rows of a `Gather` on axis 0 of an
/// `f32 [R, C]` tensor by `i64` indices, replaces the three by one [`GatherMax`]; returns how
/// many it fused.
fn fuse_gather_max(model: &mut TypedModel) -> TractResult<usize> {
    let mut fused = 0;
    for id in 0..model.nodes().len() {
        let node = &model.nodes()[id];
        let Some(reduce) = node.op_as::<AxisReduce>() else {
            continue;
        };
        if reduce.reduction != Reduction::Max {
            continue;
        }
        let input = model.outlet_fact(node.inputs[0])?;
        let Some(shape) = input.shape.as_concrete().map(|s| s.to_vec()) else {
            continue;
        };
        let axis = reduce.axis;
        // Walk up through reshapes that nothing else reads. Only ops that keep the row-major
        // order of the elements qualify: an `AxisOp::Move` is a transpose.
        let mut up = node.inputs[0];
        loop {
            let n = model.node(up.node);
            let shape_only = n
                .op_as::<AxisOp>()
                .is_some_and(|op| !matches!(op, AxisOp::Move(..)))
                || n.op_as::<IntoShape>().is_some();
            if !shape_only || model.outlet_successors(up).len() != 1 {
                break;
            }
            up = n.inputs[0];
        }
        let gather_node = model.node(up.node);
        let Some(gather) = gather_node.op_as::<Gather>() else {
            continue;
        };
        if gather.axis != 0
            || gather.output_type.is_some()
            || model.outlet_successors(up).len() != 1
        {
            continue;
        }
        let (data, idx) = (gather_node.inputs[0], gather_node.inputs[1]);
        let (df, ixf) = (model.outlet_fact(data)?, model.outlet_fact(idx)?);
        let (Some(ds), Some(is)) = (df.shape.as_concrete(), ixf.shape.as_concrete()) else {
            continue;
        };
        let k = shape[axis];
        let inner: usize = shape[axis + 1..].iter().product();
        let outer: usize = shape[..axis].iter().product();
        if df.datum_type != f32::datum_type()
            || ixf.datum_type != i64::datum_type()
            || ds.len() != 2
            || is.len() != 1
            || ds[1] != inner
            || is[0] != outer * k
            || k == 0
        {
            continue;
        }
        let mut out_shape: TVec<usize> = shape.iter().copied().collect();
        out_shape[axis] = 1;
        let name = format!("{}.gather_max", node.name);
        let mut patch = TypedModelPatch::default();
        let inputs = [patch.tap_model(model, data)?, patch.tap_model(model, idx)?];
        let op = GatherMax {
            k,
            shape: out_shape,
        };
        let wire = patch.wire_node(name, op, &inputs)?;
        patch.shunt_outside(model, OutletId::new(id, 0), wire[0])?;
        patch.apply(model)?;
        fused += 1;
    }
    Ok(fused)
}

/// `Concat` along one axis, kept whole. tract's declutter splits a product whose summed axis
/// is a concatenation into one product per piece plus adds ("concat-einsum"). For the DGCNN
/// that turns the k-NN product `[x, 1] . [2x, -|x|^2]` into a full product and a rank-one one,
/// and the shared MLP over the four concatenated EdgeConv outputs into four products, each
/// writing and re-reading the whole `N x N` or `N x 1024` output. Copying the pieces once and
/// running one product is cheaper, and it is what [`speed_up`] puts before such products.
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct WholeConcat {
    pub axis: usize,
}

impl Op for WholeConcat {
    fn name(&self) -> StaticName {
        "WholeConcat".into()
    }
    op_as_typed_op!();
}

impl EvalOp for WholeConcat {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        Ok(tvec!(
            Tensor::stack_tensors(self.axis, &inputs)?.into_tvalue()
        ))
    }
}

impl TypedOp for WholeConcat {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        TypedConcat { axis: self.axis }.output_facts(inputs)
    }
    tract_onnx::tract_core::as_op!();
}

/// Whether everything that reads `outlet` is a product, directly or through axis ops (a
/// transpose before a product is folded into it).
fn only_products_read(model: &TypedModel, outlet: OutletId) -> bool {
    let successors = model.outlet_successors(outlet);
    !successors.is_empty()
        && successors.iter().all(|s| {
            let node = model.node(s.node);
            node.op_is::<EinSum>()
                || (node.op_is::<AxisOp>() && only_products_read(model, OutletId::new(s.node, 0)))
        })
}

/// Replaces the `f32` concatenations that only products read by [`WholeConcat`]; returns how
/// many.
fn keep_concats_whole(model: &mut TypedModel) -> TractResult<usize> {
    let mut kept = 0;
    for id in 0..model.nodes().len() {
        let node = &model.nodes()[id];
        let Some(concat) = node.op_as::<TypedConcat>() else {
            continue;
        };
        let out = OutletId::new(id, 0);
        let fact = model.outlet_fact(out)?;
        if fact.datum_type != f32::datum_type()
            || fact.konst.is_some()
            || !only_products_read(model, out)
        {
            continue;
        }
        let axis = concat.axis;
        model.node_mut(id).op = Box::new(WholeConcat { axis });
        kept += 1;
    }
    Ok(kept)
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
    let keeps_order = node
        .op_as::<AxisOp>()
        .is_some_and(|op| !matches!(op, AxisOp::Move(..)))
        || node.op_as::<IntoShape>().is_some();
    let flat_along_k = node
        .op_as::<TypedBinOp>()
        .is_some_and(|b| b.0.name() == "Add")
        && node.inputs.len() == 2
        && {
            // The runs of k must be the rows of the last axis here (no reshape before has cut
            // them), and the other operand constant along it.
            let ours = model.outlet_fact(outlet)?;
            let other = model.outlet_fact(node.inputs[1 - inlet.slot])?;
            ours.shape.last() == Some(&k.to_dim())
                && (other.rank() == 0 || other.shape.last() == Some(&1.to_dim()))
        };
    if !(keeps_order || flat_along_k) || node.outputs.len() != 1 {
        return Ok(false);
    }
    only_a_max_reads(model, OutletId::new(node.id, 0), k)
}

/// Lets a [`SelectTopk`] skip sorting when its values go unread and only an order-blind max
/// reads its indices ([`only_a_max_reads`]).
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

/// tract's `into_optimized` with our ops: [`speed_up`], tract's declutter, then (once the shape
/// arithmetic that also read the k-NN indices is folded away) [`unsort_topk_before_max`], then
/// tract's codegen. Plans of [`crate::model::Model`] are built by this.
pub fn into_optimized(mut model: TypedModel) -> TractResult<TypedModel> {
    speed_up(&mut model)?;
    model.declutter()?;
    unsort_topk_before_max(&mut model)?;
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
    fn gather_max_equals_gathering_then_reducing() {
        // 5 rows of 3; runs of k = 2 indices, one negative (from the end).
        let data: Vec<f32> = (0..15).map(|i| ((i * 7) % 11) as f32 - 5.0).collect();
        let idx = [4i64, 0, 2, 2, -1, 1];
        let mut out = vec![0f32; 9];
        gather_max(&data, 3, &idx, 2, &mut out).unwrap();
        let row = |i: i64| {
            let r = if i < 0 { i + 5 } else { i } as usize;
            &data[r * 3..r * 3 + 3]
        };
        let mut expected = Vec::new();
        for pair in idx.chunks(2) {
            expected.extend((0..3).map(|c| row(pair[0])[c].max(row(pair[1])[c])));
        }
        assert_eq!(out, expected);
        let err = gather_max(&data, 3, &[0, 5], 2, &mut out[..3]).unwrap_err();
        assert!(err.to_string().contains("out of range"), "{err}");
    }

    /// data [6, 2] gathered by six indices, reshaped to [3, 2, 2], optionally transposed (its
    /// last two axes swapped, same shape), then max-reduced over axis 1. The shapes fit a fusion
    /// either way; only the transpose tells them apart.
    fn gather_then_max(transpose: bool) -> TypedModel {
        let mut m = TypedModel::default();
        let data = m.add_source("data", f32::fact([6, 2])).unwrap();
        let idx = m.add_const("idx", tensor1(&[5i64, 0, 3, 3, 1, 2])).unwrap();
        let mut x = m.wire_node("gather", Gather::new(0), &[data, idx]).unwrap();
        let split = AxisOp::Reshape(0, tvec![6.to_dim()], tvec![3.to_dim(), 2.to_dim()]);
        x = m.wire_node("split", split, &x).unwrap();
        if transpose {
            x = m.wire_node("move", AxisOp::Move(1, 2), &x).unwrap();
        }
        let reduce = Reduce {
            axes: tvec![1],
            reducer: Reducer::Max,
        };
        x = m.wire_node("max", reduce, &x).unwrap();
        m.select_output_outlets(&x).unwrap();
        m
    }

    #[test]
    fn gathers_fuse_through_reshapes_but_not_transposes() {
        let input: Tensor = tensor2(&[
            [1f32, 8.],
            [4., -2.],
            [0., 9.],
            [6., 3.],
            [-5., 1.],
            [3., 7.],
        ]);
        for transpose in [false, true] {
            let stock = gather_then_max(transpose).into_runnable().unwrap();
            let mut ours = gather_then_max(transpose);
            speed_up(&mut ours).unwrap();
            let fused = ours
                .nodes()
                .iter()
                .filter(|n| n.op.name() == "GatherMax")
                .count();
            assert_eq!(fused, usize::from(!transpose), "transpose {transpose}");
            let ours = ours.into_runnable().unwrap();
            let want = stock.run(tvec![input.clone().into()]).unwrap();
            let got = ours.run(tvec![input.clone().into()]).unwrap();
            assert_eq!(got[0].shape(), want[0].shape(), "transpose {transpose}");
            assert_eq!(
                got[0].to_plain_array_view::<f32>().unwrap(),
                want[0].to_plain_array_view::<f32>().unwrap(),
                "transpose {transpose}"
            );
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
        let mut best = Vec::new();
        for n in [1usize, 5, 20, 21, 256, 1024] {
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
                    for hint in [0, n / 2, n - 1, n + 3] {
                        let want = by_sorting(&row, k.min(n), largest);
                        select(&row, k, largest, true, hint, &mut best);
                        let idx: Vec<u32> = best.iter().map(|e| *e as u32).collect();
                        assert_eq!(idx, want, "n {n} k {k} largest {largest} hint {hint}");
                        // Unsorted: the same set, in some order.
                        select(&row, k, largest, false, hint, &mut best);
                        let mut idx: Vec<u32> = best.iter().map(|e| *e as u32).collect();
                        let mut want = want;
                        idx.sort_unstable();
                        want.sort_unstable();
                        assert_eq!(
                            idx, want,
                            "unsorted: n {n} k {k} largest {largest} hint {hint}"
                        );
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

    /// `[x, 1] . [2x, -|x|^2]^T`-like: a product of two concatenations along the summed axis,
    /// one of them transposed first, as the DGCNN's k-NN product is exported.
    fn product_of_concats() -> TypedModel {
        let mut m = TypedModel::default();
        let x = m.add_source("x", f32::fact([4, 3])).unwrap();
        let ones = m.add_const("ones", tensor2(&[[1f32]; 4])).unwrap();
        let sq = m.add_source("sq", f32::fact([4, 1])).unwrap();
        let a = m
            .wire_node("a", TypedConcat { axis: 1 }, &[x, ones])
            .unwrap();
        let b = m.wire_node("b", TypedConcat { axis: 1 }, &[x, sq]).unwrap();
        let bt = m.wire_node("bt", AxisOp::Move(1, 0), &b).unwrap();
        let p = m
            .wire_node(
                "p",
                EinSum::new("ik,kj->ij".parse().unwrap(), f32::datum_type()),
                &[a[0], bt[0]],
            )
            .unwrap();
        m.select_output_outlets(&p).unwrap();
        m
    }

    #[test]
    fn concatenations_before_products_stay_whole_and_give_the_same_product() {
        let x = tensor2(&[[1f32, 2., 3.], [0., -1., 4.], [2., 2., -2.], [5., 0., 1.]]);
        let sq = tensor2(&[[0.5f32], [-1.0], [2.0], [0.25]]);
        let stock = product_of_concats().into_optimized().unwrap();
        let mut ours = product_of_concats();
        speed_up(&mut ours).unwrap();
        let ours = ours.into_optimized().unwrap();
        let count =
            |m: &TypedModel, name: &str| m.nodes().iter().filter(|n| n.op.name() == name).count();
        assert_eq!(count(&ours, "WholeConcat"), 2);
        assert_eq!(
            count(&ours, "OptMatMul"),
            1,
            "one product, not one per piece"
        );
        assert!(
            count(&stock, "OptMatMul") > 1,
            "tract splits it (else drop WholeConcat)"
        );
        let inputs = || tvec![x.clone().into(), sq.clone().into()];
        let want = stock.into_runnable().unwrap().run(inputs()).unwrap();
        let got = ours.into_runnable().unwrap().run(inputs()).unwrap();
        assert_eq!(
            got[0].to_plain_array_view::<f32>().unwrap(),
            want[0].to_plain_array_view::<f32>().unwrap()
        );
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
