//! Bilinear resampling (`align_corners = false`, PyTorch's `F.interpolate(..., mode="bilinear")`)
//! as a backend-extension operation with a backward of its own: the SegFormer-style decoders
//! resize every stage to the first one's size and their output to the input's (§III-E's
//! transformers), and DFormer's attention resizes its pooled branch. flex runs cotnav's kernel,
//! whose taps are computed once per row and column (flex's own resampling was 7 % of
//! AsymFormer B0_T's inference at 480x640); every other backend, LibTorch's
//! `upsample_bilinear2d` among them, and the ONNX exporter's capture backend (a `Resize` node)
//! run burn's own.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::NodeId;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Capture, Flex};
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::Tensor;

/// burn's options for the resampling these kernels compute: bilinear, `align_corners = false`.
pub(crate) fn bilinear_options() -> InterpolateOptions {
    InterpolateOptions::new(InterpolateMode::Bilinear).with_align_corners(false)
}

/// The bilinear resampling kernels of one backend. The default bodies are burn's own
/// `interpolate` and `interpolate_backward`.
#[backend_extension(Autodiff, Flex, LibTorch: cfg(feature = "tch"), Capture)]
pub trait ResizeKernels: Backend {
    /// `x [n, c, h, w]` resampled bilinearly to `size` (`[h_out, w_out]`) with half-pixel
    /// centres (`align_corners = false`).
    fn bilinear_resize(x: FloatTensor<Self>, size: [usize; 2]) -> FloatTensor<Self> {
        Self::interpolate(x, size, bilinear_options())
    }

    /// The gradient of [`ResizeKernels::bilinear_resize`] with respect to `x`, given the
    /// output's (`grad [n, c, h_out, w_out]`).
    fn bilinear_resize_grad(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        size: [usize; 2],
    ) -> FloatTensor<Self> {
        Self::interpolate_backward(x, grad, size, bilinear_options())
    }
}

impl ResizeKernels for Capture {}

impl ResizeKernels for Flex {
    fn bilinear_resize(x: FloatTensor<Self>, size: [usize; 2]) -> FloatTensor<Self> {
        crate::flex::bilinear_resize(x, size)
    }

    fn bilinear_resize_grad(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        size: [usize; 2],
    ) -> FloatTensor<Self> {
        crate::flex::bilinear_resize_grad(x, grad, size)
    }
}

/// The backward of bilinear resampling; it keeps the checkpointed input (for its shape, as
/// burn's own backward does) and the output size.
#[derive(Debug)]
struct BilinearResize;

impl<B: ResizeKernels> Backward<B, 1> for BilinearResize {
    type State = (NodeId, [usize; 2]);

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let (x, size) = ops.state;
        let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x);
        let grad = grads.consume::<B>(&ops.node);
        if let Some(node) = &ops.parents[0] {
            grads.register::<B>(node.id, B::bilinear_resize_grad(x, grad, size));
        }
    }
}

impl<B: ResizeKernels, C: CheckpointStrategy> ResizeKernels for Autodiff<B, C> {
    fn bilinear_resize(x: FloatTensor<Self>, size: [usize; 2]) -> FloatTensor<Self> {
        match BilinearResize
            .prepare::<C>([x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let state = prep.checkpoint(&x);
                prep.finish((state, size), B::bilinear_resize(x.into_primitive(), size))
            }
            OpsKind::UnTracked(prep) => prep.finish(B::bilinear_resize(x.into_primitive(), size)),
        }
    }
}

/// `x [n, c, h, w]` resampled bilinearly to `size` with `align_corners = false` through the
/// backend's [`ResizeKernels`] (burn's `interpolate` in bilinear mode, faster on flex).
pub fn resize_bilinear(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    Tensor::from_dispatch(<burn::backend::Dispatch as ResizeKernels>::bilinear_resize(
        x.into_dispatch(),
        size,
    ))
}
