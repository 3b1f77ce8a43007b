//! The LibTorch backend's kernels: ATen's native convolution backward, batch norm and an
//! in-place AdamW step, through the C++ shim `shim/aten_native.cpp` (built by build.rs with the
//! `tch` feature). The forward convolution is burn-tch's own, already `at::conv2d`.

use crate::activation::ActivationKernels;
use crate::adamw::{self, AdamWKernels, AdamWStep};
use crate::attention::AttentionKernels;
use crate::batch_norm::BatchNormKernels;
use crate::conv::ConvKernels;
use crate::resize::ResizeKernels;
use burn::backend::libtorch::TchTensor;
use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::LibTorch;
use burn::tensor::ops::ConvOptions;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::ptr::null_mut;

/// Whether this build links LibTorch's CUDA kernels (libtorch_cuda): built against a CUDA
/// LibTorch (`scripts/setup-libtorch.sh --cuda`), not the slim CPU one.
pub fn links_cuda() -> bool {
    // SAFETY: the shim's function takes nothing and only returns an address.
    !unsafe { cotnav_cuda_anchor() }.is_null()
}

/// The CUDA devices this LibTorch sees: none with a CPU build of LibTorch (the slim install of
/// scripts/setup-libtorch.sh) or on a machine without an NVIDIA GPU.
pub fn cuda_devices() -> usize {
    if !links_cuda() {
        return 0;
    }
    usize::try_from(tch::Cuda::device_count()).unwrap_or(0)
}

/// An `at::Tensor*` as the shim takes it.
type Raw = *mut c_void;

unsafe extern "C" {
    fn cotnav_cuda_anchor() -> *mut c_void;
    fn cotnav_convolution_backward(
        grad_output: Raw,
        input: Raw,
        weight: Raw,
        stride: *const i64,
        padding: *const i64,
        dilation: *const i64,
        groups: i64,
        want_input: c_int,
        want_weight: c_int,
        grad_input: *mut Raw,
        grad_weight: *mut Raw,
    ) -> *mut c_char;
    fn cotnav_batch_norm_train(
        input: Raw,
        gamma: Raw,
        beta: Raw,
        eps: f64,
        output: *mut Raw,
        mean: *mut Raw,
        invstd: *mut Raw,
    ) -> *mut c_char;
    fn cotnav_batch_norm_backward(
        grad_output: Raw,
        input: Raw,
        gamma: Raw,
        mean: Raw,
        invstd: Raw,
        eps: f64,
        grad_input: *mut Raw,
        grad_gamma: *mut Raw,
        grad_beta: *mut Raw,
    ) -> *mut c_char;
    fn cotnav_adamw_step(
        param: Raw,
        grad: Raw,
        m: Raw,
        v: Raw,
        lr: f64,
        beta_1: f64,
        beta_2: f64,
        eps: f64,
        weight_decay: f64,
        time: i64,
    ) -> *mut c_char;
    fn free(pointer: *mut c_void);
}

/// The shim's view of a tensor (read only on its side unless the call says otherwise).
fn raw(tensor: &tch::Tensor) -> Raw {
    tensor.as_ptr() as Raw
}

/// Panics with ATen's message if the shim reported an error (as burn-tch does on tch errors:
/// a backend operation has no error channel).
fn check(error: *mut c_char, what: &str) {
    if error.is_null() {
        return;
    }
    // SAFETY: the shim returns a NUL-terminated strdup'd string, freed here once.
    let message = unsafe {
        let text = CStr::from_ptr(error).to_string_lossy().into_owned();
        free(error as *mut c_void);
        text
    };
    panic!("{what}: {message}");
}

/// Takes ownership of a tensor the shim allocated.
fn owned(pointer: Raw) -> TchTensor {
    assert!(!pointer.is_null(), "kernels: the shim returned no tensor");
    // SAFETY: the shim hands over a `new at::Tensor`, which tch frees on drop.
    TchTensor::new(unsafe { tch::Tensor::from_ptr(pointer as *mut _) })
}

/// One of the two gradients of `at::convolution_backward`, or None for asymmetric padding,
/// which ATen's convolution does not take (burn's generic gradient runs then).
fn convolution_grad(
    x: &TchTensor,
    weight: &TchTensor,
    output_grad: &TchTensor,
    options: &ConvOptions<2>,
    input: bool,
) -> Option<TchTensor> {
    if options.is_asymmetric() {
        return None;
    }
    let to_i64 = |v: [usize; 2]| v.map(|v| v as i64);
    let (stride, padding, dilation) = (
        to_i64(options.stride),
        to_i64(options.padding_begin()),
        to_i64(options.dilation),
    );
    let (mut grad_input, mut grad_weight) = (null_mut(), null_mut());
    // SAFETY: valid tensors and 2-element arrays; the shim writes only the requested output.
    let error = unsafe {
        cotnav_convolution_backward(
            raw(&output_grad.tensor),
            raw(&x.tensor),
            raw(&weight.tensor),
            stride.as_ptr(),
            padding.as_ptr(),
            dilation.as_ptr(),
            options.groups as i64,
            input as c_int,
            !input as c_int,
            &mut grad_input,
            &mut grad_weight,
        )
    };
    check(error, "at::convolution_backward");
    Some(owned(if input { grad_input } else { grad_weight }))
}

impl ConvKernels for LibTorch {
    fn conv2d_input_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        convolution_grad(&x, &weight, &output_grad, &options, true)
            .unwrap_or_else(|| Self::conv2d_x_backward(x, weight, output_grad, options))
    }

    fn conv2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        convolution_grad(&x, &weight, &output_grad, &options, false)
            .unwrap_or_else(|| Self::conv2d_weight_backward(x, weight, output_grad, options))
    }
}

impl ActivationKernels for LibTorch {
    fn relu_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        // PyTorch's ReLU backward: one vectorised pass, where burn's generic formula (a
        // comparison, then ATen's scalar masked_fill) took 5 % of U-Net tiny's step.
        TchTensor::new(x.tensor.threshold_backward(&grad.tensor, 0.0))
    }
}

impl ResizeKernels for LibTorch {}

impl AttentionKernels for LibTorch {
    fn scaled_dot_product_attention(
        query: FloatTensor<Self>,
        key: FloatTensor<Self>,
        value: FloatTensor<Self>,
        scale: f64,
    ) -> FloatTensor<Self> {
        // ATen's CPU flash attention takes values as wide as the queries only (else it runs
        // the unfused formula): narrower values are padded with zeros, whose outputs are zero
        // and cut off again, as the official AsymFormer's cross-modal attention does.
        let (width, value_width) = (query.tensor.size()[3], value.tensor.size()[3]);
        let value = if value_width < width {
            value.tensor.constant_pad_nd([0, width - value_width])
        } else {
            value.tensor
        };
        let out = tch::Tensor::scaled_dot_product_attention(
            &query.tensor,
            &key.tensor,
            &value,
            None::<tch::Tensor>,
            0.0,
            false,
            scale,
            false,
        );
        TchTensor::new(if value_width < width {
            out.narrow(3, 0, value_width)
        } else {
            out
        })
    }
}

impl BatchNormKernels for LibTorch {
    fn batch_norm_train_forward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let (mut output, mut mean, mut invstd) = (null_mut(), null_mut(), null_mut());
        // SAFETY: valid tensors; the shim writes three new tensors.
        let error = unsafe {
            cotnav_batch_norm_train(
                raw(&x.tensor),
                raw(&gamma.tensor),
                raw(&beta.tensor),
                epsilon,
                &mut output,
                &mut mean,
                &mut invstd,
            )
        };
        check(error, "at::native_batch_norm");
        // ATen keeps 1 / sqrt(var + eps); the interface (and the running statistics) want var.
        let invstd = owned(invstd).tensor;
        let variance = invstd.pow_tensor_scalar(-2.0) - epsilon;
        (owned(output), owned(mean), TchTensor::new(variance))
    }

    fn batch_norm_train_grad(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let invstd = (&variance.tensor + epsilon).rsqrt();
        let (mut dx, mut dgamma, mut dbeta) = (null_mut(), null_mut(), null_mut());
        // SAFETY: valid tensors; the shim writes three new tensors.
        let error = unsafe {
            cotnav_batch_norm_backward(
                raw(&output_grad.tensor),
                raw(&x.tensor),
                raw(&gamma.tensor),
                raw(&mean.tensor),
                raw(&invstd),
                epsilon,
                &mut dx,
                &mut dgamma,
                &mut dbeta,
            )
        };
        check(error, "at::native_batch_norm_backward");
        (owned(dx), owned(dgamma), owned(dbeta))
    }

    fn batch_norm_eval(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
    ) -> FloatTensor<Self> {
        TchTensor::new(x.tensor.batch_norm(
            Some(&gamma.tensor),
            Some(&beta.tensor),
            Some(&mean.tensor),
            Some(&variance.tensor),
            false,
            0.0,
            epsilon,
            true,
        ))
    }
}

impl AdamWKernels for LibTorch {
    fn adamw_step(
        mut param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        mut moment_1: FloatTensor<Self>,
        mut moment_2: FloatTensor<Self>,
        step: AdamWStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        let shapes_match = param.tensor.size() == grad.tensor.size()
            && param.tensor.size() == moment_1.tensor.size()
            && param.tensor.size() == moment_2.tensor.size();
        if !(shapes_match && param.can_mut() && moment_1.can_mut() && moment_2.can_mut()) {
            return adamw::reference::<Self>(param, grad, moment_1, moment_2, step);
        }
        // SAFETY: param and both moments are uniquely owned (no other tensor sees their
        // storage), so updating them in place is unobservable elsewhere.
        let error = unsafe {
            cotnav_adamw_step(
                param.tensor.as_mut_ptr() as Raw,
                raw(&grad.tensor),
                moment_1.tensor.as_mut_ptr() as Raw,
                moment_2.tensor.as_mut_ptr() as Raw,
                step.lr,
                step.beta_1 as f64,
                step.beta_2 as f64,
                step.epsilon as f64,
                step.weight_decay as f64,
                step.time as i64,
            )
        };
        check(error, "AdamW step");
        (param, moment_1, moment_2)
    }
}
