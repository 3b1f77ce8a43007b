//! With the `tch` feature, compiles the ATen shim (shim/aten_native.cpp) against the LibTorch
//! that torch-sys found and links it, with libtorch_cuda where that LibTorch has CUDA kernels;
//! without, does nothing.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=shim/aten_native.cpp");
    if std::env::var_os("CARGO_FEATURE_TCH").is_none() {
        return;
    }
    // torch-sys (`links = "tch"`) exports its LibTorch library folder to dependants.
    let lib = PathBuf::from(
        std::env::var("DEP_TCH_LIBTORCH_LIB")
            .expect("torch-sys did not export libtorch_lib; build with --features tch after scripts/setup-libtorch.sh"),
    );
    let include = lib
        .parent()
        .expect("LibTorch's lib folder has a parent")
        .join("include");
    let abi = std::env::var("LIBTORCH_CXX11_ABI").unwrap_or_else(|_| "1".into());
    println!("cargo:rerun-if-env-changed=LIBTORCH_CXX11_ABI");
    // A CUDA LibTorch: the shim refers to libtorch_cuda so every binary keeps it (see the shim).
    let cuda = lib.join("libtorch_cuda.so").exists();
    let mut shim = cc::Build::new();
    if cuda {
        shim.define("COTNAV_LIBTORCH_CUDA", None);
    }
    shim.cpp(true)
        .pic(true)
        .warnings(false)
        .include(&include)
        .include(include.join("torch/csrc/api/include"))
        .flag("-std=c++17")
        .flag(format!("-D_GLIBCXX_USE_CXX11_ABI={abi}"))
        .flag("-DGLOG_USE_GLOG_EXPORT")
        .file("shim/aten_native.cpp")
        .compile("cotnav_aten_native");
    println!("cargo:rustc-link-search=native={}", lib.display());
    if cuda {
        println!("cargo:rustc-link-lib=dylib=torch_cuda");
    }
    println!("cargo:rustc-link-lib=dylib=torch_cpu");
    println!("cargo:rustc-link-lib=dylib=c10");
}
