//! Intervals for the figures a reviewer compares: the mean of a sample with its 95 % percentile
//! bootstrap interval (over seeds, or over episodes), and the mean of paired differences
//! (the same start seeds flown by two pilots) with its interval. Seeded, so a table made twice
//! from the same numbers is the same table.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Resamples the bootstrap draws; 10,000 puts the 2.5 % and 97.5 % percentiles' Monte Carlo
/// error far below any difference worth reporting.
pub const RESAMPLES: usize = 10_000;
/// The bootstrap's own seed: fixed, so the interval is a function of the sample alone.
const BOOTSTRAP_SEED: u64 = 0x5eed_b007;

/// A mean and its 95 % bootstrap interval, over `n` values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl Interval {
    /// The mean of `values` with the 2.5 % and 97.5 % percentiles of the means of
    /// [`RESAMPLES`] resamples drawn with replacement. One value: the interval is that value
    /// (nothing is known of the spread: say so where it is shown). None for no values or a
    /// value that is not finite.
    pub fn of(values: &[f64]) -> Option<Interval> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
        let mut means: Vec<f64> = (0..RESAMPLES)
            .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
            .collect();
        means.sort_by(f64::total_cmp);
        let at = |q: f64| means[((q * (RESAMPLES - 1) as f64).round() as usize).min(RESAMPLES - 1)];
        Some(Interval {
            mean,
            lo: at(0.025).min(mean),
            hi: at(0.975).max(mean),
            n,
        })
    }

    /// The mean of `a[i] - b[i]` (the same episode flown by two pilots) with its interval.
    /// None when the lengths differ.
    pub fn of_paired(a: &[f64], b: &[f64]) -> Option<Interval> {
        (a.len() == b.len()).then_some(())?;
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        Interval::of(&d)
    }

    /// The same interval in other units (`factor` > 0).
    pub fn scaled(&self, factor: f64) -> Interval {
        Interval {
            mean: self.mean * factor,
            lo: self.lo * factor,
            hi: self.hi * factor,
            n: self.n,
        }
    }

    /// Whether the whole interval lies below zero (a paired difference: the first pilot is
    /// better, where lower is better).
    pub fn below_zero(&self) -> bool {
        self.hi < 0.0
    }

    /// Whether two intervals share no value.
    pub fn apart_from(&self, other: &Interval) -> bool {
        self.hi < other.lo || other.hi < self.lo
    }
}

impl std::fmt::Display for Interval {
    /// `mean [lo, hi]` to the precision the figures are read at.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let digits = f.precision().unwrap_or(1);
        write!(
            f,
            "{:.digits$} [{:.digits$}, {:.digits$}]",
            self.mean, self.lo, self.hi
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interval_holds_the_mean_and_narrows_with_more_values() {
        // The interval contains the mean and is narrower for ten times the values of the same
        // spread.
        let few: Vec<f64> = (0..10).map(|i| (i % 5) as f64).collect();
        let many: Vec<f64> = (0..1000).map(|i| (i % 5) as f64).collect();
        let (a, b) = (Interval::of(&few).unwrap(), Interval::of(&many).unwrap());
        assert_eq!(a.mean, 2.0);
        assert!(a.lo < 2.0 && 2.0 < a.hi, "{a}");
        assert!(b.hi - b.lo < (a.hi - a.lo) / 5.0, "{a} {b}");
        // For a normal mean, the 95 % half-width is about 1.96 sd / sqrt(n): sd = sqrt(2).
        let half = (b.hi - b.lo) / 2.0;
        let expected = 1.96 * 2f64.sqrt() / 1000f64.sqrt();
        assert!(
            (half - expected).abs() < 0.2 * expected,
            "{half} {expected}"
        );
    }

    #[test]
    fn it_is_a_function_of_the_sample_alone() {
        let v = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0];
        assert_eq!(Interval::of(&v), Interval::of(&v));
    }

    #[test]
    fn degenerate_samples() {
        assert_eq!(Interval::of(&[]), None);
        assert_eq!(Interval::of(&[1.0, f64::NAN]), None);
        let one = Interval::of(&[7.0]).unwrap();
        assert_eq!((one.mean, one.lo, one.hi, one.n), (7.0, 7.0, 7.0, 1));
        assert_eq!(Interval::of_paired(&[1.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn a_paired_difference_sees_what_two_overlapping_means_hide() {
        // Episodes vary a lot between themselves, the pilots little within one: the paired
        // difference is below zero over its whole interval while the two means' intervals
        // overlap.
        let base: Vec<f64> = (0..20).map(|i| 800.0 + 10.0 * (i as f64)).collect();
        let better: Vec<f64> = base
            .iter()
            .enumerate()
            .map(|(i, b)| b - 5.0 - (i % 3) as f64)
            .collect();
        let d = Interval::of_paired(&better, &base).unwrap();
        assert!(d.below_zero(), "{d}");
        let (a, b) = (Interval::of(&better).unwrap(), Interval::of(&base).unwrap());
        assert!(!a.apart_from(&b));
        assert_eq!(format!("{d:.2}").split(' ').count(), 3);
    }
}
