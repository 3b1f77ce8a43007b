//! The seeded hash every random choice of cotnav derives from where it needs a value per
//! (seed, index) without a generator's state: the synthetic world's noise lattices, per-dataset
//! split seeds, per-keyframe augmentation and sampling seeds.

/// A 64-bit mix of a seed and two lattice coordinates (splitmix64 finaliser).
pub fn hash(seed: u64, x: i64, y: i64) -> u64 {
    let mut z = seed
        ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::hash;

    /// splitmix64's finaliser of 0 is 0, and one bit of input changes about half of the output.
    #[test]
    fn mixes_every_input() {
        assert_eq!(hash(0, 0, 0), 0);
        for (a, b) in [
            ((1, 0, 0), (0, 0, 0)),
            ((7, 1, 0), (7, 0, 0)),
            ((7, 0, 1), (7, 0, 0)),
        ] {
            let d = (hash(a.0, a.1, a.2) ^ hash(b.0, b.1, b.2)).count_ones();
            assert!((16..=48).contains(&d), "{a:?} vs {b:?}: {d} bits");
        }
    }
}
