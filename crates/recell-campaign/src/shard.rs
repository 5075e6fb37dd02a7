//! Shards of a sweep: shard `K/N` (1 ≤ K ≤ N) runs the contiguous block
//! of samples `[⌊(K−1)·S/N⌋, ⌊K·S/N⌋)` of a sweep of `S` samples.

use std::fmt;
use std::ops::Range;

use serde::{Deserialize, Serialize};

/// One shard of a sweep: the `index`-th (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, 1 … `count`.
    pub index: usize,
    /// How many shards the sweep is split into.
    pub count: usize,
}

impl Shard {
    /// The whole sweep as one shard.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parses `K/N` with 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text.split_once('/').ok_or_else(|| format!("`{text}`: expected K/N, e.g. 2/8"))?;
        let k: usize = k.trim().parse().map_err(|_| format!("`{text}`: K is not a whole number"))?;
        let n: usize = n.trim().parse().map_err(|_| format!("`{text}`: N is not a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("`{text}`: expected 1 <= K <= N"));
        }
        Ok(Self { index: k, count: n })
    }

    /// The samples of this shard in a sweep of `total` samples.
    pub fn samples(&self, total: usize) -> Range<usize> {
        let at = |k: usize| (k as u128 * total as u128 / self.count as u128) as usize;
        at(self.index - 1)..at(self.index)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The seed of sample `i` of a sweep seeded with `seed`: SplitMix64's
/// finaliser of `seed + (i + 1)·φ`, so that neighbouring samples and
/// neighbouring sweep seeds get unrelated streams, and sample `i` is the
/// same whichever shard runs it.
pub fn sample_seed(seed: u64, i: u64) -> u64 {
    let mut z = seed.wrapping_add(i.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_tile_the_samples_exactly() {
        for total in [0usize, 1, 7, 100, 1001] {
            for n in 1..=9 {
                let mut next = 0;
                for k in 1..=n {
                    let r = Shard { index: k, count: n }.samples(total);
                    assert_eq!(r.start, next, "{total} {k}/{n}");
                    assert!(r.len() <= total.div_ceil(n));
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }

    #[test]
    fn parse_refuses_what_is_not_a_shard() {
        assert_eq!(Shard::parse("3/8").unwrap(), Shard { index: 3, count: 8 });
        for bad in ["0/4", "5/4", "1/0", "x/2", "2", "1/-3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(Shard { index: 2, count: 5 }.to_string(), "2/5");
    }

    #[test]
    fn sample_seeds_differ_between_samples_and_sweeps() {
        let mut seen = std::collections::HashSet::new();
        for seed in 0..20 {
            for i in 0..500 {
                assert!(seen.insert(sample_seed(seed, i)), "{seed} {i}");
            }
        }
    }
}
