//! The bilinear resampling kernel against burn's `interpolate` (bilinear, align_corners =
//! false) on each backend: up, down and mixed sizes, a strided input, and, through autodiff,
//! the same gradient as burn's.

use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Distribution, Tensor};
use cotnav_kernels::resize_bilinear;

use crate::common::{devices, off};

/// (input `[n, c, h, w]` before the transpose of h and w, output size).
const CASES: [([usize; 4], [usize; 2]); 4] = [
    ([2, 3, 11, 7], [13, 29]),
    ([1, 4, 40, 30], [9, 17]),
    ([3, 2, 6, 33], [48, 5]),
    ([1, 1, 1, 1], [4, 6]),
];

/// burn's bilinear resampling of `x` to `size`.
fn burns(x: Tensor<4>, size: [usize; 2]) -> Tensor<4> {
    let options = InterpolateOptions::new(InterpolateMode::Bilinear)
        .with_align_corners(false)
        .with_output_size(size);
    interpolate(x, options)
}

#[test]
fn bilinear_resize_matches_burns_up_down_and_strided() {
    for (backend, device) in devices() {
        for (shape, size) in CASES {
            // Seen through a transpose of h and w: the kernel reads a strided tensor.
            let x =
                Tensor::<4>::random(shape, Distribution::Normal(0.0, 2.0), &device).swap_dims(2, 3);
            let ours = resize_bilinear(x.clone(), size);
            assert_eq!(ours.dims()[2..], size);
            let e = off(ours, burns(x, size));
            assert!(e <= 1e-6, "{backend} {shape:?} -> {size:?}: off by {e}");
        }
        // A constant stays that constant, at any size.
        let flat = Tensor::<4>::full([1, 2, 5, 3], 0.75, &device);
        let e = (resize_bilinear(flat, [11, 2]) - 0.75)
            .abs()
            .max()
            .into_scalar::<f32>();
        assert!(e <= 1e-7, "{backend}: a constant resampled is off by {e}");
    }
}

#[test]
fn bilinear_resize_trains_through_autodiff_with_burns_gradient() {
    for (backend, device) in devices() {
        let device = device.autodiff();
        for (shape, size) in CASES {
            let x =
                Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device).require_grad();
            let [n, c, _, _] = shape;
            let r = Tensor::<4>::random([n, c, size[0], size[1]], Distribution::Default, &device);
            // Times 2 after the resize: the kernel's gradient flows on through autodiff.
            let ours = resize_bilinear(x.clone(), size) * 2.0;
            let a = x.grad(&(ours * r.clone()).sum().backward()).unwrap();
            let b = x
                .grad(&(burns(x.clone(), size) * 2.0 * r).sum().backward())
                .unwrap();
            let scale = b.clone().abs().max().into_scalar::<f32>();
            let e = (a - b).abs().max().into_scalar::<f32>() / scale;
            assert!(
                scale > 0.0 && e < 1e-5,
                "{backend} {shape:?} -> {size:?}: gradient off by {e}"
            );
        }
    }
}
