//! The one percentile of slew: nearest rank on the sorted sample.
//!
//! For a sample of n values sorted ascending, x_(1) <= ... <= x_(n), the p-th percentile
//! (0 < p <= 100) is x_(r) with rank r = ceil(p/100 · n), clamped to 1..=n: the smallest
//! recorded value such that at least p % of the sample is at or below it. It is always one of
//! the recorded values (no interpolation); p50 of an even-sized sample is the lower middle
//! value; p100 is the maximum and p0 (clamped to rank 1) the minimum. Every p50/p99 printed
//! by slew (`slew analyze`, `slew demo`, `bench-bus`, `slew play`'s loop summary, replay
//! lateness) is this one.

use serde::Serialize;

/// The p-th percentile (nearest rank, see the module doc) of `sorted` (ascending, as
/// [`sort`] leaves it); `None` when `sorted` is empty.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

/// Sort ascending in place (total order: a NaN sorts last; [`Quantiles::of`] drops them).
pub fn sort(v: &mut [f64]) {
    v.sort_by(f64::total_cmp);
}

/// Sample size, p50 / p99 (nearest rank) and max of the finite values of a sample (null
/// fields when there is none).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Quantiles {
    pub n: usize,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

impl Quantiles {
    /// The quantiles of the finite values of `v` (NaN and infinities are dropped).
    pub fn of(mut v: Vec<f64>) -> Quantiles {
        v.retain(|x| x.is_finite());
        sort(&mut v);
        Quantiles {
            n: v.len(),
            p50: percentile(&v, 50.0),
            p99: percentile(&v, 99.0),
            max: v.last().copied(),
        }
    }

    /// (p50, p99, max) with NaN for an empty sample, for tables.
    pub fn triple(&self) -> (f64, f64, f64) {
        let f = |x: Option<f64>| x.unwrap_or(f64::NAN);
        (f(self.p50), f(self.p99), f(self.max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(50.0));
        assert_eq!(percentile(&v, 99.0), Some(99.0));
        assert_eq!(percentile(&v, 100.0), Some(100.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&[], 50.0), None);
        // five values: rank ceil(2.5) = 3 for p50, ceil(4.95) = 5 for p99
        let five = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&five, 50.0), Some(3.0));
        assert_eq!(percentile(&five, 99.0), Some(5.0));
        // even size: the lower middle value, never an interpolation
        assert_eq!(percentile(&[1.0, 2.0, 3.0, 4.0], 50.0), Some(2.0));
        // 932 values (a demo move): p99 is rank ceil(922.68) = 923
        let big: Vec<f64> = (1..=932).map(f64::from).collect();
        assert_eq!(percentile(&big, 99.0), Some(923.0));
        assert_eq!(percentile(&big, 50.0), Some(466.0));
    }

    #[test]
    fn quantiles_drop_non_finite_values() {
        let q = Quantiles::of(vec![3.0, f64::NAN, 1.0, f64::INFINITY, 2.0]);
        assert_eq!((q.n, q.p50, q.max), (3, Some(2.0), Some(3.0)));
        let e = Quantiles::of(Vec::new());
        assert_eq!((e.n, e.p50, e.p99, e.max), (0, None, None, None));
        assert!(e.triple().0.is_nan());
    }
}
