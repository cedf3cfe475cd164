//! [`WholeConcat`]: a concatenation that a matrix product reads, kept whole so that tract does
//! not split the product into one per piece ([`keep_concats_whole`]).

use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
    ops::{array::TypedConcat, change_axes::AxisOp, einsum::EinSum},
};

/// `Concat` along one axis, kept whole. tract's declutter splits a product whose summed axis
/// is a concatenation into one product per piece plus adds ("concat-einsum"). For the DGCNN
/// that turns the k-NN product `[x, 1] . [2x, -|x|^2]` into a full product and a rank-one one,
/// and the shared MLP over the four concatenated EdgeConv outputs into four products, each
/// writing and re-reading the whole `N x N` or `N x 1024` output. Copying the pieces once and
/// running one product is cheaper, and it is what [`super::speed_up`] puts before such products.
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
pub(super) fn keep_concats_whole(model: &mut TypedModel) -> TractResult<usize> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fast::speed_up;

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
}
