//! Allocations on the control loop's thread, per tick (issue 16: "allocation on the
//! tick"): a lab 2 position run on the simulator in virtual time, its samples formatted
//! to CSV (to `io::sink`) and sent down a channel as the TUI's are, counted by a global
//! allocator that counts, per thread, each allocation and its bytes. The run's set-up and
//! warm-up (the live figures' windows fill in 20 s) are taken out by running 30 s and
//! 40 s and dividing the difference by the 500 ticks between them. The TUI's path is counted too: its lab session as the experiment, and
//! its recorder writing a datalog to a file through the writer thread. Target: 0
//! allocations per tick. Run with `cargo bench --bench tick_allocs` (a second).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::mpsc;

use nxtscope::backend::Port;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::datalog::DatalogWriter;
use nxtscope::engine::{self, ChannelSink, Clock, EngineConfig, SampleSink};
use nxtscope::experiment::PositionExperiment;
use nxtscope::session::lab::{Lab, LabCommand};
use nxtscope::session::recorder::{Recorder, RecorderCmd};

thread_local! {
    static COUNT: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
}

struct Counting;

// SAFETY: every call is passed to the system allocator unchanged; the counter is a
// thread-local `Cell` with a const initialiser, which allocates nothing.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| {
            let (n, b) = c.get();
            c.set((n + 1, b + layout.size() as u64));
        });
        // SAFETY: the caller's layout, as given.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as allocated by `alloc` above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| {
            let (n, b) = c.get();
            c.set((n + 1, b + new_size as u64));
        });
        // SAFETY: as allocated by `alloc` above, with the caller's new size.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn counted() -> (u64, u64) {
    COUNT.with(Cell::get)
}

/// Allocations and bytes on this thread for a `duration_s` run.
fn position_run(duration_s: f64, channel: bool) -> (u64, u64) {
    let mut brick = SimBrick::new(SimConfig {
        friction: true,
        noise_deg: 0.5,
        seed: 1,
        ..SimConfig::default()
    })
    .expect("valid simulator config");
    let gains = PidGains {
        kp: 1.0,
        ki: 0.2,
        kd: 0.02,
    };
    let mut exp =
        PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).expect("valid experiment");
    let mut writer = DatalogWriter::new(std::io::sink(), "bench.csv").expect("header");
    let (tx, rx) = mpsc::sync_channel(4096);
    let mut ui = ChannelSink::new(tx);
    let config = EngineConfig::new(0.020, duration_s, Clock::Virtual);
    let before = counted();
    if channel {
        let mut sinks: [&mut dyn SampleSink; 2] = [&mut writer, &mut ui];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).expect("run");
    } else {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut writer];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).expect("run");
    }
    let after = counted();
    drop(rx);
    (after.0 - before.0, after.1 - before.1)
}

/// Allocations and bytes on this thread for a `duration_s` TUI session: the lab's step
/// to 500° in mode 2, its samples sent to the screen's channel and, when `recording`,
/// to a datalog in `dir` through the recorder's writer thread. The ticks are 100 µs
/// apart in wall time, so that the writer keeps up as it does at 20 ms.
fn tui_run(duration_s: f64, recording: bool, dir: &std::path::Path) -> (u64, u64) {
    let mut brick = SimBrick::new(SimConfig::default()).expect("valid simulator config");
    let info = nxtscope::backend::Backend::info(&brick);
    let gains = PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.02,
    };
    let (lab_tx, lab_rx) = mpsc::channel();
    let (ev_tx, _ev_rx) = mpsc::channel();
    let mut lab = Lab::new(Port::A, 0.020, gains, lab_rx, ev_tx).expect("lab");
    lab_tx
        .send(LabCommand::Setpoint(500.0))
        .expect("lab listens");
    let (rec_tx, rec_rx) = mpsc::channel();
    let (recev_tx, _recev_rx) = mpsc::channel();
    let health = std::sync::Arc::new(engine::LoopHealth::default());
    let mut recorder = Recorder::new(rec_rx, recev_tx, info, 20.0, Clock::Virtual, health);
    if recording {
        let path = dir.join(format!("tui_{duration_s}.csv"));
        let file = std::fs::File::create(&path).expect("log file");
        let writer = DatalogWriter::new(file, path.display().to_string()).expect("header");
        rec_tx
            .send(RecorderCmd::Start(path, Box::new(writer)))
            .expect("recorder listens");
    }
    let (tx, rx) = mpsc::sync_channel(4096);
    let mut ui = ChannelSink::new(tx);
    let mut stepper =
        engine::Stepper::new(&mut brick, &lab, 0.020, Clock::Virtual).expect("stepper");
    let (_controls_tx, controls) = mpsc::channel();
    let ticks = (duration_s / 0.020).round() as usize;
    let before = counted();
    for _ in 0..ticks {
        let mut sinks: [&mut dyn SampleSink; 2] = [&mut ui, &mut recorder];
        stepper
            .tick(&mut brick, &mut lab, &mut sinks, &controls)
            .expect("tick");
        // The writer thread's time to keep up, as the 20 ms of a real tick give it.
        std::thread::sleep(std::time::Duration::from_micros(100));
    }
    let after = counted();
    drop(rx);
    (after.0 - before.0, after.1 - before.1)
}

fn print(label: &str, short: (u64, u64), long: (u64, u64)) {
    let ticks = 500.0;
    println!(
        "tick_allocs/{label:<26} {:>6.2} allocations/tick  {:>7.1} bytes/tick  (30 s run: {} allocations)",
        (long.0 as f64 - short.0 as f64) / ticks,
        (long.1 as f64 - short.1 as f64) / ticks,
        short.0
    );
}

fn main() {
    for (label, channel) in [("position_csv", false), ("position_csv+ui_channel", true)] {
        print(
            label,
            position_run(30.0, channel),
            position_run(40.0, channel),
        );
    }
    let dir = std::env::temp_dir().join(format!("nxtscope-bench-allocs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for (label, recording) in [
        ("tui_lab_session", false),
        ("tui_lab_session_recording", true),
    ] {
        print(
            label,
            tui_run(30.0, recording, &dir),
            tui_run(40.0, recording, &dir),
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
