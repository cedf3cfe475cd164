//! [`KnnTopk`]: a DGCNN layer's k-NN in one pass. The export scores every pair of a cloud's
//! points as `s x_i . x_j - |x_j|^2` (`s` = 2; the row's own `|x_i|^2` dropped, as it changes no
//! row's order) through two matrix products and a sum into a `[B, N, N]` tensor that only a
//! `TopK` reads. This op scores a few rows at a time into a buffer that stays in the first-level
//! cache and selects their k there ([`super::topk::select`]), so the score matrix is never written.
//!
//! The scores are the plan's to the bit: the product as tract's matrix kernels compute it (one
//! fused multiply-add per feature, in feature order, from zero), then `-|x_j|^2` (squares summed
//! as [`super::AxisReduce`] sums them) added once. So the neighbours, ties included, are the ones
//! the unfused plan picks, and every output is the same. That holds where tract's kernels use
//! fused multiply-adds, so [`fuse_knn`] fuses only where [`fuses_here`] (an x86_64 with FMA).

use super::{AxisReduce, Reduction, SelectTopk, WholeConcat, select};
use tract_linalg::multithread::par_chunks_mut;
use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{Cost, EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::einsum::EinSum,
};

/// The k-NN of every point of `[B, N, .., C]` features (the middle axes of size 1): for each row
/// the k largest of `scale x_i . x_j - |x_j|^2`, as an unsorted [`SelectTopk`] outputs them
/// (values left zero, then the `i64` indices in no particular order): it replaces only those
/// whose indices an order-blind max alone reads (`topk::unsort_topk_before_max`).
#[derive(Debug, Clone, Hash, PartialEq, Eq)]
pub struct KnnTopk {
    pub k: usize,
    /// The scale's bits (`f32` has no `Hash`).
    pub scale_bits: u32,
}

impl KnnTopk {
    fn scale(&self) -> f32 {
        f32::from_bits(self.scale_bits)
    }
}

/// Whether [`fuse_knn`] fuses on this machine: its matrix products are fused multiply-adds (with
/// AVX2), which [`KnnTopk`]'s scores reproduce.
pub fn fuses_here() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("fma") && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One cloud's prepared features: `y` = `scale x` transposed to `[C, N]`, and `-|x_j|^2`.
struct Cloud<'a> {
    yt: &'a [f32],
    neg_sq: &'a [f32],
}

impl<'a> Cloud<'a> {
    /// The cloud [`prepare`] wrote into `buf` (`(C + 1) N` values).
    fn of(buf: &'a [f32], n: usize) -> Self {
        let (yt, neg_sq) = buf.split_at(buf.len() - n);
        Cloud { yt, neg_sq }
    }
}

/// Writes one cloud's `[N, C]` features `x` into `buf` as [`Cloud::of`] reads them.
fn prepare(x: &[f32], n: usize, c: usize, scale: f32, buf: &mut [f32]) {
    let (yt, neg_sq) = buf.split_at_mut(c * n);
    // Feature by feature, so that the writes are contiguous.
    for (f, out) in yt.chunks_exact_mut(n).enumerate() {
        for (j, o) in out.iter_mut().enumerate() {
            *o = x[j * c + f] * scale;
        }
    }
    for (j, o) in neg_sq.iter_mut().enumerate() {
        // Square, then the sum over the feature axis in order (as `AxisReduce` sums a last
        // axis: `reduce_axis`), then negated.
        *o = -x[j * c..(j + 1) * c].iter().map(|v| v * v).sum::<f32>();
    }
}

/// Rows scored together by [`scores_rows`]: each feature's loads of the other points serve
/// this many rows.
const ROWS: usize = 4;

/// The scores of the rows `xs` (`m` rows of `c` features, m <= ROWS) into `out` (`m` rows of N).
fn scores_rows(xs: &[f32], c: usize, cloud: &Cloud, out: &mut [f32]) {
    let m = xs.len() / c.max(1);
    let n = cloud.neg_sq.len();
    #[cfg(target_arch = "x86_64")]
    if m == ROWS && std::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F; the sizes are checked inside.
        unsafe { scores4_avx512(xs, c, cloud.yt, cloud.neg_sq, out) };
        return;
    }
    for t in 0..m {
        scores(&xs[t * c..(t + 1) * c], cloud, &mut out[t * n..(t + 1) * n]);
    }
}

/// Four rows' scores with AVX-512: 64 outputs of each row in four registers, so that each
/// feature's four loads of the other points serve sixteen fused multiply-adds (the same chain
/// per output as [`scores_plain`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn scores4_avx512(xs: &[f32], c: usize, yt: &[f32], neg_sq: &[f32], out: &mut [f32]) {
    use std::arch::x86_64::*;
    const BLOCK: usize = 64;
    let n = neg_sq.len();
    assert!(xs.len() == ROWS * c && yt.len() == c * n && out.len() == ROWS * n);
    let mut j0 = 0;
    while j0 + BLOCK <= n {
        // SAFETY: every load and store is of 16 f32 inside yt, neg_sq or out (bounds above).
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); BLOCK / 16]; ROWS];
            for f in 0..c {
                let y = yt.as_ptr().add(f * n + j0);
                let ys = [0, 1, 2, 3].map(|t| _mm512_loadu_ps(y.add(16 * t)));
                for (r, row) in acc.iter_mut().enumerate() {
                    let a = _mm512_set1_ps(*xs.get_unchecked(r * c + f));
                    for (v, yv) in row.iter_mut().zip(&ys) {
                        *v = _mm512_fmadd_ps(a, *yv, *v);
                    }
                }
            }
            for (r, row) in acc.iter().enumerate() {
                for (t, v) in row.iter().enumerate() {
                    let s = _mm512_add_ps(*v, _mm512_loadu_ps(neg_sq.as_ptr().add(j0 + 16 * t)));
                    _mm512_storeu_ps(out.as_mut_ptr().add(r * n + j0 + 16 * t), s);
                }
            }
        }
        j0 += BLOCK;
    }
    for r in 0..ROWS {
        scores_plain(
            &xs[r * c..(r + 1) * c],
            yt,
            neg_sq,
            &mut out[r * n..(r + 1) * n],
            j0,
        );
    }
}

/// Row `xi`'s scores against every point of `cloud` into `out` (length N): the rows
/// [`scores_rows`] does not take four at a time.
fn scores(xi: &[f32], cloud: &Cloud, out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: KnnTopk is wired only where fuses_here() holds (fuse_knn), and eval checks it.
        unsafe { scores_fma(xi, cloud.yt, cloud.neg_sq, out, 0) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        scores_plain(xi, cloud.yt, cloud.neg_sq, out, 0)
    }
}

/// The scores with AVX2 fused multiply-adds, 64 outputs at a time in eight registers across the
/// feature loop (each output's chain the same as one `f32::mul_add` after another).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn scores_fma(xi: &[f32], yt: &[f32], neg_sq: &[f32], out: &mut [f32], from: usize) {
    use std::arch::x86_64::*;
    const BLOCK: usize = 64;
    let n = out.len();
    assert!(yt.len() == xi.len() * n && neg_sq.len() == n);
    let mut j0 = from;
    while j0 + BLOCK <= n {
        // SAFETY: every load and store is of 8 f32 inside yt, neg_sq or out (bounds above).
        unsafe {
            let mut acc = [_mm256_setzero_ps(); BLOCK / 8];
            for (f, &a) in xi.iter().enumerate() {
                let a = _mm256_set1_ps(a);
                let y = yt.as_ptr().add(f * n + j0);
                for (t, v) in acc.iter_mut().enumerate() {
                    *v = _mm256_fmadd_ps(a, _mm256_loadu_ps(y.add(8 * t)), *v);
                }
            }
            for (t, v) in acc.iter().enumerate() {
                let s = _mm256_add_ps(*v, _mm256_loadu_ps(neg_sq.as_ptr().add(j0 + 8 * t)));
                _mm256_storeu_ps(out.as_mut_ptr().add(j0 + 8 * t), s);
            }
        }
        j0 += BLOCK;
    }
    scores_plain(xi, yt, neg_sq, out, j0);
}

/// The scores of outputs `from..` one `f32::mul_add` after another.
fn scores_plain(xi: &[f32], yt: &[f32], neg_sq: &[f32], out: &mut [f32], from: usize) {
    let n = out.len();
    for j in from..n {
        let mut acc = 0.0f32;
        for (f, &a) in xi.iter().enumerate() {
            acc = a.mul_add(yt[f * n + j], acc);
        }
        out[j] = acc + neg_sq[j];
    }
}

impl Op for KnnTopk {
    fn name(&self) -> StaticName {
        "KnnTopk".into()
    }
    op_as_typed_op!();
}

impl EvalOp for KnnTopk {
    op_out_of_plan!();

    fn eval(&self, _ctx: &EvalContext, inputs: TVec<TValue>) -> TractResult<TVec<TValue>> {
        if !fuses_here() {
            anyhow::bail!("KnnTopk needs fused multiply-adds, which this machine lacks");
        }
        let x = &inputs[0];
        let shape: TVec<usize> = x.shape().into();
        let (b, n, c) = dims(&shape)?;
        let plain = x.try_as_plain_ram()?;
        let data: &[f32] = plain.as_slice()?;
        let k = self.k.min(n);
        // Each cloud prepared once, the clouds split over the executor too.
        let per = (c + 1) * n;
        let mut prepared = vec![0f32; b * per];
        let scale = self.scale();
        if per > 0 {
            par_chunks_mut(&mut prepared, per, b * n * c, |first, bufs| {
                for (t, buf) in bufs.chunks_exact_mut(per).enumerate() {
                    let i = first + t;
                    prepare(&data[i * n * c..(i + 1) * n * c], n, c, scale, buf);
                }
                Ok(())
            })?;
        }
        let clouds: Vec<Cloud> = prepared
            .chunks_exact(per.max(1))
            .map(|buf| Cloud::of(buf, n))
            .collect();
        let mut indices = vec![0i64; b * n * k];
        if k > 0 {
            // Rows split over the plan's executor, as SelectTopk's; the work is about N C
            // multiply-adds and a selection per row.
            par_chunks_mut(&mut indices, k, b * n * (n + c), |first, idxs| {
                let mut rows = vec![0f32; ROWS * n];
                let mut best = Vec::with_capacity(4 * k);
                let mut guess: Vec<u32> = Vec::with_capacity(k);
                let count = idxs.len() / k;
                let mut r = 0;
                while r < count {
                    let global = first + r;
                    let (cloud, i) = (global / n, global % n);
                    // Up to ROWS rows of one cloud scored together.
                    let m = ROWS.min(count - r).min(n - i);
                    let xs = &data[(cloud * n + i) * c..(cloud * n + i + m) * c];
                    scores_rows(xs, c, &clouds[cloud], &mut rows[..m * n]);
                    if i == 0 || r == 0 {
                        guess.clear();
                    }
                    for t in 0..m {
                        select(
                            &rows[t * n..(t + 1) * n],
                            k,
                            true,
                            false,
                            i + t,
                            &guess,
                            &mut best,
                        );
                        guess.clear();
                        guess.extend(best.iter().map(|e| *e as u32));
                        let out = &mut idxs[(r + t) * k..(r + t + 1) * k];
                        for (o, &j) in out.iter_mut().zip(&guess) {
                            *o = i64::from(j);
                        }
                    }
                    r += m;
                }
                Ok(())
            })?;
        }
        let out_shape = [b, n, k];
        let values = Tensor::zero::<f32>(&out_shape)?;
        let indices = tract_ndarray::ArrayD::from_shape_vec(&out_shape[..], indices)?.into_tensor();
        Ok(tvec!(values.into_tvalue(), indices.into_tvalue()))
    }
}

/// Clouds, points and features of a `[B, N, 1.., C]` fact.
fn fact_dims(fact: &TypedFact) -> TractResult<(usize, usize, usize)> {
    let shape = fact
        .shape
        .as_concrete()
        .ok_or_else(|| anyhow::anyhow!("KnnTopk needs a concrete shape"))?;
    dims(shape)
}

/// Clouds, points and features of a `[B, N, 1.., C]` shape.
fn dims(shape: &[usize]) -> TractResult<(usize, usize, usize)> {
    if shape.len() < 3 || shape[2..shape.len() - 1].iter().any(|d| *d != 1) {
        anyhow::bail!("KnnTopk takes [B, N, 1.., C] features, not {shape:?}");
    }
    Ok((shape[0], shape[1], shape[shape.len() - 1]))
}

impl TypedOp for KnnTopk {
    fn output_facts(&self, inputs: &[&TypedFact]) -> TractResult<TVec<TypedFact>> {
        let (b, n, _) = fact_dims(inputs[0])?;
        let k = self.k.min(n);
        Ok(tvec!(f32::fact([b, n, k]), i64::fact([b, n, k])))
    }

    /// The multiply-adds of the score product it replaces (`C + 1` per pair of points) and of
    /// the scaling of the features (one per feature, which tract's cost model counts so too),
    /// so a plan's count ([`crate::model::Model::fmas`]) is the same fused or not.
    fn cost(&self, inputs: &[&TypedFact]) -> TractResult<TVec<(Cost, TDim)>> {
        let (b, n, c) = fact_dims(inputs[0])?;
        Ok(tvec!((
            Cost::FMA(f32::datum_type()),
            (b * n * (n * (c + 1) + c)).to_dim()
        )))
    }
    tract_onnx::tract_core::as_op!();
}

/// The source of `outlet` when its node is named `op` (an element-wise or binary op's name) with
/// `arity` inputs.
fn node_named<'a>(
    model: &'a TypedModel,
    outlet: OutletId,
    op: &str,
    arity: usize,
) -> Option<&'a TypedNode> {
    let node = model.node(outlet.node);
    (node.op.name() == op && node.inputs.len() == arity && outlet.slot == 0).then_some(node)
}

/// The einsum at `outlet` and its expression.
fn einsum(model: &TypedModel, outlet: OutletId) -> Option<(&TypedNode, String)> {
    let node = model.node(outlet.node);
    let op = node.op_as::<EinSum>()?;
    (op.q_params.is_none() && outlet.slot == 0).then(|| (node, op.axes.to_string()))
}

/// A constant's tensor at `outlet`.
fn constant(model: &TypedModel, outlet: OutletId) -> Option<Arc<Tensor>> {
    model.outlet_fact(outlet).ok()?.konst.clone()
}

/// The two pieces of a [`WholeConcat`] along the last axis at `outlet`.
fn concat_pair(model: &TypedModel, outlet: OutletId) -> Option<(OutletId, OutletId)> {
    let node = model.node(outlet.node);
    let concat = node.op_as::<WholeConcat>()?;
    let rank = model.outlet_fact(outlet).ok()?.rank();
    (outlet.slot == 0 && node.inputs.len() == 2 && concat.axis + 1 == rank)
        .then(|| (node.inputs[0], node.inputs[1]))
}

/// For a [`SelectTopk`] (largest) reading the k-NN scores as the export writes them and
/// [`super::speed_up`] keeps them, one product over `C + 1` features,
/// `EinSum(amk,ank->amn)(Concat(x, ones), Concat(Mul(x, s), Neg(AxisReduce<Sum>(Square(x)))))`:
/// `x` (`[B, N, C]`) and `s`.
fn knn_source(model: &TypedModel, topk: &TypedNode) -> Option<(OutletId, f32)> {
    if model.outlet_successors(topk.inputs[0]).len() != 1 {
        return None;
    }
    let (product, expr) = einsum(model, topk.inputs[0])?;
    if expr != "amk,ank->amn" || product.inputs.len() != 2 {
        return None;
    }
    let (x, ones) = concat_pair(model, product.inputs[0])?;
    let (mul, neg) = concat_pair(model, product.inputs[1])?;
    let fx = model.outlet_fact(x).ok()?;
    let shape = fx.shape.as_concrete()?;
    if fx.datum_type != f32::datum_type() || shape.len() != 3 {
        return None;
    }
    let ones = constant(model, ones)?;
    let plain = ones.try_as_plain_ram().ok()?;
    let ones: &[f32] = plain.as_slice().ok()?;
    if ones.len() != shape[0] * shape[1] || ones.iter().any(|v| *v != 1.0) {
        return None;
    }
    let mul = node_named(model, mul, "Mul", 2)?;
    let scale = constant(model, mul.inputs[1])?;
    if mul.inputs[0] != x || scale.len() != 1 {
        return None;
    }
    let scale = scale.cast_to_scalar::<f32>().ok()?;
    let neg = node_named(model, neg, "Neg", 1)?;
    let sum_node = model.node(neg.inputs[0].node);
    let sum = sum_node.op_as::<AxisReduce>()?;
    let square = node_named(model, sum_node.inputs[0], "Square", 1)?;
    if square.inputs[0] != x || sum.reduction != Reduction::Sum || sum.axis != 2 {
        return None;
    }
    Some((x, scale))
}

/// Replaces each DGCNN k-NN (`knn_source`) and the [`SelectTopk`] reading it by one
/// [`KnnTopk`]; the products and sums it replaces are left unread for the optimiser to drop.
/// Runs after declutter; fuses nothing where the matrix kernels are not fused multiply-adds.
/// Returns how many it fused.
pub fn fuse_knn(model: &mut TypedModel) -> TractResult<usize> {
    if !fuses_here() {
        return Ok(0);
    }
    let mut fused = 0;
    for id in 0..model.nodes().len() {
        let node = &model.nodes()[id];
        let Some(topk) = node.op_as::<SelectTopk>() else {
            continue;
        };
        if !topk.largest || topk.sorted {
            continue;
        }
        let Some((x, scale)) = knn_source(model, node) else {
            continue;
        };
        let op = KnnTopk {
            k: topk.k,
            scale_bits: scale.to_bits(),
        };
        let name = format!("{}.knn", node.name);
        let mut patch = TypedModelPatch::default();
        let tap = patch.tap_model(model, x)?;
        let wire = patch.wire_node(name, op, &[tap])?;
        patch.shunt_outside(model, OutletId::new(id, 0), wire[0])?;
        patch.shunt_outside(model, OutletId::new(id, 1), wire[1])?;
        patch.apply(model)?;
        fused += 1;
    }
    Ok(fused)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scores of every vector width (one row, four rows) against one `f32::mul_add` after
    /// another, on sizes with and without a tail past the blocks.
    #[test]
    fn scores_are_the_plain_chain_of_fused_multiply_adds() {
        if !fuses_here() {
            return;
        }
        let mut state = 99u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        };
        for (n, c) in [(256usize, 3usize), (256, 64), (200, 33), (7, 5), (129, 1)] {
            let x: Vec<f32> = (0..n * c).map(|_| next()).collect();
            let mut buf = vec![0f32; (c + 1) * n];
            prepare(&x, n, c, 2.0, &mut buf);
            let cloud = Cloud::of(&buf, n);
            let mut want = vec![0f32; n];
            let mut got = vec![0f32; n];
            for i in 0..n {
                let xi = &x[i * c..(i + 1) * c];
                scores_plain(xi, cloud.yt, cloud.neg_sq, &mut want, 0);
                scores(xi, &cloud, &mut got);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "n {n} c {c} row {i}");
                // Four rows at a time (where four are left).
                if i + ROWS <= n {
                    let mut four = vec![0f32; ROWS * n];
                    scores_rows(&x[i * c..(i + ROWS) * c], c, &cloud, &mut four);
                    assert_eq!(bits(&four[..n]), bits(&want), "n {n} c {c} rows from {i}");
                }
                // The score is the product's: 2 x_i . x_j - |x_j|^2, to rounding.
                for j in [0, n / 2, n - 1] {
                    let xj = &x[j * c..(j + 1) * c];
                    let dot: f64 = xi.iter().zip(xj).map(|(a, b)| *a as f64 * *b as f64).sum();
                    let sq: f64 = xj.iter().map(|v| *v as f64 * *v as f64).sum();
                    assert!(
                        (got[j] as f64 - (2.0 * dot - sq)).abs() < 1e-5,
                        "n {n} c {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn only_shapes_of_points_and_features_are_taken() {
        assert_eq!(dims(&[8, 256, 32]).unwrap(), (8, 256, 32));
        assert_eq!(dims(&[8, 256, 1, 32]).unwrap(), (8, 256, 32));
        assert!(dims(&[8, 256]).is_err());
        assert!(dims(&[8, 256, 2, 32]).is_err());
    }
}
