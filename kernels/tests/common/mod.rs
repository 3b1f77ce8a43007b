//! Shared by the kernels' tests: the convolution cases (the same list as
//! scripts/reference/kernels_reference.py's CONV_CASES), reading PyTorch's .npy files, and
//! the backends under test.
#![cfg_attr(feature = "tch", allow(deprecated))]

/// (x shape, weight shape, stride, padding (begin, end) per axis, dilation, groups, bias).
pub type Case = (
    [usize; 4],
    [usize; 4],
    [usize; 2],
    [(usize, usize); 2],
    [usize; 2],
    usize,
    bool,
);

pub const CASES: [Case; 7] = [
    (
        [3, 5, 13, 11],
        [7, 5, 3, 3],
        [1, 1],
        [(1, 1), (1, 1)],
        [1, 1],
        1,
        false,
    ),
    (
        [1, 3, 17, 15],
        [8, 3, 7, 7],
        [2, 2],
        [(3, 3), (3, 3)],
        [1, 1],
        1,
        false,
    ),
    (
        [3, 6, 9, 10],
        [4, 6, 1, 1],
        [2, 2],
        [(0, 0), (0, 0)],
        [1, 1],
        1,
        true,
    ),
    (
        [1, 4, 12, 9],
        [6, 2, 3, 2],
        [2, 1],
        [(0, 2), (1, 0)],
        [2, 1],
        2,
        true,
    ),
    (
        [3, 8, 7, 9],
        [8, 1, 3, 3],
        [1, 1],
        [(1, 1), (1, 1)],
        [1, 1],
        8,
        false,
    ),
    (
        [1, 5, 6, 6],
        [3, 5, 1, 1],
        [1, 1],
        [(0, 0), (0, 0)],
        [1, 1],
        1,
        true,
    ),
    (
        [3, 4, 11, 11],
        [5, 4, 3, 3],
        [1, 1],
        [(2, 2), (2, 2)],
        [2, 2],
        1,
        true,
    ),
];

/// The repository's root, from the `CARGO_MANIFEST_DIR` that cargo sets when it runs the tests
/// (the build's own value otherwise): a test binary kept in a build cache made in another
/// checkout must read this checkout's scripts.
pub fn repo() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or(env!("CARGO_MANIFEST_DIR").into(), std::path::PathBuf::from)
        .join("..")
}

/// The values and shape of a float32 .npy file.
pub fn npy(path: &std::path::Path) -> (Vec<f32>, Vec<usize>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let file = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = file.shape().iter().map(|&d| d as usize).collect();
    (file.into_vec().unwrap(), shape)
}

/// The backends under test: flex, and LibTorch's CPU device when built with `tch`.
pub fn devices() -> Vec<(&'static str, burn::tensor::Device)> {
    #[cfg_attr(not(feature = "tch"), allow(unused_mut))]
    let mut devices = vec![("flex", burn::tensor::Device::flex())];
    #[cfg(feature = "tch")]
    devices.push(("tch", burn::tensor::Device::libtorch()));
    devices
}

/// The largest difference of `a` and `b` (of one shape) over the largest magnitude of `b`, at
/// least 1.
pub fn off(a: burn::tensor::Tensor<4>, b: burn::tensor::Tensor<4>) -> f32 {
    assert_eq!(a.dims(), b.dims());
    let scale = b.clone().abs().max().into_scalar::<f32>().max(1.0);
    (a - b).abs().max().into_scalar::<f32>() / scale
}
