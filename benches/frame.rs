//! One full TUI frame at 120×40 (mode 2, three traces of 10 s at 50 Hz plus the
//! set-point), drawn into ratatui's TestBackend: target ≤ 1 ms median.
//! Run with `cargo bench --bench frame`.

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::Port;
use nxtscope::datalog::Sample;
use nxtscope::tui::app::App;
use nxtscope::tui::theme::ThemeSet;
use nxtscope::tui::{START_GAINS, view};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn app_with_traces() -> App {
    let themes = ThemeSet::load(None);
    let theme = themes.default_theme().clone();
    let mut app = App::new(Port::A, "sim", 0.02, START_GAINS, themes, theme);
    for k in 0..=500 {
        let t = f64::from(k) * 0.02;
        let a = 500.0 * (1.0 - (-t / 0.3).exp()) + 20.0 * (t * 20.0).sin();
        app.on_sample(&Sample {
            t_s: t,
            port: Port::A,
            setpoint_deg: Some(500.0),
            setpoint_dps: None,
            angle_deg: a.round(),
            speed_dps: 1000.0 * (-t / 0.3).exp(),
            pwm_pct: (100.0 * (-t / 0.5).exp()).round(),
            actual_pwm_pct: 0.0,
            battery_v: 8.28,
            kp: Some(1.0),
            ki: Some(0.0),
            kd: Some(0.02),
            hold: false,
            event: if k == 0 { "step".into() } else { String::new() },
        });
    }
    app.refresh();
    app
}

fn bench_frame(c: &mut Criterion) {
    let app = app_with_traces();
    let mut term = Terminal::new(TestBackend::new(120, 40)).expect("test backend");
    c.bench_function("tui/frame_120x40_three_traces_10s_50hz", |b| {
        b.iter(|| {
            term.draw(|f| view::draw(&app, f)).expect("draw");
        })
    });
}

criterion_group!(benches, bench_frame);
criterion_main!(benches);
