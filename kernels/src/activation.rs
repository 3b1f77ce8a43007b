//! The networks' elementwise activations as backend-extension operations: the ReLU and the
//! exact GELU (each with a backward of its own) and the softmax of the last axis. flex computes
//! the GELU and the softmax eight lanes at a time (its own call libm's scalar erf and exp once
//! per element: a sixth of AsymFormer's inference, and of its training step the GELU and its
//! gradient were 13 %); LibTorch takes the ReLU's gradient from ATen's `threshold_backward`,
//! PyTorch's own, where burn-tch has none and burn's generic one compares and then masked-fills
//! (two passes, the second scalar); every other backend, and every other operation, runs
//! burn's own. Through autodiff the forwards and gradients are the backend's kernels; the
//! softmax trains through burn's operations. The ONNX exporter's capture backend records
//! burn's operations, so exported graphs are unchanged.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::NodeId;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Capture, Flex, TensorMetadata};
use burn::tensor::Tensor;

/// The activation kernels of one backend. The default bodies are burn's own operations.
#[backend_extension(Autodiff, Flex, LibTorch: cfg(feature = "tch"), Capture)]
pub trait ActivationKernels: Backend {
    /// The ReLU, `max(x, 0)`, of every element.
    fn relu_forward(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::relu(tensor)
    }

    /// The gradient through the ReLU at `x`, given the output's: `grad` where `x > 0` (or is
    /// NaN), else 0.
    fn relu_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::relu_backward(x, grad)
    }

    /// The exact GELU, `x Φ(x) = x / 2 · (1 + erf(x / √2))`, of every element.
    fn gelu_exact(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::gelu(tensor)
    }

    /// The gradient through the exact GELU at `x`, given the output's: `grad · (Φ(x) + x
    /// φ(x))`, Φ and φ the standard normal distribution's CDF and density.
    fn gelu_exact_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        Self::gelu_backward(x, grad)
    }

    /// `softmax(scale · x)` over the last axis.
    fn softmax_last(tensor: FloatTensor<Self>, scale: f64) -> FloatTensor<Self> {
        burn_softmax_last::<Self>(tensor, scale)
    }
}

/// burn's softmax of `scale · x` over the last axis on `B` (no multiplication where `scale` is
/// 1): the default body, and flex's for dtypes its kernel does not take.
pub(crate) fn burn_softmax_last<B: Backend>(tensor: FloatTensor<B>, scale: f64) -> FloatTensor<B> {
    let last = tensor.shape().num_dims() - 1;
    let scaled = if scale == 1.0 {
        tensor
    } else {
        B::float_mul_scalar(tensor, scale.into())
    };
    B::softmax(scaled, last)
}

impl ActivationKernels for Capture {}

impl ActivationKernels for Flex {
    fn gelu_exact(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        crate::flex::gelu(tensor)
    }

    fn gelu_exact_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        crate::flex::gelu_grad(x, grad)
    }

    fn softmax_last(tensor: FloatTensor<Self>, scale: f64) -> FloatTensor<Self> {
        crate::flex::softmax_last(tensor, scale)
    }
}

/// An activation whose gradient needs its input, as the node autodiff records: the backward
/// keeps the checkpointed input.
#[derive(Debug, Clone, Copy)]
enum KeepsInput {
    /// [`ActivationKernels::relu_forward`].
    Relu,
    /// [`ActivationKernels::gelu_exact`].
    GeluExact,
}

impl KeepsInput {
    /// The activation of `x` on `B`.
    fn forward<B: ActivationKernels>(self, x: FloatTensor<B>) -> FloatTensor<B> {
        match self {
            KeepsInput::Relu => B::relu_forward(x),
            KeepsInput::GeluExact => B::gelu_exact(x),
        }
    }

    /// The gradient through the activation at `x`, given the output's, on `B`.
    fn grad<B: ActivationKernels>(self, x: FloatTensor<B>, grad: FloatTensor<B>) -> FloatTensor<B> {
        match self {
            KeepsInput::Relu => B::relu_grad(x, grad),
            KeepsInput::GeluExact => B::gelu_exact_grad(x, grad),
        }
    }

    /// The activation of `tensor` through autodiff, its input checkpointed for the backward.
    fn track<B: ActivationKernels, C: CheckpointStrategy>(
        self,
        tensor: FloatTensor<Autodiff<B, C>>,
    ) -> FloatTensor<Autodiff<B, C>> {
        match self
            .prepare::<C>([tensor.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let state = prep.checkpoint(&tensor);
                prep.finish(state, self.forward::<B>(tensor.into_primitive()))
            }
            OpsKind::UnTracked(prep) => prep.finish(self.forward::<B>(tensor.into_primitive())),
        }
    }
}

impl<B: ActivationKernels> Backward<B, 1> for KeepsInput {
    type State = NodeId;

    fn backward(self, ops: Ops<NodeId, 1>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
        let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(ops.state);
        let grad = grads.consume::<B>(&ops.node);
        if let Some(node) = &ops.parents[0] {
            grads.register::<B>(node.id, self.grad::<B>(x, grad));
        }
    }
}

impl<B: ActivationKernels, C: CheckpointStrategy> ActivationKernels for Autodiff<B, C> {
    fn relu_forward(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        KeepsInput::Relu.track::<B, C>(tensor)
    }

    fn gelu_exact(tensor: FloatTensor<Self>) -> FloatTensor<Self> {
        KeepsInput::GeluExact.track::<B, C>(tensor)
    }
}

/// The ReLU of every element through the backend's [`ActivationKernels`] (burn's
/// `activation::relu`, its gradient PyTorch's own on LibTorch).
pub fn relu<const D: usize>(tensor: Tensor<D>) -> Tensor<D> {
    Tensor::from_dispatch(
        <burn::backend::Dispatch as ActivationKernels>::relu_forward(tensor.into_dispatch()),
    )
}

/// The exact GELU of every element through the backend's [`ActivationKernels`] (burn's
/// `activation::gelu`, faster on flex).
pub fn gelu<const D: usize>(tensor: Tensor<D>) -> Tensor<D> {
    Tensor::from_dispatch(<burn::backend::Dispatch as ActivationKernels>::gelu_exact(
        tensor.into_dispatch(),
    ))
}

/// `softmax(scale · x)` over the last axis through the backend's [`ActivationKernels`] (burn's
/// `activation::softmax` of the scaled tensor, faster on flex).
pub fn softmax_last<const D: usize>(tensor: Tensor<D>, scale: f64) -> Tensor<D> {
    Tensor::from_dispatch(
        <burn::backend::Dispatch as ActivationKernels>::softmax_last(tensor.into_dispatch(), scale),
    )
}
