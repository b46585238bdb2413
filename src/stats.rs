//! Small statistics shared by every layer (the loop's timing, the link's round trips,
//! the TUI's live figures): the nearest-rank percentile. It sits at the bottom of the
//! layers, with no dependencies, so that the backends may use it too.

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

/// Sort `values` in place and give their (median, 99th percentile), nearest rank.
pub fn p50_p99(values: &mut [f64]) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    (
        percentile_sorted(values, 0.5),
        percentile_sorted(values, 0.99),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(p50_p99(&mut v), (50.0, 99.0));
        assert_eq!(percentile_sorted(&v, 1.0), 100.0);
        assert_eq!(percentile_sorted(&[], 0.5), 0.0);
        assert_eq!(percentile_sorted(&[7.0], 0.99), 7.0);
    }
}
