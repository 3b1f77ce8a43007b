//! The network layers that run on these kernels: the same parameters, record field names and
//! initialisation as burn-nn's `Conv2d` and `BatchNorm` (so checkpoints, the PyTorch weight
//! loaders and the ONNX exporter see no difference), with a forward pass through
//! [`ConvKernels`](crate::ConvKernels).

use crate::batch_norm::{batch_norm_eval, batch_norm_train};
use crate::conv::conv2d;
use burn::module::{Flag, Module, Param, RunningState};
use burn::nn::PaddingConfig2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::Tensor;

/// A 2-D convolution layer (burn-nn's `Conv2d`, same record): `weight [c_out, c_in / groups,
/// k_h, k_w]`, optional `bias [c_out]`.
#[derive(Module, Debug)]
pub struct Conv2d {
    /// The kernel.
    pub weight: Param<Tensor<4>>,
    /// The bias, if the layer has one.
    pub bias: Option<Param<Tensor<1>>>,
    /// Stride (rows, columns).
    pub stride: [usize; 2],
    /// Kernel size (rows, columns).
    pub kernel_size: [usize; 2],
    /// Dilation (rows, columns).
    pub dilation: [usize; 2],
    /// Channel groups.
    pub groups: usize,
    /// Padding rule.
    #[module(skip)]
    pub padding: PaddingConfig2d,
}

/// Padding (before, after) along one axis for `Same` output size ceil(size / stride), the rule
/// burn-nn's `PaddingConfig2d::Same` applies (the extra pixel of an odd total goes after).
fn same_padding(kernel: usize, stride: usize, size: usize) -> (usize, usize) {
    let out = size.div_ceil(stride);
    let total = if out > 0 {
        ((out - 1) * stride + kernel).saturating_sub(size)
    } else {
        0
    };
    (total / 2, total - total / 2)
}

impl From<burn::nn::conv::Conv2d> for Conv2d {
    /// The layer burn-nn's `Conv2dConfig::init` made, parameters moved over unchanged.
    fn from(conv: burn::nn::conv::Conv2d) -> Self {
        Conv2d {
            weight: conv.weight,
            bias: conv.bias,
            stride: conv.stride,
            kernel_size: conv.kernel_size,
            dilation: conv.dilation,
            groups: conv.groups,
            padding: conv.padding,
        }
    }
}

impl Conv2d {
    /// Applies the convolution to `input [n, c_in, h, w]`.
    pub fn forward(&self, input: Tensor<4>) -> Tensor<4> {
        let [_, _, height, width] = input.dims();
        let (rows, columns) = match self.padding {
            PaddingConfig2d::Valid => ((0, 0), (0, 0)),
            PaddingConfig2d::Same => (
                same_padding(self.kernel_size[0], self.stride[0], height),
                same_padding(self.kernel_size[1], self.stride[1], width),
            ),
            PaddingConfig2d::Explicit(top, left, bottom, right) => ((top, bottom), (left, right)),
        };
        let options =
            ConvOptions::new_with_padding(self.stride, [rows, columns], self.dilation, self.groups);
        conv2d(
            input,
            self.weight.val(),
            self.bias.as_ref().map(Param::val),
            options,
        )
    }
}

/// Batch normalisation over the channels of `[n, c, ...]` (burn-nn's `BatchNorm`, same record):
/// batch statistics while training on an autodiff device, running statistics otherwise. The
/// running variance takes the unbiased batch variance, as PyTorch's `BatchNorm2d` does.
#[derive(Module, Debug)]
pub struct BatchNorm {
    /// Per-channel scale.
    pub gamma: Param<Tensor<1>>,
    /// Per-channel shift.
    pub beta: Param<Tensor<1>>,
    /// Whether the layer trains (off when frozen), burn-nn's flag.
    pub training: Param<Flag>,
    /// Running mean of the batch means.
    pub running_mean: RunningState<Tensor<1>>,
    /// Running mean of the unbiased batch variances.
    pub running_var: RunningState<Tensor<1>>,
    /// Weight of a new batch in the running statistics.
    pub momentum: f64,
    /// Added to the variance before its square root.
    pub epsilon: f64,
}

impl From<burn::nn::BatchNorm> for BatchNorm {
    /// The layer burn-nn's `BatchNormConfig::init` made, state moved over unchanged.
    fn from(bn: burn::nn::BatchNorm) -> Self {
        BatchNorm {
            gamma: bn.gamma,
            beta: bn.beta,
            training: bn.training,
            running_mean: bn.running_mean,
            running_var: bn.running_var,
            momentum: bn.momentum,
            epsilon: bn.epsilon,
        }
    }
}

impl BatchNorm {
    /// Normalises `input [n, c, ...]`.
    pub fn forward<const D: usize>(&self, input: Tensor<D>) -> Tensor<D> {
        let device = input.device();
        if !(device.is_autodiff() && self.training.is_enabled()) {
            return batch_norm_eval(
                input,
                self.gamma.val(),
                self.beta.val(),
                self.running_mean.value().to_device(&device),
                self.running_var.value().to_device(&device),
                self.epsilon,
            );
        }
        let dims = input.dims();
        let count = dims[0] * dims[2..].iter().product::<usize>();
        let (output, mean, variance) =
            batch_norm_train(input, self.gamma.val(), self.beta.val(), self.epsilon);
        let unbiased = count as f64 / count.saturating_sub(1).max(1) as f64;
        let blend = |running: Tensor<1>, batch: Tensor<1>| {
            running
                .to_device(&device)
                .mul_scalar(1.0 - self.momentum)
                .add(batch.mul_scalar(self.momentum))
                .detach()
        };
        self.running_mean
            .update(blend(self.running_mean.value_sync(), mean));
        self.running_var.update(blend(
            self.running_var.value_sync(),
            variance.mul_scalar(unbiased),
        ));
        output
    }
}
