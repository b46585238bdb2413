//! Turning sample traces into what ratatui's braille `Chart` draws: a contiguous growing
//! trace buffer ([`TraceBuf`]) whose visible time window is a plain slice, min/max
//! decimation per screen column ([`decimate_minmax`], so a one-sample spike stays
//! visible however many samples share a column), the time shift of a scrolling ("seconds
//! ago") or triggered (step at t = 0) display ([`shift_t`]), autoscaled y bounds
//! ([`auto_bounds`]; frozen bounds are simply kept by the caller), rounding bounds to a
//! nice step ([`nice_bounds`]) and the axis tick labels ([`tick_labels`]). Everything is
//! pure and allocation-free once the output buffers have grown; no function panics on
//! empty input, NaN or infinities.

/// The largest number of points [`TraceBuf::with_capacity`] reserves up front (a larger
/// buffer still works, it just grows on demand).
const MAX_PREALLOC: usize = 1 << 20;

/// The most decimals a tick label gets.
const MAX_DECIMALS: usize = 6;

/// A growing trace of (t, y) kept contiguous: push at the end, and when longer than
/// `2 × capacity` the oldest half is dropped in one `drain` — so a window is always a
/// plain slice (ratatui's Dataset wants `&[(f64, f64)]`) and no VecDeque is copied per
/// frame.
///
/// After a compaction the newest `capacity` points remain, so the buffer always holds
/// the last `capacity..=2 × capacity` points pushed (or all of them while fewer were
/// pushed). A capacity of 0 (also the [`Default`]) behaves as 1.
#[derive(Debug, Clone, Default)]
pub struct TraceBuf {
    points: Vec<(f64, f64)>,
    capacity: usize,
}

impl TraceBuf {
    /// An empty trace that keeps at least the last `capacity` points.
    pub fn with_capacity(capacity: usize) -> TraceBuf {
        let reserve = capacity
            .max(1)
            .saturating_mul(2)
            .saturating_add(1)
            .min(MAX_PREALLOC);
        TraceBuf {
            points: Vec::with_capacity(reserve),
            capacity,
        }
    }

    /// Appends a sample. A non-finite `y` or `t` is ignored, and so is a `t` earlier than
    /// the last one's (equal is kept), so the trace stays sorted by t.
    pub fn push(&mut self, t: f64, y: f64) {
        if !t.is_finite() || !y.is_finite() {
            return;
        }
        if let Some(&(last_t, _)) = self.points.last()
            && t < last_t
        {
            return;
        }
        self.points.push((t, y));
        let keep = self.capacity.max(1);
        if self.points.len() > keep.saturating_mul(2) {
            let drop = self.points.len() - keep;
            self.points.drain(..drop);
        }
    }

    /// Removes every sample (keeps the allocation).
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// The number of samples held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// All samples held, oldest first.
    pub fn as_slice(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// The newest sample.
    pub fn last(&self) -> Option<(f64, f64)> {
        self.points.last().copied()
    }

    /// The samples with t in [t0, t1] (binary search), as a slice. Both ends are
    /// inclusive; an empty or NaN range gives an empty slice.
    pub fn window(&self, t0: f64, t1: f64) -> &[(f64, f64)] {
        if t0.is_nan() || t1.is_nan() || t0 > t1 {
            return &[];
        }
        let start = self.points.partition_point(|p| p.0 < t0);
        let end = self.points.partition_point(|p| p.0 <= t1);
        self.points.get(start..end).unwrap_or(&[])
    }
}

/// Min/max decimation into `out` (cleared first): split [t0, t1] into `columns` equal
/// columns; for each column that has samples emit its min and its max as two points, in
/// the order they occur in time, at their own t (not the column centre). A column with
/// one sample emits it once. If `points.len() <= 2*columns` the points are copied
/// unchanged. Output stays sorted by t.
///
/// `points` should be sorted by t (as [`TraceBuf`] keeps them). Details:
/// - points before `t0` count to the first column, points after `t1` to the last, so
///   nothing is lost (the chart clips them);
/// - a column whose samples all have the same (first-found) min and max emits one point;
///   ties pick the earliest sample;
/// - samples with a non-finite t or y are skipped (except in the unchanged copy);
/// - `columns == 0` behaves as 1; if [t0, t1] is empty, reversed or not finite the
///   range of the points' own t is used instead.
///
/// `out` gets `2 × columns` of capacity reserved, so calling again with the same
/// `columns` and the same `out` does not allocate.
pub fn decimate_minmax(
    points: &[(f64, f64)],
    t0: f64,
    t1: f64,
    columns: usize,
    out: &mut Vec<(f64, f64)>,
) {
    out.clear();
    let columns = columns.max(1);
    out.reserve(columns.saturating_mul(2));
    if points.len() <= columns.saturating_mul(2) {
        out.extend_from_slice(points);
        return;
    }

    let (t0, t1) = if t0.is_finite() && t1.is_finite() && t1 > t0 {
        (t0, t1)
    } else {
        let first = points.iter().map(|p| p.0).find(|t| t.is_finite());
        let last = points.iter().rev().map(|p| p.0).find(|t| t.is_finite());
        match (first, last) {
            (Some(a), Some(b)) if b > a => (a, b),
            (Some(a), _) => (a, a),
            _ => return,
        }
    };
    let span = t1 - t0;
    let last_col = columns - 1;
    let column_of = |t: f64| -> usize {
        if span <= 0.0 {
            return 0;
        }
        let c = ((t - t0) / span * columns as f64).floor();
        if c.is_nan() || c <= 0.0 {
            0
        } else if c >= last_col as f64 {
            last_col
        } else {
            // In 0..last_col, so the conversion is exact.
            c as usize
        }
    };

    let mut current: Option<Column> = None;
    for (i, &(t, y)) in points.iter().enumerate() {
        if !t.is_finite() || !y.is_finite() {
            continue;
        }
        let col = column_of(t);
        let sample = (i, t, y);
        match current.as_mut() {
            Some(c) if c.index == col => {
                if y < c.min.2 {
                    c.min = sample;
                }
                if y > c.max.2 {
                    c.max = sample;
                }
            }
            _ => {
                if let Some(c) = current.take() {
                    c.emit(out);
                }
                current = Some(Column {
                    index: col,
                    min: sample,
                    max: sample,
                });
            }
        }
    }
    if let Some(c) = current {
        c.emit(out);
    }
}

/// The column [`decimate_minmax`] is collecting: its index and its min and max samples
/// as `(index in the input, t, y)`, so the two can be emitted in time order.
struct Column {
    index: usize,
    min: (usize, f64, f64),
    max: (usize, f64, f64),
}

impl Column {
    /// Pushes the min and the max in time order, or the one sample if they coincide.
    fn emit(self, out: &mut Vec<(f64, f64)>) {
        let (first, second) = if self.min.0 <= self.max.0 {
            (self.min, self.max)
        } else {
            (self.max, self.min)
        };
        out.push((first.1, first.2));
        if second.0 != first.0 {
            out.push((second.1, second.2));
        }
    }
}

/// y bounds over several series: [min, max] padded by 5 % of the span on each side; a
/// flat or empty set gets a span of at least `min_span` centred on its value (or
/// [-min_span/2, min_span/2] when empty). Non-finite values ignored.
///
/// More generally, whenever the padded span is below `min_span` it is widened to
/// `min_span` around the centre of [min, max]. A `min_span` that is not finite or not
/// positive is taken as 1, so the bounds never collapse to a point.
pub fn auto_bounds(series: &[&[(f64, f64)]], min_span: f64) -> [f64; 2] {
    let min_span = if min_span.is_finite() && min_span > 0.0 {
        min_span
    } else {
        1.0
    };
    let mut range: Option<(f64, f64)> = None;
    for &(_, y) in series.iter().flat_map(|s| s.iter()) {
        if !y.is_finite() {
            continue;
        }
        range = Some(match range {
            None => (y, y),
            Some((lo, hi)) => (lo.min(y), hi.max(y)),
        });
    }
    let Some((lo, hi)) = range else {
        return [-min_span / 2.0, min_span / 2.0];
    };
    let pad = (hi - lo) * 0.05;
    let (plo, phi) = (lo - pad, hi + pad);
    if !(plo.is_finite() && phi.is_finite()) {
        // The span overflowed: no padding.
        return [lo, hi];
    }
    if phi - plo >= min_span {
        [plo, phi]
    } else {
        let mid = lo / 2.0 + hi / 2.0;
        [mid - min_span / 2.0, mid + min_span / 2.0]
    }
}

/// Round bounds outward to a "nice" step (1, 2, 2.5, 5 × 10^k) so that labels are round
/// numbers; returns (bounds, step) with about `n` intervals.
///
/// The rule: the step is the smallest nice number ≥ `(hi - lo) / n`, then `lo` is rounded
/// down and `hi` up to a multiple of it (a bound within 1e-9 step of a multiple counts as
/// on it), which gives more than `n / 2` and at most `n + 1` intervals, so the axis is
/// never more crowded than asked for plus one. For example `[-25, 525]` with `n = 4`: 137.5 → step 200 →
/// `([-200, 600], 200)`. Reversed bounds are swapped, a zero span is widened by ±5 % of
/// the value (±0.5 around 0), non-finite bounds are replaced by [0, 1], and `n = 0`
/// behaves as 1.
pub fn nice_bounds(bounds: [f64; 2], n: usize) -> ([f64; 2], f64) {
    let n = n.max(1);
    let [mut lo, mut hi] = if bounds[0].is_finite() && bounds[1].is_finite() {
        bounds
    } else {
        [0.0, 1.0]
    };
    if lo > hi {
        std::mem::swap(&mut lo, &mut hi);
    }
    if hi - lo <= 0.0 {
        let half = if lo == 0.0 { 0.5 } else { lo.abs() * 0.05 };
        lo -= half;
        hi += half;
    }
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return ([lo, hi], 1.0);
    }
    let (mantissa, exp) = nice_step(span / n as f64);
    let step = scaled(1.0, mantissa, exp);
    // The tolerance keeps a bound that is a multiple of the step (up to rounding) from
    // gaining a whole extra interval.
    let k_lo = (lo / step + 1e-9).floor();
    let k_hi = (hi / step - 1e-9).ceil();
    // Computing k × m / 10^e rather than k × step keeps values like 0.3 exact.
    let nlo = scaled(k_lo, mantissa, exp);
    let nhi = scaled(k_hi, mantissa, exp);
    if nlo.is_finite() && nhi.is_finite() && nhi > nlo {
        ([nlo, nhi], step)
    } else {
        ([lo, hi], step)
    }
}

/// The smallest nice step (1, 2, 2.5 or 5 × 10^exp) ≥ `raw` (> 0, finite), as
/// `(mantissa, exp)`.
fn nice_step(raw: f64) -> (f64, i32) {
    let mut exp = raw.log10().floor() as i32;
    // The mantissa in [1, 10), corrected for rounding in log10.
    let mut m = raw / 10f64.powi(exp);
    if m < 1.0 {
        exp -= 1;
        m *= 10.0;
    } else if m >= 10.0 {
        exp += 1;
        m /= 10.0;
    }
    // A hair of tolerance so that e.g. 0.2 (stored as 0.2000…01) stays 2, not 2.5.
    let m = m * (1.0 - 1e-12);
    let mantissa = [1.0, 2.0, 2.5, 5.0]
        .into_iter()
        .find(|&c| m <= c)
        .unwrap_or(10.0);
    if mantissa == 10.0 {
        (1.0, exp + 1)
    } else {
        (mantissa, exp)
    }
}

/// `k × mantissa × 10^exp`, dividing by a power of ten for negative `exp` so that
/// decimal values come out correctly rounded.
fn scaled(k: f64, mantissa: f64, exp: i32) -> f64 {
    if exp < 0 {
        k * mantissa / 10f64.powi(-exp)
    } else {
        k * mantissa * 10f64.powi(exp)
    }
}

/// Labels for `n + 1` evenly spaced ticks from lo to hi, formatted with as few decimals
/// as the step needs ("0", "250", "500"; "0.5", "1.0"), and a unit suffix for the last
/// one if given (e.g. "10 s").
///
/// The decimals are the fewest that show both the step and `lo` exactly (at most 6);
/// a step that no decimal count shows exactly (e.g. 1/3) gets two significant digits.
/// `-0` is printed as `0`. `n = 0` gives the single label of `lo`; an empty unit adds
/// nothing.
pub fn tick_labels(bounds: [f64; 2], n: usize, unit: Option<&str>) -> Vec<String> {
    let [lo, hi] = bounds;
    let step = if n == 0 { 0.0 } else { (hi - lo) / n as f64 };
    let decimals = decimals_for(step).max(decimals_for(lo));
    let mut labels: Vec<String> = (0..=n)
        .map(|i| {
            let v = if i == n && n > 0 {
                hi
            } else {
                lo + step * i as f64
            };
            format_value(v, decimals)
        })
        .collect();
    if let (Some(unit), Some(last)) = (unit.filter(|u| !u.is_empty()), labels.last_mut()) {
        last.push(' ');
        last.push_str(unit);
    }
    labels
}

/// The fewest decimals (≤ [`MAX_DECIMALS`]) that show `x` exactly, else enough for two
/// significant digits; 0 for zero or non-finite `x`.
fn decimals_for(x: f64) -> usize {
    let x = x.abs();
    if !x.is_finite() || x == 0.0 {
        return 0;
    }
    let mut scaled = x;
    for d in 0..=MAX_DECIMALS {
        if (scaled - scaled.round()).abs() <= 1e-9 * scaled.max(1.0) {
            return d;
        }
        scaled *= 10.0;
    }
    let sig = 1 - x.log10().floor() as i64;
    sig.clamp(0, MAX_DECIMALS as i64) as usize
}

/// `v` with `decimals` decimals, never `-0`.
fn format_value(v: f64, decimals: usize) -> String {
    let half_unit = 0.5 * 10f64.powi(-(decimals as i32));
    let v = if v.abs() < half_unit { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// Shift a slice's t by -t_origin into `out` (cleared first): used for triggered display
/// (step at t = 0) and for the x axis "seconds ago".
pub fn shift_t(points: &[(f64, f64)], t_origin: f64, out: &mut Vec<(f64, f64)>) {
    out.clear();
    out.extend(points.iter().map(|&(t, y)| (t - t_origin, y)));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_sorted_by_t(p: &[(f64, f64)]) -> bool {
        p.windows(2).all(|w| w[0].0 <= w[1].0)
    }

    fn sine_with_spike() -> Vec<(f64, f64)> {
        (0..10_000)
            .map(|i| {
                let t = i as f64 * 0.001;
                let y = if i == 5_000 {
                    100.0
                } else {
                    (t * 2.0 * std::f64::consts::PI).sin()
                };
                (t, y)
            })
            .collect()
    }

    #[test]
    fn decimation_keeps_a_spike() {
        let pts = sine_with_spike();
        let mut out = Vec::new();
        decimate_minmax(&pts, 0.0, 9.999, 100, &mut out);
        assert!(out.len() <= 200, "{}", out.len());
        assert!(out.len() >= 100);
        assert!(is_sorted_by_t(&out));
        let max = out.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(max, 100.0);
        // The spike at its own t, not the column centre.
        assert!(out.contains(&(5.0, 100.0)));
        // Every output point is an input point.
        assert!(out.iter().all(|p| pts.contains(p)));
        // The sine's min and max survive too.
        let min = out.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert!((min + 1.0).abs() < 1e-6, "{min}");
    }

    #[test]
    fn decimation_keeps_first_and_last_when_extreme() {
        // A ramp: each column's min is its first sample and its max its last.
        let pts: Vec<_> = (0..1000).map(|i| (i as f64, i as f64)).collect();
        let mut out = Vec::new();
        decimate_minmax(&pts, 0.0, 999.0, 10, &mut out);
        assert_eq!(out.first(), Some(&(0.0, 0.0)));
        assert_eq!(out.last(), Some(&(999.0, 999.0)));
        assert_eq!(out.len(), 20);
        assert!(is_sorted_by_t(&out));
        // Columns of width 99.9: the first holds 0..=99.
        assert_eq!(&out[..3], &[(0.0, 0.0), (99.0, 99.0), (100.0, 100.0)]);
    }

    #[test]
    fn decimation_orders_min_and_max_in_time() {
        // One column, max before min.
        let pts = [(0.0, 1.0), (1.0, 5.0), (2.0, 0.0), (3.0, -2.0), (4.0, 1.0)];
        let mut out = Vec::new();
        decimate_minmax(&pts, 0.0, 4.0, 1, &mut out);
        assert_eq!(out, vec![(1.0, 5.0), (3.0, -2.0)]);
        // A flat column emits one point.
        let flat = [(0.0, 2.0), (1.0, 2.0), (2.0, 2.0)];
        decimate_minmax(&flat, 0.0, 2.0, 1, &mut out);
        assert_eq!(out, vec![(0.0, 2.0)]);
    }

    #[test]
    fn decimation_single_sample_column_emitted_once() {
        // 3 columns over [0, 3): column 1 has only t = 1.5.
        let pts = [
            (0.0, 0.0),
            (0.2, 1.0),
            (0.4, 2.0),
            (1.5, 7.0),
            (2.1, 3.0),
            (2.5, 1.0),
            (2.9, 4.0),
        ];
        let mut out = Vec::new();
        decimate_minmax(&pts, 0.0, 3.0, 3, &mut out);
        assert_eq!(
            out,
            vec![(0.0, 0.0), (0.4, 2.0), (1.5, 7.0), (2.5, 1.0), (2.9, 4.0)]
        );
    }

    #[test]
    fn few_points_pass_through_and_empty_gives_empty() {
        let pts = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)];
        let mut out = vec![(9.0, 9.0)];
        decimate_minmax(&pts, 0.0, 2.0, 2, &mut out);
        assert_eq!(out.len(), 3);
        assert_eq!(out[0], (0.0, 1.0));
        assert!(out[1].1.is_nan());
        let six: Vec<_> = (0..6).map(|i| (i as f64, (i * i) as f64)).collect();
        decimate_minmax(&six, 0.0, 5.0, 3, &mut out);
        assert_eq!(out, six);

        decimate_minmax(&[], 0.0, 1.0, 100, &mut out);
        assert!(out.is_empty());
        decimate_minmax(&[], f64::NAN, f64::NAN, 0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn decimation_survives_degenerate_ranges_and_nan() {
        let pts: Vec<_> = (0..100)
            .map(|i| (i as f64, if i % 7 == 0 { f64::NAN } else { i as f64 }))
            .collect();
        let mut out = Vec::new();
        for (t0, t1) in [
            (f64::NAN, 10.0),
            (5.0, 5.0),
            (10.0, 0.0),
            (f64::NEG_INFINITY, f64::INFINITY),
        ] {
            decimate_minmax(&pts, t0, t1, 10, &mut out);
            assert!(!out.is_empty());
            assert!(out.len() <= 20);
            assert!(is_sorted_by_t(&out));
            assert!(out.iter().all(|p| p.1.is_finite()));
        }
        // columns = 0 behaves as 1: the min and the max.
        decimate_minmax(&pts, 0.0, 99.0, 0, &mut out);
        assert_eq!(out, vec![(1.0, 1.0), (99.0, 99.0)]);
        // Points outside [t0, t1] land in the edge columns.
        decimate_minmax(&pts, 40.0, 60.0, 2, &mut out);
        // (49 is a multiple of 7, so NaN: 48 is the first column's max.)
        assert_eq!(
            out,
            vec![(1.0, 1.0), (48.0, 48.0), (50.0, 50.0), (99.0, 99.0)]
        );
        // All NaN: nothing to draw.
        let nan = vec![(0.0, f64::NAN); 50];
        decimate_minmax(&nan, 0.0, 1.0, 10, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn decimation_reuses_out_without_allocating() {
        let a: Vec<_> = (0..1500).map(|i| (i as f64, (i as f64).sin())).collect();
        let b: Vec<_> = (0..1500).map(|i| (i as f64, (i as f64).cos())).collect();
        let mut out = Vec::new();
        decimate_minmax(&a, 0.0, 1499.0, 110, &mut out);
        let (cap, ptr) = (out.capacity(), out.as_ptr());
        assert!(cap >= 220);
        for pts in [&b, &a, &b] {
            decimate_minmax(pts, 0.0, 1499.0, 110, &mut out);
            assert_eq!(out.capacity(), cap);
            assert_eq!(out.as_ptr(), ptr);
            assert!(out.len() <= 220);
        }
    }

    #[test]
    fn tracebuf_compacts_to_last_capacity_points() {
        let mut b = TraceBuf::with_capacity(100);
        let cap0 = b.as_slice().as_ptr();
        for i in 0..200 {
            b.push(i as f64, i as f64);
        }
        assert_eq!(b.len(), 200);
        // The 201st push drops the oldest 101, leaving the last 100.
        b.push(200.0, 200.0);
        assert_eq!(b.len(), 100);
        assert_eq!(b.as_slice()[0], (101.0, 101.0));
        assert_eq!(b.last(), Some((200.0, 200.0)));
        // No reallocation: room for 2 × capacity + 1 was reserved.
        assert_eq!(b.as_slice().as_ptr(), cap0);
        for i in 201..10_000 {
            b.push(i as f64, i as f64);
            assert!((100..=200).contains(&b.len()));
            assert_eq!(b.last(), Some((i as f64, i as f64)));
        }
        // Contiguous and sorted, ending with the newest.
        let s = b.as_slice();
        assert!(s.windows(2).all(|w| w[1].0 - w[0].0 == 1.0));
        assert_eq!(s.len(), 9999 - s[0].0 as usize + 1);
        b.clear();
        assert!(b.is_empty());
        assert_eq!(b.last(), None);
    }

    #[test]
    fn tracebuf_ignores_non_finite_and_backwards() {
        let mut b = TraceBuf::with_capacity(10);
        b.push(0.0, 1.0);
        b.push(1.0, f64::NAN);
        b.push(1.0, f64::INFINITY);
        b.push(f64::NAN, 1.0);
        b.push(-1.0, 2.0);
        b.push(0.0, 3.0); // equal t is kept
        b.push(2.0, 4.0);
        assert_eq!(b.as_slice(), &[(0.0, 1.0), (0.0, 3.0), (2.0, 4.0)]);
        // Capacity 0 (and Default) behaves as 1.
        let mut d = TraceBuf::default();
        for i in 0..5 {
            d.push(i as f64, 0.0);
            assert!((1..=2).contains(&d.len()));
        }
        assert_eq!(d.last(), Some((4.0, 0.0)));
    }

    #[test]
    fn tracebuf_window_boundaries() {
        let mut b = TraceBuf::with_capacity(1000);
        for i in 0..100 {
            b.push(i as f64 * 0.5, i as f64);
        }
        // Both ends inclusive, exactly on samples.
        let w = b.window(10.0, 20.0);
        assert_eq!(w.first(), Some(&(10.0, 20.0)));
        assert_eq!(w.last(), Some(&(20.0, 40.0)));
        assert_eq!(w.len(), 21);
        // Between samples.
        let w = b.window(10.25, 19.75);
        assert_eq!(w.first(), Some(&(10.5, 21.0)));
        assert_eq!(w.last(), Some(&(19.5, 39.0)));
        // Covering everything, outside, single point, reversed, NaN.
        assert_eq!(b.window(-1.0, 1e9).len(), 100);
        assert_eq!(b.window(f64::NEG_INFINITY, f64::INFINITY).len(), 100);
        assert!(b.window(100.0, 200.0).is_empty());
        assert!(b.window(-5.0, -1.0).is_empty());
        assert_eq!(b.window(3.0, 3.0), &[(3.0, 6.0)]);
        assert!(b.window(3.1, 3.2).is_empty());
        assert!(b.window(20.0, 10.0).is_empty());
        assert!(b.window(f64::NAN, 10.0).is_empty());
        assert!(b.window(0.0, f64::NAN).is_empty());
        assert!(TraceBuf::default().window(0.0, 1.0).is_empty());
        // With repeated t, all samples at a boundary are included.
        let mut r = TraceBuf::with_capacity(10);
        for (t, y) in [(0.0, 0.0), (1.0, 1.0), (1.0, 2.0), (2.0, 3.0)] {
            r.push(t, y);
        }
        assert_eq!(r.window(1.0, 1.0), &[(1.0, 1.0), (1.0, 2.0)]);
        assert_eq!(r.window(0.5, 2.0).len(), 3);
    }

    #[test]
    fn auto_bounds_pads_and_centres() {
        let a = [(0.0, 0.0), (1.0, 500.0)];
        assert_eq!(auto_bounds(&[&a], 1.0), [-25.0, 525.0]);
        // Over several series, ignoring non-finite values.
        let b = [(0.0, 100.0), (1.0, f64::NAN), (2.0, f64::NEG_INFINITY)];
        let c = [(0.0, -100.0)];
        assert_eq!(auto_bounds(&[&b, &c], 1.0), [-110.0, 110.0]);
        // Flat at 3 with min_span 2.
        let flat = [(0.0, 3.0), (1.0, 3.0)];
        assert_eq!(auto_bounds(&[&flat], 2.0), [2.0, 4.0]);
        // Nearly flat: widened to min_span around the centre.
        let near = [(0.0, 9.9), (1.0, 10.1)];
        let [lo, hi] = auto_bounds(&[&near], 2.0);
        assert!((lo - 9.0).abs() < 1e-12 && (hi - 11.0).abs() < 1e-12);
        // Empty and all-NaN.
        assert_eq!(auto_bounds(&[], 2.0), [-1.0, 1.0]);
        assert_eq!(auto_bounds(&[&[], &[(0.0, f64::NAN)]], 10.0), [-5.0, 5.0]);
        // Bad min_span is taken as 1.
        assert_eq!(auto_bounds(&[&flat], f64::NAN), [2.5, 3.5]);
        assert_eq!(auto_bounds(&[], -3.0), [-0.5, 0.5]);
        // Huge values do not overflow to infinity.
        let huge = [(0.0, -f64::MAX), (1.0, f64::MAX)];
        let [lo, hi] = auto_bounds(&[&huge], 1.0);
        assert!(lo.is_finite() && hi.is_finite() && lo < hi);
    }

    #[test]
    fn nice_bounds_rounds_outward() {
        // 550 / 4 = 137.5 → step 200.
        assert_eq!(nice_bounds([-25.0, 525.0], 4), ([-200.0, 600.0], 200.0));
        assert_eq!(nice_bounds([0.0, 10.0], 4), ([0.0, 10.0], 2.5));
        assert_eq!(nice_bounds([0.0, 1000.0], 4), ([0.0, 1000.0], 250.0));
        assert_eq!(nice_bounds([0.0, 1.0], 5), ([0.0, 1.0], 0.2));
        assert_eq!(nice_bounds([-1.05, 1.05], 4), ([-2.0, 2.0], 1.0));
        assert_eq!(nice_bounds([0.03, 0.97], 10), ([0.0, 1.0], 0.1));
        assert_eq!(nice_bounds([0.13, 0.31], 2), ([0.1, 0.4], 0.1));
        assert_eq!(nice_bounds([2.0, 4.0], 4), ([2.0, 4.0], 0.5));
        assert_eq!(nice_bounds([0.0, 9.0], 1), ([0.0, 10.0], 10.0));
        // Reversed, flat, non-finite, n = 0.
        assert_eq!(nice_bounds([525.0, -25.0], 4), ([-200.0, 600.0], 200.0));
        assert_eq!(nice_bounds([0.0, 0.0], 4), ([-0.5, 0.5], 0.25));
        assert_eq!(nice_bounds([100.0, 100.0], 2), ([95.0, 105.0], 5.0));
        assert_eq!(nice_bounds([f64::NAN, 3.0], 4), ([0.0, 1.0], 0.25));
        assert_eq!(nice_bounds([0.0, 7.0], 0), ([0.0, 10.0], 10.0));
    }

    #[test]
    fn nice_bounds_always_contains_input_with_a_nice_step() {
        for &(lo, hi) in &[
            (-3.7, 12.2),
            (0.001, 0.0173),
            (-1e6, 3e6),
            (123.456, 123.457),
            (-0.2, -0.1),
        ] {
            for n in 1..12 {
                let ([a, b], step) = nice_bounds([lo, hi], n);
                assert!(a <= lo && b >= hi, "{lo} {hi} {n}: {a} {b}");
                let intervals = (b - a) / step;
                assert!((intervals - intervals.round()).abs() < 1e-6);
                let intervals = intervals.round() as usize;
                assert!(
                    2 * intervals > n && intervals <= n + 1,
                    "{lo} {hi} {n}: {intervals}"
                );
                let m = step / 10f64.powf(step.log10().floor());
                assert!(
                    [1.0, 2.0, 2.5, 5.0].iter().any(|c| (m - c).abs() < 1e-9),
                    "{step}"
                );
            }
        }
    }

    #[test]
    fn tick_labels_use_needed_decimals() {
        assert_eq!(
            tick_labels([0.0, 1000.0], 4, None),
            ["0", "250", "500", "750", "1000"]
        );
        assert_eq!(tick_labels([0.0, 1.0], 2, None), ["0.0", "0.5", "1.0"]);
        assert_eq!(
            tick_labels([0.0, 10.0], 4, Some("s")),
            ["0.0", "2.5", "5.0", "7.5", "10.0 s"]
        );
        assert_eq!(tick_labels([0.0, 10.0], 2, Some("s")), ["0", "5", "10 s"]);
        assert_eq!(
            tick_labels([-200.0, 600.0], 4, Some("°")),
            ["-200", "0", "200", "400", "600 °"]
        );
        assert_eq!(
            tick_labels([-0.3, 0.3], 3, None),
            ["-0.3", "-0.1", "0.1", "0.3"]
        );
        // Step 0.1 from 0: no float noise, no "-0".
        assert_eq!(
            tick_labels([-0.2, 0.2], 4, None),
            ["-0.2", "-0.1", "0.0", "0.1", "0.2"]
        );
        // lo needs more decimals than the step.
        assert_eq!(tick_labels([0.5, 2.5], 2, None), ["0.5", "1.5", "2.5"]);
        // A step no decimal count shows exactly: two significant digits.
        assert_eq!(
            tick_labels([0.0, 1.0], 3, None),
            ["0.00", "0.33", "0.67", "1.00"]
        );
        // Seconds-ago axis.
        assert_eq!(
            tick_labels([-10.0, 0.0], 2, Some("s")),
            ["-10", "-5", "0 s"]
        );
    }

    #[test]
    fn tick_labels_edge_cases() {
        assert_eq!(tick_labels([3.0, 7.0], 0, Some("s")), ["3 s"]);
        assert_eq!(tick_labels([0.0, 1.0], 1, Some("")), ["0", "1"]);
        let l = tick_labels([f64::NAN, 1.0], 2, None);
        assert_eq!(l.len(), 3);
        let l = tick_labels([0.0, f64::INFINITY], 2, None);
        assert_eq!(l.len(), 3);
        assert_eq!(tick_labels([5.0, 5.0], 2, None), ["5", "5", "5"]);
    }

    #[test]
    fn shift_t_moves_origin() {
        let pts = [(10.0, 1.0), (10.5, 2.0), (12.0, 3.0)];
        let mut out = vec![(0.0, 0.0); 7];
        shift_t(&pts, 10.5, &mut out);
        assert_eq!(out, vec![(-0.5, 1.0), (0.0, 2.0), (1.5, 3.0)]);
        shift_t(&[], 1.0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn pipeline_window_decimate_shift() {
        // A 1 kHz trace, the last 1.5 s shown in 110 columns as "seconds ago".
        let mut b = TraceBuf::with_capacity(5000);
        for i in 0..20_000 {
            let t = i as f64 * 0.001;
            b.push(t, if i == 19_000 { 50.0 } else { t.sin() });
        }
        let now = b.last().map_or(0.0, |p| p.0);
        let w = b.window(now - 1.5, now);
        assert!((1500..=1501).contains(&w.len()), "{}", w.len());
        let mut dec = Vec::new();
        decimate_minmax(w, now - 1.5, now, 110, &mut dec);
        let mut shifted = Vec::new();
        shift_t(&dec, now, &mut shifted);
        assert!(shifted.len() <= 220);
        assert!(shifted.iter().all(|p| (-1.5 - 1e-9..=1e-9).contains(&p.0)));
        assert!(shifted.iter().any(|p| p.1 == 50.0));
        let yb = auto_bounds(&[&shifted], 1.0);
        let (nb, _) = nice_bounds(yb, 4);
        assert!(nb[0] <= yb[0] && nb[1] >= 50.0);
        assert_eq!(tick_labels(nb, 4, None).len(), 5);
    }
}
