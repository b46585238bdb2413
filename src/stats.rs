//! Small statistics shared by every layer (the loop's timing, the link's round trips,
//! the TUI's live figures): the nearest-rank percentile of a slice, and the same for a
//! stream of any length in bounded memory ([`StreamPercentiles`]). It sits at the bottom
//! of the layers, so that the backends may use it too.

/// Nearest-rank percentile of values already sorted ascending (`q` in 0..=1): the value
/// at rank ⌈q·n⌉ (1-based), as numpy's `percentile(..., method="inverted_cdf")`.
/// 0 for no values.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Sort `values` in place and give their (median, 99th percentile), nearest rank. The
/// sort is unstable, which allocates nothing (equal values under `total_cmp` are the same
/// bits, so the order among them cannot matter).
pub fn p50_p99(values: &mut [f64]) -> (f64, f64) {
    values.sort_unstable_by(f64::total_cmp);
    (
        percentile_sorted(values, 0.5),
        percentile_sorted(values, 0.99),
    )
}

/// Durations from 0 to [`StreamPercentiles::MAX_S`] seconds, recorded one at a time for
/// a run of any length in a fixed 1.6 MB: nearest-rank percentiles (as
/// [`percentile_sorted`]) to within 0.01 % of the value (an HDR histogram of four
/// significant digits over nanoseconds, the `hdrhistogram` crate), the exact maximum,
/// and the count. A value above `MAX_S` counts as `MAX_S` for the percentiles.
#[derive(Debug, Clone)]
pub struct StreamPercentiles {
    histogram: hdrhistogram::Histogram<u32>,
    max_s: f64,
}

impl Default for StreamPercentiles {
    fn default() -> Self {
        StreamPercentiles::new()
    }
}

impl StreamPercentiles {
    /// The largest duration told apart, s.
    pub const MAX_S: f64 = 100.0;

    pub fn new() -> StreamPercentiles {
        // 1 ns .. 100 s at 4 significant digits: the bounds are constants that the
        // crate accepts (high ≥ 2·low, sigfig ≤ 5), so this cannot fail.
        let histogram = hdrhistogram::Histogram::new_with_bounds(1, 100_000_000_000, 4)
            .unwrap_or_else(|_| unreachable!("constant, valid bounds"));
        StreamPercentiles {
            histogram,
            max_s: 0.0,
        }
    }

    /// Record one duration in seconds; a negative or NaN value counts as 0.
    pub fn record_s(&mut self, value_s: f64) {
        let v = if value_s.is_nan() {
            0.0
        } else {
            value_s.max(0.0)
        };
        self.max_s = self.max_s.max(v);
        let ns = (v.min(Self::MAX_S) * 1e9).round() as u64;
        self.histogram.saturating_record(ns);
    }

    /// How many values were recorded.
    pub fn len(&self) -> u64 {
        self.histogram.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.histogram.is_empty()
    }

    /// The nearest-rank `q` percentile (0 < q ≤ 1), s, to within 0.01 % (the middle of
    /// its bucket); 0 for no values.
    pub fn percentile_s(&self, q: f64) -> f64 {
        if self.histogram.is_empty() {
            return 0.0;
        }
        let v = self.histogram.value_at_quantile(q.clamp(0.0, 1.0));
        // The bucket's middle, and never above the largest value seen.
        (self.histogram.median_equivalent(v) as f64 * 1e-9)
            .min(self.max_s)
            .min(Self::MAX_S)
    }

    /// The largest value recorded, s, exactly; 0 for no values.
    pub fn max_s(&self) -> f64 {
        self.max_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_percentiles_match_the_sorted_ones() {
        // 10 000 periods around 20 ms, spread over 18–23 ms: the streamed nearest-rank
        // percentiles agree with the exact ones to 0.01 %, and the maximum exactly.
        let mut values: Vec<f64> = (0..10_000u32)
            .map(|k| {
                0.020 + 0.003 * (f64::from(k) * 0.618_033_988_7).fract().powi(3)
                    - 0.002 * (f64::from(k) * 0.414_213_562_4).fract()
            })
            .collect();
        let mut s = StreamPercentiles::new();
        for &v in &values {
            s.record_s(v);
        }
        values.sort_unstable_by(f64::total_cmp);
        for q in [0.5, 0.9, 0.99] {
            let exact = percentile_sorted(&values, q);
            let got = s.percentile_s(q);
            assert!(
                (got - exact).abs() <= 1e-4 * exact,
                "q {q}: streamed {got}, exact {exact}"
            );
        }
        assert_eq!(s.max_s(), values[values.len() - 1]);
        assert_eq!(s.len(), 10_000);
        // Nothing recorded: zeros, as for an empty slice.
        let e = StreamPercentiles::new();
        assert_eq!((e.percentile_s(0.5), e.max_s(), e.len()), (0.0, 0.0, 0));
        // Above the range: counted at the top, the maximum still exact.
        let mut big = StreamPercentiles::new();
        big.record_s(250.0);
        assert_eq!(big.max_s(), 250.0);
        let top = big.percentile_s(0.5);
        assert!(
            (top - StreamPercentiles::MAX_S).abs() <= 1e-4 * StreamPercentiles::MAX_S,
            "{top}"
        );
    }

    #[test]
    fn nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(p50_p99(&mut v), (50.0, 99.0));
        assert_eq!(percentile_sorted(&v, 1.0), 100.0);
        assert_eq!(percentile_sorted(&[], 0.5), 0.0);
        assert_eq!(percentile_sorted(&[7.0], 0.99), 7.0);
    }
}
