//! The activation kernels against burn's own ReLU, GELU and softmax on each backend: strided
//! inputs, a last axis of odd length, and, through autodiff, the same gradients as burn's; the
//! ReLU's also against its definition, at inputs of exactly zero too.

use burn::tensor::activation::{gelu as burn_gelu, relu as burn_relu, softmax};
use burn::tensor::{Distribution, Tensor};
use cotnav_kernels::{gelu, relu, softmax_last};

use crate::common::{devices, off};

#[test]
fn gelu_and_softmax_match_burns_on_every_backend() {
    for (backend, device) in devices() {
        // [2, 3, 19, 29] seen through a transpose: the kernels read a strided tensor.
        let x = Tensor::<4>::random([2, 3, 29, 19], Distribution::Normal(0.0, 3.0), &device)
            .swap_dims(2, 3);
        let e = off(gelu(x.clone()), burn_gelu(x.clone()));
        assert!(e <= 1e-6, "{backend}: gelu off by {e}");
        for scale in [1.0, 0.125] {
            let ours = softmax_last(x.clone() * 10.0, scale);
            let e = off(ours.clone(), softmax(x.clone() * 10.0 * scale, 3));
            assert!(e <= 1e-6, "{backend}: softmax (scale {scale}) off by {e}");
            let sums = ours.sum_dim(3) - 1.0;
            let e = sums.abs().max().into_scalar::<f32>();
            assert!(e <= 1e-5, "{backend}: softmax rows sum to 1 ± {e}");
        }
    }
}

#[test]
fn gelu_and_softmax_train_through_autodiff_with_burns_gradients() {
    for (backend, device) in devices() {
        let device = device.autodiff();
        let x = Tensor::<4>::random([2, 3, 7, 13], Distribution::Normal(0.0, 2.0), &device)
            .require_grad();
        let r = Tensor::<4>::random([2, 3, 7, 13], Distribution::Normal(0.0, 1.0), &device);
        for (name, ours, burns) in [
            ("gelu", gelu(x.clone()), burn_gelu(x.clone())),
            (
                "softmax",
                softmax_last(x.clone(), 0.5),
                softmax(x.clone() * 0.5, 3),
            ),
        ] {
            let a = x.grad(&(ours * r.clone()).sum().backward()).unwrap();
            let b = x.grad(&(burns * r.clone()).sum().backward()).unwrap();
            let scale = b.clone().abs().max().into_scalar::<f32>();
            let e = (a - b).abs().max().into_scalar::<f32>() / scale;
            assert!(
                scale > 0.0 && e < 1e-5,
                "{backend}: {name} gradient off by {e}"
            );
        }
    }
}

#[test]
fn relu_and_its_gradient_are_exactly_burns_and_zero_at_zero() {
    let values = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
    for (backend, device) in devices() {
        let device = device.autodiff();
        let x = Tensor::<4>::random([2, 3, 13, 7], Distribution::Normal(0.0, 1.0), &device);
        // A third of the inputs exactly zero, seen through a transpose.
        let x = x
            .clone()
            .mask_fill(x.abs().lower_elem(0.43), 0.0)
            .swap_dims(2, 3)
            .require_grad();
        let r = Tensor::<4>::random([2, 3, 7, 13], Distribution::Normal(0.0, 1.0), &device);
        let ours = relu(x.clone());
        assert_eq!(
            values(ours.clone()),
            values(burn_relu(x.clone())),
            "{backend}"
        );
        let a = x.grad(&(ours * r.clone()).sum().backward()).unwrap();
        let b = x
            .grad(&(burn_relu(x.clone()) * r.clone()).sum().backward())
            .unwrap();
        let (a, b) = (values(a), values(b));
        assert_eq!(a, b, "{backend}: gradient");
        let (x, r) = (values(x.inner()), values(r.inner()));
        let zeros = x.iter().filter(|v| **v == 0.0).count();
        assert!(zeros > x.len() / 4, "{backend}: {zeros} zeros");
        for ((g, x), r) in a.iter().zip(&x).zip(&r) {
            assert_eq!(*g, if *x > 0.0 { *r } else { 0.0 }, "{backend} at {x}");
        }
    }
}
