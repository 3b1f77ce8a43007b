//! The train / validation / test split of a dataset's keyframes (80 / 10 / 10, shuffled by the
//! seed, as the paper's 594 / 74 / 75 of 743).

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Keyframe indices of each part of a split.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training keyframes.
    pub train: Vec<usize>,
    /// Validation keyframes.
    pub validation: Vec<usize>,
    /// Test keyframes.
    pub test: Vec<usize>,
}

/// Splits `n` keyframes 80 / 10 / 10 after a shuffle seeded by `seed`; each part is sorted.
/// With at least 3 keyframes, validation and test get one or more each.
pub fn split_keyframes(n: usize, seed: u64) -> Split {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let tenth = if n >= 3 { (n / 10).max(1) } else { 0 };
    let mut test = order[..tenth].to_vec();
    let mut validation = order[tenth..2 * tenth].to_vec();
    let mut train = order[2 * tenth..].to_vec();
    for part in [&mut train, &mut validation, &mut test] {
        part.sort_unstable();
    }
    Split {
        train,
        validation,
        test,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_sized_split_is_80_10_10_disjoint_and_seeded() {
        let s = split_keyframes(743, 1);
        assert_eq!(
            (s.train.len(), s.validation.len(), s.test.len()),
            (595, 74, 74)
        );
        let mut all: Vec<usize> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..743).collect::<Vec<_>>());
        assert_eq!(split_keyframes(743, 1), s);
        assert_ne!(split_keyframes(743, 2), s);
    }

    #[test]
    fn tiny_datasets_still_get_validation_and_test_keyframes() {
        let s = split_keyframes(6, 3);
        assert_eq!((s.train.len(), s.validation.len(), s.test.len()), (4, 1, 1));
    }
}
