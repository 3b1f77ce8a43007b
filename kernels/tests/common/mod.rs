//! Shared by the kernels' tests: the convolution cases (the same list as
//! scripts/reference/kernels_reference.py's CONV_CASES), and reading PyTorch's .npy files.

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

/// The values and shape of a float32 .npy file.
#[allow(dead_code)]
pub fn npy(path: &std::path::Path) -> (Vec<f32>, Vec<usize>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let file = npyz::NpyFile::new(&bytes[..]).unwrap();
    let shape = file.shape().iter().map(|&d| d as usize).collect();
    (file.into_vec().unwrap(), shape)
}
