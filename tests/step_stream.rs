//! The streamed step metrics (`control::step_stream`, what a run of any length uses) give
//! exactly what the batch `metrics::step_metrics` gives on the same samples: the same
//! numbers to the bit and the same errors, on step responses of every shape (slow, fast,
//! overshooting, never arriving, the wrong way, noisy and quantised like the encoder) and
//! on garbage (NaN, ∞, time going back, a zero step, a bad band).

use proptest::collection::vec;
use proptest::prelude::*;
use std::cell::Cell;

use proptest::test_runner::{Config, TestRunner};

use nxtscope::control::metrics::step_metrics;
use nxtscope::control::step_stream::StepMetricsStream;

/// A runner of `cases` cases from a fixed seed (every byte `seed`), that writes no
/// failure file: the same cases on every machine.
fn runner(cases: u32, seed: u8) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        proptest::test_runner::TestRng::from_seed(
            proptest::test_runner::RngAlgorithm::ChaCha,
            &[seed; 32],
        ),
    )
}

fn both(t: &[f64], y: &[f64], t0: f64, y0: f64, sp: f64, band: f64) -> (String, String) {
    let batch = step_metrics(t, y, t0, y0, sp, band);
    let mut s = StepMetricsStream::new(t0, y0, sp, band);
    for (&t, &y) in t.iter().zip(y) {
        s.push(t, y);
    }
    // Debug prints every f64 in its shortest round-trip form: equal strings are equal bits.
    (format!("{batch:?}"), format!("{:?}", s.finish()))
}

/// The shape of a second-order step response: ωn rad/s, ζ, the amplitude of a
/// deterministic wiggle (deg), and whether it is rounded to whole degrees like the encoder.
#[derive(Debug, Clone, Copy)]
struct Shape {
    wn: f64,
    zeta: f64,
    wiggle: f64,
    quantise: bool,
}

/// A second-order step response from `y0` to `sp`, `n` samples every `dt`.
fn response(n: usize, dt: f64, y0: f64, sp: f64, shape: Shape) -> (Vec<f64>, Vec<f64>) {
    let Shape {
        wn,
        zeta,
        wiggle,
        quantise,
    } = shape;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let y = t
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let wd = wn * (1.0 - zeta * zeta).abs().sqrt().max(1e-3);
            let r =
                1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
            let v = y0 + (sp - y0) * r + wiggle * ((k as f64) * 1.7).sin();
            if quantise { v.round() } else { v }
        })
        .collect();
    (t, y)
}

#[test]
fn streamed_equals_batch_on_step_responses() {
    let mut runner = runner(2000, 7);
    let strategy = (
        2usize..400,
        prop_oneof![Just(0.02), Just(0.001), 0.0005f64..0.1],
        -1000.0f64..1000.0,
        prop_oneof![-2000.0f64..2000.0, Just(0.0)],
        1.0f64..80.0,
        0.05f64..2.5,
        prop_oneof![Just(0.0), 0.0f64..20.0],
        any::<bool>(),
        prop_oneof![Just(0.0), -1.0f64..3.0],
        prop_oneof![Just(0.02), Just(0.05), -0.5f64..1.5],
    );
    // How many cases gave a rise time and a settling time, so that the equality is not
    // only that of two errors.
    let (rose, settled) = (Cell::new(0u32), Cell::new(0u32));
    runner
        .run(
            &strategy,
            |(n, dt, y0, sp, wn, zeta, wiggle, q, t0, band)| {
                let (t, y) = response(
                    n,
                    dt,
                    y0,
                    sp,
                    Shape {
                        wn,
                        zeta,
                        wiggle,
                        quantise: q,
                    },
                );
                let (batch, stream) = both(&t, &y, t0, y0, sp, band);
                if let Ok(m) = step_metrics(&t, &y, t0, y0, sp, band) {
                    rose.set(rose.get() + u32::from(m.rise_time_s.is_some()));
                    settled.set(settled.get() + u32::from(m.settling_time_s.is_some()));
                }
                prop_assert_eq!(batch, stream);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        rose.get() > 800 && settled.get() > 300,
        "rose {rose:?}, settled {settled:?} of 2000"
    );
}

#[test]
fn streamed_equals_batch_on_garbage() {
    let value = prop_oneof![
        4 => -500.0f64..500.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(1e308),
        1 => Just(-1e308),
    ];
    let strategy = (
        vec((value.clone(), value.clone()), 0..40),
        prop_oneof![Just(0.0), value.clone()],
        prop_oneof![Just(0.0), value.clone()],
        value.clone(),
        prop_oneof![Just(0.02), -0.5f64..1.5, Just(f64::NAN)],
    );
    let mut runner = runner(3000, 11);
    runner
        .run(&strategy, |(rows, t0, y0, sp, band)| {
            // Times that mostly increase (a running sum of |dt|), with the garbage kept.
            let mut acc = 0.0;
            let t: Vec<f64> = rows
                .iter()
                .map(|&(dt, _)| {
                    acc += if dt.is_finite() { dt.abs() * 1e-3 } else { dt };
                    acc
                })
                .collect();
            let y: Vec<f64> = rows.iter().map(|&(_, y)| y).collect();
            let (batch, stream) = both(&t, &y, t0, y0, sp, band);
            prop_assert_eq!(&batch, &stream);
            // And on the raw values as times, going back and forth.
            let raw_t: Vec<f64> = rows.iter().map(|&(dt, _)| dt).collect();
            let (batch, stream) = both(&raw_t, &y, t0, y0, sp, band);
            prop_assert_eq!(batch, stream);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

/// The metrics of `s`'s ramp, which rises (10 % to 90 %) in 0.8 s, is in its 2 % band
/// from 1.0 s and does not overshoot.
fn rises_in_08_s_settles_at_1_s(s: &StepMetricsStream) -> nxtscope::control::metrics::StepMetrics {
    let m = s.finish().unwrap_or_else(|e| panic!("{e}"));
    assert!(
        (m.rise_time_s.unwrap_or(f64::NAN) - 0.8).abs() < 1e-12,
        "{m:?}"
    );
    assert!(
        (m.settling_time_s.unwrap_or(f64::NAN) - 1.0).abs() < 1e-12,
        "{m:?}"
    );
    assert_eq!(m.overshoot_pct, 0.0);
    m
}

#[test]
fn streamed_metrics_of_a_known_step() {
    // A hand-checked case, so that equality with the batch code is not all that is
    // pinned: a ramp 0 → 100° over 1 s sampled every 0.1 s, then 100° held, set-point
    // 100°, band 2 %. 10 % is first reached at t = 0.1 s and 90 % at t = 0.9 s: rise
    // 0.8 s; inside the band (≥ 98°) from t = 1.0 s; no overshoot; peak 100° at 1.0 s.
    let mut s = StepMetricsStream::new(0.0, 0.0, 100.0, 0.02);
    for k in 0..=20 {
        let t = f64::from(k) * 0.1;
        s.push(t, (f64::from(k) * 10.0).min(100.0));
    }
    let m = rises_in_08_s_settles_at_1_s(&s);
    assert_eq!(m.peak_deg, 100.0);
    assert!((m.peak_time_s - 1.0).abs() < 1e-12);
    assert_eq!(m.steady_state_error_deg, 0.0);
}

#[test]
fn streamed_metrics_of_a_falling_step_that_lands_on_10_and_90_pct() {
    // Hand-checked: 0 → −100° in steps of −10° every 0.1 s, then held. The samples at
    // 0.1 s and 0.9 s are exactly 10 % and 90 % of the step, which counts as reached
    // (python-control's `>=`, in the step's direction): rise 0.8 s, as for a rising
    // step; settled (within 2 %, at −98° or below) from 1.0 s.
    let mut s = StepMetricsStream::new(0.0, 0.0, -100.0, 0.02);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for k in 0..=20 {
        t.push(f64::from(k) * 0.1);
        y.push(-(f64::from(k) * 10.0).min(100.0));
        s.push(t[k as usize], y[k as usize]);
    }
    let m = rises_in_08_s_settles_at_1_s(&s);
    assert_eq!(m.peak_deg, -100.0);
    // The batch code agrees.
    assert_eq!(
        format!("{:?}", step_metrics(&t, &y, 0.0, 0.0, -100.0, 0.02)),
        format!("{:?}", s.finish())
    );
}
