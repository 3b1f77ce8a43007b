//! The batch-norm kernels against burn's own batch norm on the same backend: training output,
//! batch statistics, the input, gamma and beta gradients of a random loss, and evaluation.

use burn::tensor::module::{batch_norm as burn_batch_norm, batch_norm_train as burn_train};
use burn::tensor::{Device, Distribution, Tensor};
use cotnav_kernels::{batch_norm_eval, batch_norm_train};

use crate::common::devices;

fn relative_error<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
    let (a, b) = (a.flatten::<1>(0, D - 1), b.flatten::<1>(0, D - 1));
    let scale = b.clone().abs().max().into_scalar::<f32>().max(1e-6);
    (a - b).abs().max().into_scalar::<f32>() / scale
}

#[test]
fn kernels_match_burns_batch_norm_and_its_gradients() {
    for (backend, device) in devices() {
        check(backend, device.autodiff());
    }
}

fn check(backend: &str, device: Device) {
    for shape in [[3, 5, 7, 9], [1, 4, 6, 5], [5, 16, 1, 1], [3, 3, 17, 13]] {
        let x = Tensor::<4>::random(shape, Distribution::Normal(0.7, 2.0), &device).require_grad();
        let c = shape[1];
        let gamma =
            Tensor::<1>::random([c], Distribution::Normal(1.0, 0.5), &device).require_grad();
        let beta = Tensor::<1>::random([c], Distribution::Normal(0.0, 0.5), &device).require_grad();
        let reference = burn_train(x.clone(), gamma.clone(), beta.clone(), 1e-5);
        let (y, mean, variance) = batch_norm_train(x.clone(), gamma.clone(), beta.clone(), 1e-5);
        assert!(
            relative_error(y.clone(), reference.output.clone()) < 1e-5,
            "{backend} {shape:?}: output"
        );
        assert!(
            relative_error(mean.clone(), reference.mean.clone()) < 1e-5,
            "{backend} {shape:?}: mean"
        );
        assert!(
            relative_error(variance.clone(), reference.variance.clone()) < 1e-5,
            "{backend} {shape:?}: var"
        );
        let r = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
        let grads_ref = (reference.output * r.clone()).sum().backward();
        let grads = (y * r).sum().backward();
        for (name, t) in [("gamma", &gamma), ("beta", &beta)] {
            let e = relative_error(t.grad(&grads).unwrap(), t.grad(&grads_ref).unwrap());
            assert!(e < 1e-4, "{backend} {shape:?}: {name} gradient off by {e}");
        }
        let e = relative_error(x.grad(&grads).unwrap(), x.grad(&grads_ref).unwrap());
        assert!(e < 1e-4, "{backend} {shape:?}: input gradient off by {e}");

        let x = x.inner();
        let [gamma, beta, mean, variance] = [gamma, beta, mean, variance].map(|t| t.inner());
        let variance = variance.abs() + 0.1;
        let ours = batch_norm_eval(
            x.clone(),
            gamma.clone(),
            beta.clone(),
            mean.clone(),
            variance.clone(),
            1e-5,
        );
        let theirs = burn_batch_norm(x, gamma, beta, mean, variance, 1e-5);
        assert!(
            relative_error(ours, theirs) < 1e-5,
            "{backend} {shape:?}: evaluation"
        );
    }
}
