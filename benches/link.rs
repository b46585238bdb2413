//! The GETOUTPUTSTATE round trip over a pseudo-terminal to the virtual brick (Bluetooth
//! framing, no added latency). Criterion times the round trip; at the end the client's
//! own round-trip statistics (median and p99 of every call) are printed.
//! Run with `cargo bench --bench link`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::nxt::brick::NxtClient;
use nxtscope::backend::nxt::codec::Command;
use nxtscope::backend::nxt::emulate::{Emulator, EmulatorConfig};
use nxtscope::backend::nxt::serial::SerialTransport;

fn bench_link(c: &mut Criterion) {
    let mut emu = Emulator::open(EmulatorConfig::default()).expect("a pseudo-terminal");
    let path = emu.path().to_path_buf();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let server = std::thread::spawn(move || emu.serve(&s).map(|_| ()));
    let t = SerialTransport::open(&path).expect("the virtual brick");
    let mut client = NxtClient::new(Box::new(t));
    let cmd = Command::GetOutputState { port: 0 };
    c.bench_function("link/getoutputstate_round_trip_pty", |b| {
        b.iter(|| client.call(&cmd).expect("a reply"))
    });
    let r = client.rtt();
    println!(
        "GETOUTPUTSTATE over the pty: {} round trips, median {:.3} ms, p99 {:.3} ms",
        r.count, r.rtt_ms_p50, r.rtt_ms_p99
    );
    stop.store(true, Ordering::Relaxed);
    let _ = server.join();
}

criterion_group!(benches, bench_link);
criterion_main!(benches);
