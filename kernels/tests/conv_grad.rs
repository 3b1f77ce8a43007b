//! The convolution kernels against burn's own convolution on the same backend: outputs and the
//! input, weight and bias gradients of a random loss, for the shapes the networks use and odd
//! ones (stride 2, asymmetric padding, dilation, groups, batch 1 and 3).

use burn::tensor::module::conv2d as burn_conv2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Distribution, Tensor};
use cotnav_kernels::conv2d;

use crate::common::{devices, CASES};

/// Largest |a - b| relative to the largest |b|.
fn relative_error(a: Tensor<1>, b: Tensor<1>) -> f32 {
    let scale = b.clone().abs().max().into_scalar::<f32>().max(1e-6);
    (a - b).abs().max().into_scalar::<f32>() / scale
}

fn flat<const D: usize>(t: Tensor<D>) -> Tensor<1> {
    t.flatten(0, D - 1)
}

#[test]
fn kernels_match_burns_convolution_and_its_gradients() {
    for (backend, device) in devices() {
        check(backend, device.autodiff());
    }
}

fn check(backend: &str, device: Device) {
    for (i, (xs, ws, stride, padding, dilation, groups, has_bias)) in CASES.into_iter().enumerate()
    {
        let options = ConvOptions::new_with_padding(stride, padding, dilation, groups);
        let random =
            |shape: [usize; 4]| Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        let x = random(xs).require_grad();
        let w = random(ws).require_grad();
        let b = has_bias.then(|| {
            Tensor::<1>::random([ws[0]], Distribution::Normal(0.0, 1.0), &device).require_grad()
        });
        let reference = burn_conv2d(x.clone(), w.clone(), b.clone(), options.clone());
        let ours = conv2d(x.clone(), w.clone(), b.clone(), options.clone());
        assert_eq!(
            ours.dims(),
            reference.dims(),
            "{backend} case {i}: output shape"
        );
        let r = Tensor::<4>::random(reference.dims(), Distribution::Normal(0.0, 1.0), &device);
        assert!(
            relative_error(flat(ours.clone()), flat(reference.clone())) < 1e-5,
            "{backend} case {i}: output"
        );
        let grads_ref = (reference * r.clone()).sum().backward();
        let grads = (ours * r).sum().backward();
        let dx = relative_error(
            flat(x.grad(&grads).unwrap()),
            flat(x.grad(&grads_ref).unwrap()),
        );
        let dw = relative_error(
            flat(w.grad(&grads).unwrap()),
            flat(w.grad(&grads_ref).unwrap()),
        );
        assert!(dx < 1e-4, "{backend} case {i}: input gradient off by {dx}");
        assert!(dw < 1e-4, "{backend} case {i}: weight gradient off by {dw}");
        if let Some(b) = b {
            let db = relative_error(b.grad(&grads).unwrap(), b.grad(&grads_ref).unwrap());
            assert!(db < 1e-4, "{backend} case {i}: bias gradient off by {db}");
        }
    }
}
