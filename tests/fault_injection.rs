//! Fault injection of the brick client: a short position run (`engine::run`, an
//! `NxtBackend` on the virtual brick over a pseudo-terminal, `Clock::Real`, 0.3 s) over a
//! link that drops, garbles, truncates or delays, the fault starting at every telegram
//! N of the run in turn (every N from 1 to past the run's telegram count, not sampled;
//! the delay by time, every 20 ms). Whatever happens, the outcome must keep the
//! promise the engine makes a student:
//!
//! - `Ok`: the motors are stopped, in the firmware's own view;
//! - an error: either its message says the motors "may still run", or they are stopped.
//!
//! Never an error that does not say it while a motor still runs, never Ok with a motor
//! running. The motors are judged before the client is dropped (its `Drop` sends a last
//! coast, which would hide a run that ended without stopping them).

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::Brick;

use nxtscope::backend::nxt::emulate::{Emulator, EmulatorConfig};
use nxtscope::backend::{Backend, Port, RunState};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::engine::{self, Clock, EngineConfig, EngineError, MemorySink, SampleSink};
use nxtscope::experiment::PositionExperiment;

/// The client's reply time-out in these runs.
const TIMEOUT: Duration = Duration::from_millis(100);

/// The run: lab 2's 500° step on port A (Kp 1, Kd 0.02), 20 ms, 0.3 s on the wall clock.
fn short_run(nxt: &mut dyn Backend) -> Result<engine::RunReport, EngineError> {
    let gains = PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.02,
    };
    let mut exp = PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).unwrap();
    let config = EngineConfig::new(0.02, 0.3, Clock::Real);
    let mut mem = MemorySink::default();
    let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
    engine::run(nxt, &mut exp, &config, &mut sinks)
}

/// What still drives a motor, in the firmware's view (as `common::assert_stopped`
/// judges it, without panicking): `None` when every motor is stopped.
fn still_running(emu: &mut Emulator) -> Option<String> {
    emu.brick_mut().advance_ms(150);
    for port in Port::ALL {
        let b = emu.brick().output(port);
        if b.speed != 0 || RunState::from_code(b.run_state) != RunState::Idle || b.actual_speed != 0
        {
            return Some(format!(
                "port {port}: power {}, run state {:?}, PWM applied {}",
                b.speed,
                RunState::from_code(b.run_state),
                b.actual_speed
            ));
        }
    }
    emu.brick_mut().advance_ms(1000);
    for port in Port::ALL {
        let v = emu.sim().true_speed_dps(port);
        if v.abs() >= 1.0 {
            return Some(format!("port {port} still turns at {v} deg/s"));
        }
    }
    None
}

/// What runs alongside a run: told when it ends, holding the brick's latency (µs).
type During = Box<dyn FnOnce(&AtomicBool, &AtomicU64) + Send>;

/// One run on a brick with `config`; `during` runs on a thread alongside (it may change
/// the brick's latency) until the run ends. The broken promise, if any.
fn one_run(
    what: &str,
    config: EmulatorConfig,
    during: Option<During>,
) -> (Result<(), String>, String) {
    let brick = Brick::start(config);
    let mut nxt = brick.connect();
    nxt.client_mut().set_timeout(TIMEOUT);
    let done = Arc::new(AtomicBool::new(false));
    let helper = during.map(|f| {
        let (done, latency) = (Arc::clone(&done), Arc::clone(&brick.latency_us));
        std::thread::spawn(move || f(&done, &latency))
    });
    let result = short_run(&mut nxt);
    done.store(true, Ordering::Relaxed);
    if let Some(h) = helper {
        h.join().unwrap();
    }
    brick.latency_us.store(0, Ordering::Relaxed);
    let mut emu = brick.finish();
    let running = still_running(&mut emu);
    drop(nxt);
    let outcome = match &result {
        Ok(_) => "Ok".to_string(),
        Err(e) => format!("Err: {e}"),
    };
    let verdict = match (&result, running) {
        (_, None) => Ok(()),
        (Ok(_), Some(r)) => Err(format!("{what}: Ok, but a motor runs: {r}")),
        (Err(e), Some(_)) if e.to_string().contains("may still run") => Ok(()),
        (Err(e), Some(r)) => Err(format!(
            "{what}: an error that does not say \"may still run\" while a motor runs ({r}): {e}"
        )),
    };
    (verdict, outcome)
}

/// How many telegrams the clean run sends, at most: its round trips (the client's RTT
/// count) and as many no-reply telegrams again, plus a margin.
fn telegram_bound() -> u64 {
    static BOUND: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *BOUND.get_or_init(|| {
        let brick = Brick::start(EmulatorConfig::default());
        let mut nxt = brick.connect();
        nxt.client_mut().set_timeout(Duration::from_millis(500));
        short_run(&mut nxt).unwrap();
        let calls = nxt.rtt().count as u64;
        let mut emu = brick.finish();
        assert_eq!(still_running(&mut emu), None, "the clean run");
        drop(nxt);
        2 * (calls + 1) + 4
    })
}

/// Every fault point of one switch; all broken promises reported at once.
fn sweep(switch: &str, config_at: impl Fn(u64) -> EmulatorConfig) {
    let start = Instant::now();
    let bound = telegram_bound();
    let mut broken = Vec::new();
    let mut outcomes = std::collections::BTreeMap::<String, u64>::new();
    for n in 1..=bound {
        let (verdict, outcome) = one_run(&format!("{switch} = {n}"), config_at(n), None);
        if let Err(e) = verdict {
            broken.push(e);
        }
        // Group the outcomes by their kind, for the summary line.
        let kind = if outcome == "Ok" {
            "Ok".to_string()
        } else if outcome.contains("may still run") {
            "Err, may still run".to_string()
        } else {
            "Err, stopped".to_string()
        };
        *outcomes.entry(kind).or_default() += 1;
    }
    println!(
        "fault {switch}: N = 1..={bound} in {:.1} s: {outcomes:?}",
        start.elapsed().as_secs_f64()
    );
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

#[test]
fn a_link_that_drops_at_any_telegram_keeps_the_promise() {
    sweep("drop_after", |n| EmulatorConfig {
        drop_after: Some(n),
        ..EmulatorConfig::default()
    });
}

#[test]
fn garbage_from_any_telegram_on_keeps_the_promise() {
    sweep("garbage_after", |n| EmulatorConfig {
        garbage_after: Some(n),
        ..EmulatorConfig::default()
    });
}

#[test]
fn replies_cut_short_from_any_telegram_on_keep_the_promise() {
    sweep("truncate_after", |n| EmulatorConfig {
        truncate_after: Some(n),
        ..EmulatorConfig::default()
    });
}

/// A delay spike: from `at` into the run, every reply comes 250 ms late (past the 100 ms
/// time-out) for 200 ms, then on time again, so late replies are still on the line when
/// the client sends its next command; at every 20 ms of the run and a little past it.
#[test]
fn a_delay_spike_at_any_time_keeps_the_promise() {
    let start = Instant::now();
    let mut broken = Vec::new();
    let mut outcomes = std::collections::BTreeMap::<&str, u64>::new();
    for at_ms in (0..=360).step_by(20) {
        let spike = Box::new(move |done: &AtomicBool, latency: &AtomicU64| {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_millis(at_ms) {
                if done.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            latency.store(250_000, Ordering::Relaxed);
            std::thread::sleep(Duration::from_millis(200));
            latency.store(0, Ordering::Relaxed);
        });
        let (verdict, outcome) = one_run(
            &format!("delay spike at {at_ms} ms"),
            EmulatorConfig::default(),
            Some(spike),
        );
        if let Err(e) = verdict {
            broken.push(e);
        }
        let kind = if outcome == "Ok" {
            "Ok"
        } else if outcome.contains("may still run") {
            "Err, may still run"
        } else {
            "Err, stopped"
        };
        *outcomes.entry(kind).or_default() += 1;
    }
    println!(
        "fault delay spike: 19 points in {:.1} s: {outcomes:?}",
        start.elapsed().as_secs_f64()
    );
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}
