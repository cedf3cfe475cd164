//! [`AxisReduce`]: max or sum of `f32` over one axis (the sums of squares and of routing terms),
//! as running element-wise updates over contiguous slices; tract's generic reducer visits every
//! output element through an ndarray view.

use tract_onnx::prelude::*;
use tract_onnx::tract_core::{
    internal::{EvalContext, EvalOp, Op, StaticName, TypedOp},
    op_as_typed_op, op_out_of_plan,
};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
