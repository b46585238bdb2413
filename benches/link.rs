//! The GETOUTPUTSTATE round trip over a pseudo-terminal to the virtual brick (Bluetooth
//! framing, no added latency), and a whole tick's link I/O as the engine does it on a
//! brick: the reads of the ports (A alone; B and C together in one READ IO MAP, against
//! reading them one by one) and each running motor's output with its dead-man. Criterion
//! times each; at the end the client's own round-trip statistics are printed.
//! Run with `cargo bench --bench link`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use criterion::{Criterion, criterion_group, criterion_main};
use nxtscope::backend::nxt::brick::{NxtBackend, NxtClient};
use nxtscope::backend::nxt::codec::Command;
use nxtscope::backend::nxt::emulate::{Emulator, EmulatorConfig};
use nxtscope::backend::nxt::serial::SerialTransport;
use nxtscope::backend::{Backend, OutputCommand, Port};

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
    drop(client);

    let t = SerialTransport::open(&path).expect("the virtual brick");
    let mut brick = NxtBackend::connect(Box::new(t)).expect("the virtual brick");
    let mut states = Vec::new();
    let run = OutputCommand::pwm(50);
    for port in Port::ALL {
        brick.set_output(port, &run).expect("an output");
    }
    let mut group = c.benchmark_group("link/tick");
    group.bench_function("read_a_and_rearm", |b| {
        b.iter(|| {
            brick.read_ports(&[Port::A], &mut states).expect("a read");
            brick.end_tick().expect("the dead-man")
        })
    });
    group.bench_function("read_b_c_together_and_rearm", |b| {
        b.iter(|| {
            brick
                .read_ports(&[Port::B, Port::C], &mut states)
                .expect("a read");
            brick.end_tick().expect("the dead-man")
        })
    });
    group.bench_function("read_b_then_c_and_rearm", |b| {
        b.iter(|| {
            brick.read_port(Port::B).expect("a read");
            brick.read_port(Port::C).expect("a read");
            brick.end_tick().expect("the dead-man")
        })
    });
    group.finish();
    brick.stop_all().expect("a stop");
    stop.store(true, Ordering::Relaxed);
    let _ = server.join();
}

criterion_group!(benches, bench_link);
criterion_main!(benches);
