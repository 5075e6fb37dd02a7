//! Gaussian image noise drawn from a table: the per-pixel distribution of
//! [`add_noise`](crate::render::add_noise), several times faster, for a
//! simulator that renders many full images.
//!
//! A noised grey level is `round(v + σ z)` clamped to 0–255, halves rounded
//! up, with `v` a whole grey level and `z` standard normal. Since `v` is a
//! whole number this is `clamp(v + K)` with `K = ⌊σ z + ½⌋`, an integer
//! offset whose law does not depend on `v`:
//! `P(K = k) = Φ((k + ½)/σ) − Φ((k − ½)/σ)`. [`GreyNoise`] holds that law as
//! an alias table (Walker's method, with Vose's construction) and draws
//! each pixel's offset from 32 random bits: a column from the top bits,
//! then the column's own offset or its alias by the rest. Every offset's
//! probability is that of the normal law to within 2⁻³² (offsets beyond
//! ±8σ, or beyond ±255 where clamping makes them all alike, are folded
//! into the last ones).

use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::GrayImage;

/// How the synthetic camera draws its Gaussian image noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseDraw {
    /// Each pixel's `σ z` from a normal law on a ChaCha8 stream, rounded
    /// ([`add_noise`](crate::render::add_noise)): the generator of the
    /// published evaluation sets, whose images stay as they are.
    #[default]
    Normal,
    /// Each pixel's whole offset from the same law through [`GreyNoise`]
    /// on a Xoshiro256++ stream: the same distribution of grey levels, a
    /// different random stream, about a fifth of the instructions.
    Table,
}

/// One column of the alias table.
#[derive(Debug, Clone, Copy)]
struct Column {
    /// The column keeps its own offset when the low bits are below this.
    threshold: u32,
    /// The column's own offset, grey levels.
    own: i16,
    /// The offset it gives otherwise.
    alias: i16,
}

/// The most columns a table has: offsets reach ±255 at most.
const MAX_COLUMNS: usize = 512;

/// The law of the whole grey-level offset `⌊σ z + ½⌋` as an alias table.
#[derive(Debug, Clone)]
pub struct GreyNoise {
    /// The table's columns, padded to [`MAX_COLUMNS`] (so that a column
    /// index needs no bounds check); the first `count` are drawn.
    columns: Box<[Column; MAX_COLUMNS]>,
    /// How many columns are drawn (a power of two).
    count: usize,
    /// Right shift that leaves a column index of the 32 random bits.
    column_shift: u32,
    /// Mask of the bits below the column index.
    low_mask: u32,
}

impl GreyNoise {
    /// The table for noise of `sigma` grey levels; None unless `sigma` is
    /// positive and finite.
    pub fn new(sigma: f64) -> Option<Self> {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return None;
        }
        let probabilities = offset_probabilities(sigma);
        let reach = (probabilities.len() / 2) as i16;
        let count = probabilities.len().next_power_of_two().max(2);
        let column_bits = count.trailing_zeros();
        let low_bits = 32 - column_bits;
        let full = 1u64 << low_bits;
        // Scaled so that a column holds `full` units; the padding columns hold none.
        let mut scaled: Vec<f64> = probabilities.iter().map(|p| p * (count as f64) * full as f64).collect();
        scaled.resize(count, 0.0);
        let offset_of = |i: usize| if i < probabilities.len() { i as i16 - reach } else { 0 };
        let mut columns = Box::new([Column { threshold: 0, own: 0, alias: 0 }; MAX_COLUMNS]);
        for (i, c) in columns.iter_mut().enumerate().take(count) {
            *c = Column { threshold: 0, own: offset_of(i), alias: offset_of(i) };
        }
        let (mut small, mut large): (Vec<usize>, Vec<usize>) = (0..count).partition(|&i| scaled[i] < full as f64);
        while let (Some(s), Some(&l)) = (small.pop(), large.last()) {
            columns[s].threshold = scaled[s].round() as u32;
            columns[s].alias = offset_of(l);
            scaled[l] -= full as f64 - scaled[s];
            if scaled[l] < full as f64 {
                large.pop();
                small.push(l);
            }
        }
        // What is left holds a whole column (up to rounding): it keeps its own offset.
        for i in small.into_iter().chain(large) {
            columns[i].threshold = full as u32;
        }
        Some(Self { columns, count, column_shift: low_bits, low_mask: (full - 1) as u32 })
    }

    /// The offset 32 random bits give.
    #[inline]
    fn offset(&self, bits: u32) -> i16 {
        let column = &self.columns[(bits >> self.column_shift) as usize % MAX_COLUMNS];
        if bits & self.low_mask < column.threshold { column.own } else { column.alias }
    }

    /// `v` with an offset drawn from 32 random bits, clamped to 0–255.
    #[inline]
    fn noised(&self, v: u8, bits: u32) -> u8 {
        (i16::from(v) + self.offset(bits)).clamp(0, 255) as u8
    }

    /// Adds the noise to every pixel of `img`, drawn from a Xoshiro256++
    /// stream seeded with `seed` (two pixels per 64 random bits).
    pub fn apply(&self, img: &mut GrayImage, seed: u64) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut pairs = img.data.chunks_exact_mut(2);
        for pair in &mut pairs {
            let bits = rng.next_u64();
            pair[0] = self.noised(pair[0], bits as u32);
            pair[1] = self.noised(pair[1], (bits >> 32) as u32);
        }
        if let [last] = pairs.into_remainder() {
            *last = self.noised(*last, rng.next_u64() as u32);
        }
    }

    /// The probability the table gives each offset, from the most negative
    /// to the most positive: what the draws follow exactly.
    pub fn table_probabilities(&self) -> Vec<f64> {
        let columns = &self.columns[..self.count];
        let reach = columns.iter().map(|c| c.own.max(c.alias)).max().unwrap_or(0);
        let mut p = vec![0.0; 2 * reach as usize + 1];
        let full = f64::from(self.low_mask) + 1.0;
        let per_column = 1.0 / self.count as f64;
        for c in columns {
            let keep = f64::from(c.threshold).min(full) / full;
            p[(c.own + reach) as usize] += per_column * keep;
            p[(c.alias + reach) as usize] += per_column * (1.0 - keep);
        }
        p
    }
}

/// `P(K = k)` for `k = −m…m`, `K = ⌊σ z + ½⌋`, the tails beyond ±m folded
/// into ±m; `m` reaches 8σ (the mass beyond is below 10⁻¹⁵) but not past
/// 255, beyond which clamping makes every offset alike.
pub fn offset_probabilities(sigma: f64) -> Vec<f64> {
    let reach = (8.0 * sigma + 0.5).ceil().clamp(1.0, 255.0) as i64;
    // The upper tail Q(x) = P(z > x), accurate far out.
    let upper = |x: f64| 0.5 * libm::erfc(x / std::f64::consts::SQRT_2);
    (-reach..=reach)
        .map(|k| {
            let (a, b) = ((k.abs() as f64 - 0.5) / sigma, (k.abs() as f64 + 0.5) / sigma);
            if k == 0 {
                1.0 - 2.0 * upper(b)
            } else if k.abs() == reach {
                upper(a)
            } else {
                upper(a) - upper(b)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::add_noise;

    /// Counts of each offset from `v` in a noised image of grey `v` everywhere.
    fn offset_counts(img: &GrayImage, v: u8) -> std::collections::BTreeMap<i16, usize> {
        let mut counts = std::collections::BTreeMap::new();
        for &p in &img.data {
            *counts.entry(i16::from(p) - i16::from(v)).or_insert(0) += 1;
        }
        counts
    }

    /// Each offset's count is within five standard deviations of what
    /// the law expects, and no offset the law makes unlikely appears.
    fn assert_follows_the_law(counts: &std::collections::BTreeMap<i16, usize>, sigma: f64, n: usize, what: &str) {
        let p = offset_probabilities(sigma);
        let reach = (p.len() / 2) as i16;
        for k in counts.keys() {
            assert!(k.abs() <= reach, "{what}: offset {k} beyond the law's reach {reach}");
        }
        for (i, &pk) in p.iter().enumerate() {
            let k = i as i16 - reach;
            let expected = pk * n as f64;
            let got = counts.get(&k).copied().unwrap_or(0) as f64;
            let sd = (expected * (1.0 - pk)).sqrt();
            assert!(
                (got - expected).abs() <= 5.0 * sd + 1.0,
                "{what}: offset {k}: {got} drawn, {expected:.1} expected"
            );
        }
    }

    #[test]
    fn the_offsets_law_sums_to_one_and_is_symmetric() {
        for sigma in [0.2, 1.0, 3.0, 6.5, 40.0] {
            let p = offset_probabilities(sigma);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12, "σ {sigma}");
            for (a, b) in p.iter().zip(p.iter().rev()) {
                assert!((a - b).abs() < 1e-15);
            }
        }
        // σ = 3: P(K = 0) = P(|z| < 1/6).
        let p = offset_probabilities(3.0);
        assert!((p[p.len() / 2] - 0.132_368_6).abs() < 1e-6, "{}", p[p.len() / 2]);
    }

    #[test]
    fn the_table_holds_the_law_to_within_two_to_the_minus_32() {
        for sigma in [0.2, 1.0, 3.0, 6.5, 40.0, 500.0] {
            let table = GreyNoise::new(sigma).unwrap();
            let (got, want) = (table.table_probabilities(), offset_probabilities(sigma));
            assert_eq!(got.len(), want.len(), "σ {sigma}");
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 2.0 * 2f64.powi(-32) * want.len() as f64, "σ {sigma}: {g} against {w}");
            }
        }
        assert!(GreyNoise::new(0.0).is_none() && GreyNoise::new(-1.0).is_none() && GreyNoise::new(f64::NAN).is_none());
    }

    /// The table's draws and the reference generator's follow one law, in
    /// the middle grey and where clamping at black and white matters.
    #[test]
    fn the_table_draws_the_grey_levels_of_the_reference_noise() {
        let n = 1 << 20;
        for (sigma, v) in [(3.0, 128u8), (1.2, 60), (6.0, 200)] {
            let table = GreyNoise::new(sigma).unwrap();
            let mut fast = GrayImage::filled(1024, n / 1024, v);
            table.apply(&mut fast, 7);
            let mut reference = GrayImage::filled(1024, n / 1024, v);
            add_noise(&mut reference, sigma, 7);
            assert_follows_the_law(&offset_counts(&fast, v), sigma, n, "table");
            assert_follows_the_law(&offset_counts(&reference, v), sigma, n, "reference");
        }
        // At grey 1 with σ 3 every offset of −1 or less gives black.
        let (sigma, v) = (3.0, 1u8);
        let law = offset_probabilities(sigma);
        let below: f64 = law[..law.len() / 2].iter().sum();
        for draw in [NoiseDraw::Table, NoiseDraw::Normal] {
            let mut img = GrayImage::filled(1024, n / 1024, v);
            match draw {
                NoiseDraw::Table => GreyNoise::new(sigma).unwrap().apply(&mut img, 3),
                NoiseDraw::Normal => add_noise(&mut img, sigma, 3),
            }
            let black = img.data.iter().filter(|&&p| p == 0).count() as f64;
            let sd = (n as f64 * below * (1.0 - below)).sqrt();
            assert!((black - below * n as f64).abs() < 5.0 * sd, "{draw:?}: {black} black pixels");
        }
    }

    #[test]
    fn neighbouring_pixels_draw_independent_offsets() {
        let sigma = 3.0;
        let mut img = GrayImage::filled(1000, 1000, 128);
        GreyNoise::new(sigma).unwrap().apply(&mut img, 11);
        let d: Vec<f64> = img.data.iter().map(|&p| f64::from(p) - 128.0).collect();
        let var = d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64;
        // The rounded law's variance is σ² + 1/12.
        assert!((var - (sigma * sigma + 1.0 / 12.0)).abs() < 0.05, "{var}");
        // The two pixels of one draw, and pixels a row apart, are uncorrelated.
        for lag in [1, 2, 1000] {
            let c = d.iter().zip(&d[lag..]).map(|(a, b)| a * b).sum::<f64>() / (d.len() - lag) as f64;
            assert!(c.abs() / var < 0.01, "lag {lag}: correlation {}", c / var);
        }
        // Different seeds give different images, the same seed the same.
        let mut again = GrayImage::filled(1000, 1000, 128);
        GreyNoise::new(sigma).unwrap().apply(&mut again, 11);
        assert_eq!(again.data, img.data);
        GreyNoise::new(sigma).unwrap().apply(&mut again, 12);
        assert_ne!(again.data, img.data);
    }
}
