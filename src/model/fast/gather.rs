//! [`GatherMax`]: `Gather` of rows, reshaped to `[.., k, C]`, then max over the k axis, as one
//! pass that never writes the gathered rows; [`fuse_gather_max`] puts it in where it applies.

use super::{AxisReduce, Reduction};
use tract_linalg::multithread::par_chunks_mut;
use tract_onnx::prelude::*;
use tract_onnx::tract_core::model::TypedModelPatch;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::array::Gather,
};

/// The max over each run of `k` consecutive gathered rows: `Gather(data [R, C], idx [M])`
/// reshaped to `[.., k, C]` and max-reduced over the `k` axis, in one pass that never writes
/// the `M x C` gathered rows (the DGCNN's max over each point's k neighbours).
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct GatherMax {
    pub k: usize,
    /// The shape of the reduction it replaces (with the `k` axis kept at length 1).
    pub shape: TVec<usize>,
    /// A constant added to each run's indices before they are looked up, one per run: the
    /// DGCNN's per-cloud row offsets, folded in by [`fold_index_offsets`].
    pub offsets: Option<Vec<i64>>,
}

/// Writes into `out` (`idx.len() / k` rows of `c`) the element-wise max of each run of `k` rows
/// of `data` (rows of `c`) that `idx` names, each run's indices plus its entry of `offsets`
/// where given; negative indices count from the end, as in ONNX.
pub fn gather_max(
    data: &[f32],
    c: usize,
    idx: &[i64],
    k: usize,
    offsets: Option<&[i64]>,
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
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked just above).
        return unsafe { runs_max_avx(idx, k, c, offsets, out, &row) };
    }
    runs_max(idx, k, c, offsets, out, &row)
}

/// The max of each run's rows, a row at a time into the run's output row.
#[inline(always)]
fn runs_max<'a>(
    idx: &[i64],
    k: usize,
    c: usize,
    offsets: Option<&[i64]>,
    out: &mut [f32],
    row: &impl Fn(i64) -> TractResult<&'a [f32]>,
) -> TractResult<()> {
    for (g, (group, acc)) in idx.chunks_exact(k).zip(out.chunks_exact_mut(c)).enumerate() {
        let offset = offsets.map_or(0, |o| o[g]);
        let at = |i: i64| {
            i.checked_add(offset)
                .ok_or_else(|| anyhow::anyhow!("gather index {i} plus offset {offset} overflows"))
        };
        acc.copy_from_slice(row(at(group[0])?)?);
        for &i in &group[1..] {
            acc.iter_mut()
                .zip(row(at(i)?)?)
                .for_each(|(a, b)| *a = a.max(*b));
        }
    }
    Ok(())
}

/// [`runs_max`] compiled for AVX: eight lanes at a time instead of SSE2's four, the same
/// operations in the same order.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn runs_max_avx<'a>(
    idx: &[i64],
    k: usize,
    c: usize,
    offsets: Option<&[i64]>,
    out: &mut [f32],
    row: &impl Fn(i64) -> TractResult<&'a [f32]>,
) -> TractResult<()> {
    runs_max(idx, k, c, offsets, out, row)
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
            groups * self.k == idx.len()
                && groups * c == self.shape.iter().product::<usize>()
                && self.offsets.as_ref().is_none_or(|o| o.len() == groups),
            "GatherMax: {} indices do not make runs of {} for output {:?} with {:?} offsets",
            idx.len(),
            self.k,
            self.shape,
            self.offsets.as_ref().map(Vec::len)
        );
        let mut out = vec![0f32; groups * c];
        if c > 0 && groups > 0 {
            let k = self.k;
            par_chunks_mut(&mut out, c, idx.len() * c, |first, o| {
                let rows = o.len() / c;
                let offsets = self.offsets.as_ref().map(|v| &v[first..first + rows]);
                gather_max(data, c, &idx[first * k..(first + rows) * k], k, offsets, o)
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

/// Where `outlet` comes from through reshapes that nothing else reads: the first outlet up from
/// it that is not such a reshape's output. Only ops that keep the row-major order of the
/// elements qualify (an `AxisOp::Move` is a transpose), so the elements there are the same, in
/// the same order.
fn above_reshapes(model: &TypedModel, mut outlet: OutletId) -> OutletId {
    loop {
        let n = model.node(outlet.node);
        if !super::keeps_element_order(n) || model.outlet_successors(outlet).len() != 1 {
            return outlet;
        }
        outlet = n.inputs[0];
    }
}

/// Where a max reduction reads, through shape-only ops, the rows of a `Gather` on axis 0 of an
/// `f32 [R, C]` tensor by `i64` indices, replaces the three by one [`GatherMax`]; returns how
/// many it fused.
pub(super) fn fuse_gather_max(model: &mut TypedModel) -> TractResult<usize> {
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
        let up = above_reshapes(model, node.inputs[0]);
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
            offsets: None,
        };
        let wire = patch.wire_node(name, op, &inputs)?;
        patch.shunt_outside(model, OutletId::new(id, 0), wire[0])?;
        patch.apply(model)?;
        fused += 1;
    }
    Ok(fused)
}

/// Where a [`GatherMax`]'s indices are, through shape-only ops, the sum of a tensor and an `i64`
/// constant that is the same along the runs of k (the DGCNN adds each cloud's first row to its
/// k-NN indices), adds the constant in the [`GatherMax`] instead ([`GatherMax::offsets`]): one
/// op less per layer, and the same indices looked up. Runs after declutter, which makes the
/// offsets constant; returns how many it folded.
pub(super) fn fold_index_offsets(model: &mut TypedModel) -> TractResult<usize> {
    let mut folded = 0;
    for id in 0..model.nodes().len() {
        let Some(g) = model.nodes()[id].op_as::<GatherMax>() else {
            continue;
        };
        if g.offsets.is_some() {
            continue;
        }
        let k = g.k;
        let up = above_reshapes(model, model.node(id).inputs[1]);
        let add = model.node(up.node);
        if add.inputs.len() != 2 {
            continue;
        }
        // The constant operand, the same along the runs of k; the other of the sum's shape.
        let Some(slot) = (0..2).find(|&s| {
            model
                .outlet_fact(add.inputs[s])
                .is_ok_and(|f| f.konst.is_some())
        }) else {
            continue;
        };
        if !super::adds_along_runs(model, add, 1 - slot, k)?
            || model.outlet_successors(up).len() != 1
        {
            continue;
        }
        let sum = model.outlet_fact(up)?;
        let Some(shape) = sum.shape.as_concrete().map(|s| s.to_vec()) else {
            continue;
        };
        let (konst, other) = (add.inputs[slot], add.inputs[1 - slot]);
        let constant = model.outlet_fact(konst)?.konst.clone().expect("checked");
        if sum.datum_type != i64::datum_type()
            || constant.datum_type() != i64::datum_type()
            || model.outlet_fact(other)?.shape.as_concrete() != Some(&shape[..])
        {
            continue;
        }
        let mut runs = shape.clone();
        *runs.last_mut().expect("rank at least 1") = 1;
        let Some(view) = constant
            .to_plain_array_view::<i64>()?
            .broadcast(runs)
            .map(|v| v.to_owned())
        else {
            continue;
        };
        let offsets: Vec<i64> = view.iter().copied().collect();
        let mut op = g.clone();
        op.offsets = Some(offsets);
        model.node_mut(id).op = Box::new(op);
        let mut patch = TypedModelPatch::default();
        let by = patch.tap_model(model, other)?;
        patch.shunt_outside(model, up, by)?;
        patch.apply(model)?;
        folded += 1;
    }
    Ok(folded)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fast::speed_up;
    use tract_onnx::tract_core::ops::{
        change_axes::AxisOp,
        nn::{Reduce, Reducer},
    };

    #[test]
    fn gather_max_equals_gathering_then_reducing() {
        // 5 rows of c, narrower and wider than a vector register; runs of k = 2 indices, one
        // negative (from the end); a NaN and signed zeros where `f32::max` decides.
        for c in [3usize, 16, 37] {
            let mut data: Vec<f32> = (0..5 * c).map(|i| ((i * 7) % 11) as f32 - 5.0).collect();
            data[c + 1] = f32::NAN;
            data[2] = -0.0;
            data[2 * c + 2] = 0.0;
            let idx = [4i64, 0, 2, 2, -1, 1, 0, 2];
            let mut out = vec![0f32; 4 * c];
            gather_max(&data, c, &idx, 2, None, &mut out).unwrap();
            let row = |i: i64| {
                let r = if i < 0 { i + 5 } else { i } as usize;
                &data[r * c..r * c + c]
            };
            let mut expected = Vec::new();
            for pair in idx.chunks(2) {
                expected.extend((0..c).map(|j| row(pair[0])[j].max(row(pair[1])[j])));
            }
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&expected), "c {c}");
            // The portable loop too, where the dispatch above took the AVX one.
            let mut portable = vec![0f32; 4 * c];
            runs_max(&idx, 2, c, None, &mut portable, &|i| Ok(row(i))).unwrap();
            assert_eq!(bits(&portable), bits(&expected), "portable, c {c}");
            let err = gather_max(&data, c, &[0, 5], 2, None, &mut out[..c]).unwrap_err();
            assert!(err.to_string().contains("out of range"), "{err}");
        }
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
}
