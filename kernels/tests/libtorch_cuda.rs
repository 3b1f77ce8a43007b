//! A LibTorch build keeps LibTorch's CUDA kernels exactly when the LibTorch it was built against
//! has them: built against the CUDA LibTorch (`scripts/setup-libtorch.sh --cuda`) it links
//! libtorch_cuda and ATen's CUDA backend is registered (`has_cudart`), so `--device cuda` can
//! run; built against the slim CPU LibTorch neither, and it sees no CUDA device.
#![cfg(feature = "tch")]

use cotnav_kernels::libtorch::{cuda_devices, links_cuda};
use std::path::PathBuf;

#[test]
fn cuda_kernels_are_linked_where_the_libtorch_has_them() {
    let lib =
        PathBuf::from(std::env::var("LIBTORCH").expect("LIBTORCH (source env.sh)")).join("lib");
    let has_cuda = lib.join("libtorch_cuda.so").exists();
    assert_eq!(links_cuda(), has_cuda, "{}", lib.display());
    // ATen registers its CUDA backend when libtorch_cuda is loaded, with or without a GPU.
    assert_eq!(tch::utils::has_cudart(), has_cuda, "{}", lib.display());
    if !has_cuda {
        assert_eq!(cuda_devices(), 0);
    }
}
