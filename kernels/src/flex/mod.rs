//! The flex backend's kernels: f32 tensors are read as contiguous slices and the results written
//! as new contiguous tensors; any other dtype runs burn's own operations.

pub mod activation;
pub mod adamw;
pub mod batch_norm;
pub mod conv;
pub mod matmul;
pub mod resize;

use crate::resize::bilinear_options;
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::ops::{ActivationOps, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Bytes, DType, Flex, TensorMetadata};
use burn::tensor::ops::ConvOptions;
use burn::tensor::Shape;
use conv::Geometry;

/// The tensor as a contiguous f32 tensor (a copy only if its layout is strided).
fn contiguous(tensor: FlexTensor) -> FlexTensor {
    if tensor.is_contiguous() && tensor.layout().start_offset() == 0 {
        tensor
    } else {
        tensor.to_contiguous()
    }
}

/// The values of a contiguous f32 tensor.
fn values(tensor: &FlexTensor) -> &[f32] {
    tensor
        .as_slice::<f32>()
        .expect("kernels: a contiguous f32 tensor")
}

/// A contiguous f32 tensor of `shape` holding `values`.
fn tensor(values: Vec<f32>, shape: impl Into<Shape>) -> FlexTensor {
    FlexTensor::new(
        Bytes::from_elems(values),
        Layout::contiguous(shape.into()),
        DType::F32,
    )
}

/// Whether every tensor is f32, the dtype these kernels compute in.
fn all_f32(tensors: &[&FlexTensor]) -> bool {
    tensors.iter().all(|t| t.dtype() == DType::F32)
}

/// The exact GELU of an f32 tensor eight lanes at a time, flex's own otherwise.
pub fn gelu(x: FloatTensor<Flex>) -> FloatTensor<Flex> {
    if !all_f32(&[&x]) {
        return Flex::gelu(x);
    }
    let x = contiguous(x);
    let y = activation::gelu(values(&x));
    tensor(y, x.shape())
}

/// The gradient through the exact GELU of f32 `x`, given the output's, eight lanes at a time;
/// flex's own `gelu_backward` for other dtypes or shapes that differ.
pub fn gelu_grad(x: FloatTensor<Flex>, grad: FloatTensor<Flex>) -> FloatTensor<Flex> {
    if !all_f32(&[&x, &grad]) || x.shape() != grad.shape() {
        return Flex::gelu_backward(x, grad);
    }
    let (x, grad) = (contiguous(x), contiguous(grad));
    let dx = activation::gelu_grad(values(&x), values(&grad));
    tensor(dx, x.shape())
}

/// `softmax(scale · x)` over the last axis of an f32 tensor, row by row eight lanes at a time;
/// flex's own softmax of the scaled tensor otherwise.
pub fn softmax_last(x: FloatTensor<Flex>, scale: f64) -> FloatTensor<Flex> {
    if !all_f32(&[&x]) {
        return crate::activation::burn_softmax_last::<Flex>(x, scale);
    }
    let x = contiguous(x);
    let row = x.shape()[x.shape().num_dims() - 1];
    let y = activation::softmax_rows(values(&x), row, scale as f32);
    tensor(y, x.shape())
}

/// Bilinear resampling (`align_corners = false`) of an f32 `[n, c, h, w]` tensor to `size` with
/// each row's and column's taps computed once; flex's own otherwise.
pub fn bilinear_resize(x: FloatTensor<Flex>, size: [usize; 2]) -> FloatTensor<Flex> {
    if !all_f32(&[&x]) || x.shape().num_dims() != 4 {
        return Flex::interpolate(x, size, bilinear_options());
    }
    let x = contiguous(x);
    let [n, c, h, w] = x.shape().dims();
    let y = resize::forward(values(&x), n * c, h, w, size);
    tensor(y, [n, c, size[0], size[1]])
}

/// The gradient of [`bilinear_resize`] with respect to `x` (of which only the shape is read),
/// given the output's; flex's own `interpolate_backward` otherwise.
pub fn bilinear_resize_grad(
    x: FloatTensor<Flex>,
    grad: FloatTensor<Flex>,
    size: [usize; 2],
) -> FloatTensor<Flex> {
    let (shape, grad_shape) = (x.shape(), grad.shape());
    let fits = shape.num_dims() == 4
        && grad_shape[..] == [shape[0], shape[1], size[0], size[1]]
        && all_f32(&[&x, &grad]);
    if !fits {
        return Flex::interpolate_backward(x, grad, size, bilinear_options());
    }
    let [n, c, h, w] = shape.dims();
    let dy = contiguous(grad);
    tensor(
        resize::backward(values(&dy), n * c, h, w, size),
        [n, c, h, w],
    )
}

/// The forward convolution (im2col + GEMM) for f32 other than depthwise, flex's own otherwise.
pub fn conv2d_forward(
    x: FloatTensor<Flex>,
    weight: FloatTensor<Flex>,
    bias: Option<FloatTensor<Flex>>,
    options: ConvOptions<2>,
) -> FloatTensor<Flex> {
    // flex's own forward has a direct path for depthwise convolutions (one input channel per
    // group), faster than a GEMM per channel.
    let depthwise = options.groups > 1 && weight.shape()[1] == 1;
    if depthwise
        || !all_f32(&[&x, &weight])
        || bias.as_ref().is_some_and(|b| b.dtype() != DType::F32)
    {
        return Flex::conv2d(x, weight, bias, options);
    }
    let g = Geometry::new(x.shape().dims(), weight.shape().dims(), &options);
    let (x, weight) = (contiguous(x), contiguous(weight));
    let bias = bias.map(contiguous);
    let y = conv::forward(&g, values(&x), values(&weight), bias.as_ref().map(values));
    tensor(y, g.output_shape())
}

/// The input gradient (GEMM + col2im) for f32, burn's generic one otherwise.
pub fn conv2d_input_grad(
    x: FloatTensor<Flex>,
    weight: FloatTensor<Flex>,
    output_grad: FloatTensor<Flex>,
    options: ConvOptions<2>,
) -> FloatTensor<Flex> {
    if !all_f32(&[&x, &weight, &output_grad]) {
        return Flex::conv2d_x_backward(x, weight, output_grad, options);
    }
    let shape = x.shape().dims();
    let g = Geometry::new(shape, weight.shape().dims(), &options);
    let (weight, dy) = (contiguous(weight), contiguous(output_grad));
    tensor(conv::input_grad(&g, values(&weight), values(&dy)), shape)
}

/// The weight gradient (output gradient times im2col) for f32, burn's generic one otherwise.
pub fn conv2d_weight_grad(
    x: FloatTensor<Flex>,
    weight: FloatTensor<Flex>,
    output_grad: FloatTensor<Flex>,
    options: ConvOptions<2>,
) -> FloatTensor<Flex> {
    if !all_f32(&[&x, &weight, &output_grad]) {
        return Flex::conv2d_weight_backward(x, weight, output_grad, options);
    }
    let shape = weight.shape().dims();
    let g = Geometry::new(x.shape().dims(), shape, &options);
    let (x, dy) = (contiguous(x), contiguous(output_grad));
    tensor(conv::weight_grad(&g, values(&x), values(&dy)), shape)
}

/// Batch norm in training: the output, and the batch mean and biased variance per channel.
pub fn batch_norm_train(
    x: FloatTensor<Flex>,
    gamma: FloatTensor<Flex>,
    beta: FloatTensor<Flex>,
    epsilon: f64,
) -> (FloatTensor<Flex>, FloatTensor<Flex>, FloatTensor<Flex>) {
    if !all_f32(&[&x, &gamma, &beta]) {
        let r = Flex::batch_norm_train(x, gamma, beta, epsilon);
        return (r.output, r.mean, r.variance);
    }
    let shape = x.shape();
    let planes = batch_norm::Planes::of(&shape);
    let (x, gamma, beta) = (contiguous(x), contiguous(gamma), contiguous(beta));
    let (mean, var) = batch_norm::statistics(&planes, values(&x));
    let (scale, shift) = batch_norm::fold(values(&gamma), values(&beta), &mean, &var, epsilon);
    let y = batch_norm::affine(&planes, values(&x), &scale, &shift);
    let c = planes.channels;
    (tensor(y, shape), tensor(mean, [c]), tensor(var, [c]))
}

/// The gradients `(dx, dgamma, dbeta)` of batch norm in training.
pub fn batch_norm_train_grad(
    x: FloatTensor<Flex>,
    gamma: FloatTensor<Flex>,
    mean: FloatTensor<Flex>,
    variance: FloatTensor<Flex>,
    epsilon: f64,
    output_grad: FloatTensor<Flex>,
) -> (FloatTensor<Flex>, FloatTensor<Flex>, FloatTensor<Flex>) {
    if !all_f32(&[&x, &gamma, &mean, &variance, &output_grad]) {
        let r = Flex::batch_norm_train_backward(x, gamma, mean, variance, epsilon, output_grad);
        return (r.x_grad, r.gamma_grad, r.beta_grad);
    }
    let shape = x.shape();
    let planes = batch_norm::Planes::of(&shape);
    let [x, gamma, mean, variance, dy] = [x, gamma, mean, variance, output_grad].map(contiguous);
    let (dx, dgamma, dbeta) = batch_norm::backward(
        &planes,
        values(&x),
        values(&dy),
        values(&gamma),
        values(&mean),
        values(&variance),
        epsilon,
    );
    let c = planes.channels;
    (tensor(dx, shape), tensor(dgamma, [c]), tensor(dbeta, [c]))
}

/// Batch norm with given statistics (evaluation): one pass of `x * scale + shift`.
pub fn batch_norm_eval(
    x: FloatTensor<Flex>,
    gamma: FloatTensor<Flex>,
    beta: FloatTensor<Flex>,
    mean: FloatTensor<Flex>,
    variance: FloatTensor<Flex>,
    epsilon: f64,
) -> FloatTensor<Flex> {
    if !all_f32(&[&x, &gamma, &beta, &mean, &variance]) {
        return Flex::batch_norm(x, gamma, beta, mean, variance, epsilon);
    }
    let shape = x.shape();
    let planes = batch_norm::Planes::of(&shape);
    let [x, gamma, beta, mean, variance] = [x, gamma, beta, mean, variance].map(contiguous);
    let (scale, shift) = batch_norm::fold(
        values(&gamma),
        values(&beta),
        values(&mean),
        values(&variance),
        epsilon,
    );
    tensor(
        batch_norm::affine(&planes, values(&x), &scale, &shift),
        shape,
    )
}

/// AdamW's step on flex: [`adamw_step`] in place of burn's passes.
impl crate::adamw::AdamWKernels for Flex {
    fn adamw_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: crate::adamw::AdamWStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        adamw_step(param, grad, moment_1, moment_2, step)
    }
}

/// One fused AdamW pass over f32 buffers, written into the parameter's and moments' own
/// buffers where flex owns them alone (else into new ones); burn's formula otherwise.
pub fn adamw_step(
    param: FloatTensor<Flex>,
    grad: FloatTensor<Flex>,
    moment_1: FloatTensor<Flex>,
    moment_2: FloatTensor<Flex>,
    step: crate::adamw::AdamWStep,
) -> (FloatTensor<Flex>, FloatTensor<Flex>, FloatTensor<Flex>) {
    let same = param.shape() == grad.shape()
        && param.shape() == moment_1.shape()
        && param.shape() == moment_2.shape();
    if !same || !all_f32(&[&param, &grad, &moment_1, &moment_2]) {
        return crate::adamw::reference::<Flex>(param, grad, moment_1, moment_2, step);
    }
    let [mut p, g, mut m, mut v] = [param, grad, moment_1, moment_2].map(contiguous);
    adamw::update(
        p.storage_mut::<f32>(),
        values(&g),
        m.storage_mut::<f32>(),
        v.storage_mut::<f32>(),
        &step,
    );
    (p, m, v)
}
