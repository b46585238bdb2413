//! Allocations on the control loop's thread, per tick (issue 16: "allocation on the
//! tick"): a lab 2 position run on the simulator in virtual time, its samples formatted
//! to CSV (to `io::sink`) and sent down a channel as the TUI's are, counted by a global
//! allocator that counts, per thread, each allocation and its bytes. The run's set-up is
//! taken out by running 10 s and 20 s and dividing the difference by the 500 ticks
//! between them. Target: 0 allocations per tick. Run with `cargo bench --bench
//! tick_allocs` (a second).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::mpsc;

use nxtscope::backend::Port;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::datalog::DatalogWriter;
use nxtscope::engine::{self, ChannelSink, Clock, EngineConfig, SampleSink};
use nxtscope::experiment::PositionExperiment;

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

fn main() {
    for (label, channel) in [("csv", false), ("csv+ui_channel", true)] {
        let short = position_run(10.0, channel);
        let long = position_run(20.0, channel);
        let ticks = 500.0;
        println!(
            "tick_allocs/position_{label:<15} {:>6.2} allocations/tick  {:>7.1} bytes/tick  (10 s run: {} allocations)",
            (long.0 - short.0) as f64 / ticks,
            (long.1 - short.1) as f64 / ticks,
            short.0
        );
    }
}
