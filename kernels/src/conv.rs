//! 2-D convolution as one backend-extension operation with a backward of its own: the forward
//! pass and the input and weight gradients are each a backend kernel (flex: im2col + GEMM;
//! LibTorch: `at::convolution` / `at::convolution_backward`), instead of burn's generic
//! gradients (the weight gradient as a convolution with an output-sized kernel). Every other
//! backend, and the capture backend the ONNX exporter records with, runs burn's own operations,
//! so an exported graph still holds plain `conv2d` nodes.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::NodeId;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Capture, Flex, TensorMetadata};
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Shape, Tensor};

/// The convolution kernels of one backend. The default bodies are burn's own operations.
#[backend_extension(Autodiff, Flex, LibTorch: cfg(feature = "tch"), Capture)]
pub trait ConvKernels: Backend {
    /// `x [n, c_in, h, w]` convolved with `weight [c_out, c_in / groups, k_h, k_w]`.
    fn conv2d_forward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d(x, weight, None, options)
    }

    /// The same convolution plus `bias [c_out]` on every output pixel.
    fn conv2d_forward_bias(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d(x, weight, Some(bias), options)
    }

    /// The gradient of the loss with respect to `x`, given that of the output.
    fn conv2d_input_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_x_backward(x, weight, output_grad, options)
    }

    /// The gradient of the loss with respect to `weight`, given that of the output.
    fn conv2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_weight_backward(x, weight, output_grad, options)
    }
}

impl ConvKernels for Capture {}

/// The gradient of a convolution's bias: the output gradient summed over batch and pixels.
fn bias_grad<B: Backend>(output_grad: FloatTensor<B>) -> FloatTensor<B> {
    let [n, c, h, w] = output_grad.shape().dims();
    let grad = B::float_reshape(
        B::float_swap_dims(output_grad, 0, 1),
        Shape::new([c, n * h * w]),
    );
    B::float_reshape(B::float_sum_dim(grad, 1), Shape::new([c]))
}

/// The backward of a convolution with a bias.
#[derive(Debug)]
struct Conv2dWithBias;

/// The backward of a convolution without a bias.
#[derive(Debug)]
struct Conv2dNoBias;

/// What the backward keeps: the checkpointed input and weight, and the options.
type ConvState = (NodeId, NodeId, ConvOptions<2>);

/// Registers the input, weight and (when `bias` has a node) bias gradients.
fn conv_backward<B: ConvKernels, const N: usize>(
    ops: Ops<ConvState, N>,
    grads: &mut Gradients,
    checkpointer: &mut Checkpointer,
) {
    let grad = grads.consume::<B>(&ops.node);
    let (x_state, weight_state, options) = ops.state;
    let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
    let weight = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(weight_state);
    if let Some(Some(node)) = ops.parents.get(2) {
        grads.register::<B>(node.id, bias_grad::<B>(grad.clone()));
    }
    if let Some(node) = &ops.parents[1] {
        let dw = B::conv2d_weight_grad(x.clone(), weight.clone(), grad.clone(), options.clone());
        grads.register::<B>(node.id, dw);
    }
    if let Some(node) = &ops.parents[0] {
        grads.register::<B>(node.id, B::conv2d_input_grad(x, weight, grad, options));
    }
}

impl<B: ConvKernels> Backward<B, 3> for Conv2dWithBias {
    type State = ConvState;

    fn backward(self, ops: Ops<ConvState, 3>, grads: &mut Gradients, cp: &mut Checkpointer) {
        conv_backward::<B, 3>(ops, grads, cp);
    }
}

impl<B: ConvKernels> Backward<B, 2> for Conv2dNoBias {
    type State = ConvState;

    fn backward(self, ops: Ops<ConvState, 2>, grads: &mut Gradients, cp: &mut Checkpointer) {
        conv_backward::<B, 2>(ops, grads, cp);
    }
}

impl<B: ConvKernels, C: CheckpointStrategy> ConvKernels for Autodiff<B, C> {
    fn conv2d_forward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        match Conv2dNoBias
            .prepare::<C>([x.node(), weight.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let state = (
                    prep.checkpoint(&x),
                    prep.checkpoint(&weight),
                    options.clone(),
                );
                prep.finish(
                    state,
                    B::conv2d_forward(x.into_primitive(), weight.into_primitive(), options),
                )
            }
            OpsKind::UnTracked(prep) => prep.finish(B::conv2d_forward(
                x.into_primitive(),
                weight.into_primitive(),
                options,
            )),
        }
    }

    fn conv2d_forward_bias(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        match Conv2dWithBias
            .prepare::<C>([x.node(), weight.node(), bias.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let state = (
                    prep.checkpoint(&x),
                    prep.checkpoint(&weight),
                    options.clone(),
                );
                let y = B::conv2d_forward_bias(
                    x.into_primitive(),
                    weight.into_primitive(),
                    bias.into_primitive(),
                    options,
                );
                prep.finish(state, y)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::conv2d_forward_bias(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
                options,
            )),
        }
    }
}

/// A 2-D convolution through the backend's [`ConvKernels`] (differentiable on an autodiff
/// device): `x [n, c_in, h, w]`, `weight [c_out, c_in / groups, k_h, k_w]`, `bias [c_out]`.
pub fn conv2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    options: ConvOptions<2>,
) -> Tensor<4> {
    type Dispatch = burn::backend::Dispatch;
    let (x, weight) = (x.into_dispatch(), weight.into_dispatch());
    Tensor::from_dispatch(match bias {
        Some(bias) => {
            <Dispatch as ConvKernels>::conv2d_forward_bias(x, weight, bias.into_dispatch(), options)
        }
        None => <Dispatch as ConvKernels>::conv2d_forward(x, weight, options),
    })
}

impl ConvKernels for Flex {
    fn conv2d_forward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        crate::flex::conv2d_forward(x, weight, None, options)
    }

    fn conv2d_forward_bias(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        crate::flex::conv2d_forward(x, weight, Some(bias), options)
    }

    fn conv2d_input_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        crate::flex::conv2d_input_grad(x, weight, output_grad, options)
    }

    fn conv2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        crate::flex::conv2d_weight_grad(x, weight, output_grad, options)
    }
}
