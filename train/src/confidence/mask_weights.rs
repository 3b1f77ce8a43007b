//! Masks at the latents' resolution (paper §III-D, eq. 4): the latents L1 and L2 are at 1/4 of
//! the image, so a mask S_i becomes, per latent cell, the share of the mask's pixels that fall in
//! it. The weighted sum of a latent over the cells is then exactly the mean over the mask's
//! pixels of the latent read at each pixel's cell, μ_L(S_i).

use cotnav_labels::masks::Mask;

/// The cells `(index, weight)` of one mask on a `cols` x `rows` latent grid at 1/`stride`; the
/// weights sum to 1.
pub fn mask_cells(region: &Mask, width: usize, stride: usize, cols: usize) -> Vec<(u32, f32)> {
    let mut counts: std::collections::BTreeMap<u32, u32> = std::collections::BTreeMap::new();
    for &p in &region.pixels {
        let (x, y) = (p as usize % width, p as usize / width);
        *counts
            .entry(((y / stride) * cols + x / stride) as u32)
            .or_default() += 1;
    }
    let n = region.pixels.len().max(1) as f32;
    counts
        .into_iter()
        .map(|(cell, count)| (cell, count as f32 / n))
        .collect()
}

/// Dense weights `[masks, rows * cols]` (row-major) from cell lists, for a batch sample with
/// `slots` mask slots (unused slots stay zero and add nothing to the loss).
pub fn dense_weights(masks: &[Vec<(u32, f32)>], slots: usize, cells: usize) -> Vec<f32> {
    let mut out = vec![0.0; slots * cells];
    for (i, mask) in masks.iter().enumerate().take(slots) {
        for &(cell, w) in mask {
            out[i * cells + cell as usize] = w;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_carry_the_share_of_the_mask_inside_them() {
        // 8 x 4 image, stride 4: two cells. Mask: 3 pixels in cell 0, 1 in cell 1.
        let region = Mask {
            pixels: vec![0, 1, 9, 12],
        };
        assert_eq!(mask_cells(&region, 8, 4, 2), vec![(0, 0.75), (1, 0.25)]);
        let dense = dense_weights(&[mask_cells(&region, 8, 4, 2)], 2, 2);
        assert_eq!(dense, vec![0.75, 0.25, 0.0, 0.0]);
    }
}
