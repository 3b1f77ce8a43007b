//! The kernels against PyTorch autograd (scripts/reference/kernels_reference.py, run in the test
//! Python environment of scripts/setup-python.sh or COTNAV_PYTHON): convolution outputs and
//! gradients, batch-norm gradients and running statistics after five training steps, ten AdamW
//! steps against torch.optim.AdamW, the exact GELU and its gradient, and bilinear resampling
//! and its gradient — on flex, and on LibTorch when built with `tch`.

use burn::module::Param;
use burn::optim::Optimizer;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use cotnav_kernels::{conv2d, gelu, resize_bilinear, BatchNorm, FusedAdamW};
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{devices, npy, repo, CASES};

/// The test environment's Python.
fn python() -> PathBuf {
    std::env::var_os("COTNAV_PYTHON").map_or_else(
        || {
            let venv = std::env::var_os("COTNAV_VENV").map_or_else(
                || PathBuf::from(std::env::var_os("HOME").unwrap()).join(".cache/cotnav-venv"),
                PathBuf::from,
            );
            venv.join("bin/python")
        },
        PathBuf::from,
    )
}

/// Runs the reference script into a fresh folder.
fn references() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let script = repo().join("scripts/reference/kernels_reference.py");
    let output = Command::new(python())
        .arg(&script)
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("the test Python runs: run scripts/setup-python.sh or set COTNAV_PYTHON");
    assert!(
        output.status.success(),
        "{}: {}",
        script.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    dir
}

fn load<const D: usize>(dir: &Path, name: &str, device: &Device) -> Tensor<D> {
    let (values, shape) = npy(&dir.join(format!("{name}.npy")));
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// Largest |ours - theirs| relative to the largest |theirs|.
fn relative_error<const D: usize>(ours: Tensor<D>, theirs: Tensor<D>) -> f32 {
    assert_eq!(ours.dims(), theirs.dims());
    let scale = theirs.clone().abs().max().into_scalar::<f32>().max(1e-6);
    (ours - theirs).abs().max().into_scalar::<f32>() / scale
}

#[test]
fn kernels_agree_with_pytorch_autograd() {
    let dir = references();
    let dir = dir.path();
    for (backend, device) in devices() {
        let ad = device.clone().autodiff();
        for (i, (_, _, stride, padding, dilation, groups, has_bias)) in
            CASES.into_iter().enumerate()
        {
            let get = |name: &str| load::<4>(dir, &format!("conv{i}_{name}"), &ad);
            let (x, w) = (get("x").require_grad(), get("w").require_grad());
            let b = has_bias.then(|| load::<1>(dir, &format!("conv{i}_b"), &ad).require_grad());
            let options = ConvOptions::new_with_padding(stride, padding, dilation, groups);
            let y = conv2d(x.clone(), w.clone(), b.clone(), options);
            assert!(
                relative_error(y.clone(), get("y")) < 1e-5,
                "{backend} conv {i}: output"
            );
            let grads = (y * get("r")).sum().backward();
            let dx = relative_error(
                x.grad(&grads).unwrap(),
                load(dir, &format!("conv{i}_dx"), &device),
            );
            let dw = relative_error(
                w.grad(&grads).unwrap(),
                load(dir, &format!("conv{i}_dw"), &device),
            );
            assert!(
                dx < 1e-4 && dw < 1e-4,
                "{backend} conv {i}: input {dx}, weight {dw}"
            );
            if let Some(b) = b {
                let db = relative_error(
                    b.grad(&grads).unwrap(),
                    load(dir, &format!("conv{i}_db"), &device),
                );
                assert!(db < 1e-4, "{backend} conv {i}: bias {db}");
            }
        }

        let mut bn: BatchNorm = burn::nn::BatchNormConfig::new(5).init(&ad).into();
        bn.gamma = Param::from_tensor(load(dir, "bn_gamma", &ad));
        bn.beta = Param::from_tensor(load(dir, "bn_beta", &ad));
        for step in 0..5 {
            let x = load::<4>(dir, &format!("bn_x{step}"), &ad).require_grad();
            let grads = (bn.forward(x.clone()) * load(dir, &format!("bn_r{step}"), &ad))
                .sum()
                .backward();
            if step == 0 {
                let dx = relative_error(x.grad(&grads).unwrap(), load(dir, "bn_dx", &device));
                let dg = relative_error(
                    bn.gamma.grad(&grads).unwrap(),
                    load(dir, "bn_dgamma", &device),
                );
                let db = relative_error(
                    bn.beta.grad(&grads).unwrap(),
                    load(dir, "bn_dbeta", &device),
                );
                assert!(
                    dx < 1e-4 && dg < 1e-4 && db < 1e-4,
                    "{backend} batch norm: {dx} {dg} {db}"
                );
            }
        }
        let mean = relative_error(
            bn.running_mean.value_sync(),
            load(dir, "bn_running_mean", &ad),
        );
        let var = relative_error(
            bn.running_var.value_sync(),
            load(dir, "bn_running_var", &ad),
        );
        assert!(
            mean < 1e-5 && var < 1e-5,
            "{backend} running statistics: mean {mean}, var {var}"
        );

        let optimizer = FusedAdamW::new(0.01);
        let mut p = load::<2>(dir, "adamw_p0", &device);
        let mut state = None;
        for step in 0..10 {
            (p, state) = optimizer.step(
                1e-2,
                p,
                load(dir, &format!("adamw_g{step}"), &device),
                state,
            );
        }
        let e = relative_error(p, load(dir, "adamw_p10", &device));
        assert!(e < 1e-5, "{backend} AdamW after 10 steps: off by {e}");

        let x = load::<4>(dir, "gelu_x", &ad).require_grad();
        let y = gelu(x.clone());
        let e = relative_error(y.clone(), load(dir, "gelu_y", &ad));
        assert!(e < 1e-5, "{backend} GELU: off by {e}");
        let grads = (y * load(dir, "gelu_r", &ad)).sum().backward();
        let e = relative_error(x.grad(&grads).unwrap(), load(dir, "gelu_dx", &device));
        assert!(e < 1e-4, "{backend} GELU gradient: off by {e}");

        for i in 0..3 {
            let get = |name: &str| load::<4>(dir, &format!("resize{i}_{name}"), &ad);
            let (x, want) = (get("x").require_grad(), get("y"));
            let [_, _, h, w] = want.dims();
            let y = resize_bilinear(x.clone(), [h, w]);
            let e = relative_error(y.clone(), want);
            assert!(e < 1e-5, "{backend} bilinear resize {i}: off by {e}");
            let grads = (y * get("r")).sum().backward();
            let dx = load(dir, &format!("resize{i}_dx"), &device);
            let e = relative_error(x.grad(&grads).unwrap(), dx);
            assert!(
                e < 1e-4,
                "{backend} bilinear resize {i} gradient: off by {e}"
            );
        }
    }
}
