//! The activation kernels against burn's own GELU and softmax on each backend: strided inputs,
//! a last axis of odd length, and, through autodiff, the same gradients as burn's.

use burn::tensor::activation::{gelu as burn_gelu, softmax};
use burn::tensor::{Distribution, Tensor};
use cotnav_kernels::{gelu, softmax_last};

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
