//! The USB transport end to end without a brick: the real `UsbTransport` code (no framing,
//! the 64-byte reply buffer, short writes, libusb errors as typed link errors) on the fake
//! NXT of `usb_fake`, which a virtual brick serves. Lab 2 over it gives the same step as
//! the in-process simulator, and a time-out, a stall and an unplug are named errors.

mod common;

use std::time::{Duration, Instant};

use nxtscope::backend::nxt::brick::{NxtBackend, NxtClient, NxtError};
use nxtscope::backend::nxt::codec::{Command, Reply};
use nxtscope::backend::nxt::emulate::EmulatorConfig;
use nxtscope::backend::nxt::serial::{LinkError, Transport};
use nxtscope::backend::nxt::usb::{
    ENDPOINT_IN, ENDPOINT_OUT, PACKET_LEN, TIMEOUT, TransferFault, UsbTransport,
};
use nxtscope::backend::nxt::usb_fake::{FakeFaults, FakeUsbNxt};
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::backend::{Backend, Port, RunState};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::engine::{self, Clock, EngineConfig, EngineError, MemorySink, SampleSink};
use nxtscope::experiment::PositionExperiment;

/// A fake brick on USB (a new virtual brick: its clock starts now) with `faults`.
fn fake(faults: FakeFaults) -> FakeUsbNxt {
    FakeUsbNxt::open(EmulatorConfig::default(), faults).unwrap()
}

/// The real transport on (a clone of) `fake`.
fn transport(fake: &FakeUsbNxt) -> UsbTransport {
    UsbTransport::with_endpoints(fake.clone())
}

/// An [`NxtBackend`] on `fake` through the real transport.
fn connect(fake: &FakeUsbNxt) -> NxtBackend {
    NxtBackend::connect(Box::new(transport(fake))).unwrap()
}

/// What a transfer error's source says happened, if it is one the transport names.
fn fault(e: &LinkError) -> Option<TransferFault> {
    match e {
        LinkError::Read { source, .. } | LinkError::Write { source, .. } => source
            .get_ref()
            .and_then(|s| s.downcast_ref::<TransferFault>())
            .copied(),
        _ => None,
    }
}

/// The link error inside a client's error.
fn link(e: NxtError) -> LinkError {
    match e {
        NxtError::Link { source, .. } => source,
        other => panic!("not a link error: {other}"),
    }
}

#[test]
fn lab_2_over_fake_usb_matches_the_in_process_simulator() {
    let _one_at_a_time = common::realtime_lock();
    let dev = fake(FakeFaults::default());
    let mut nxt = connect(&dev);
    let on_usb = common::lab2_step(&common::lab2_run(&mut nxt, Clock::Real, 2.0));
    let mut sim = SimBrick::new(SimConfig::default()).unwrap();
    let in_process = common::lab2_step(&common::lab2_run(&mut sim, Clock::Virtual, 2.0));
    eprintln!("over fake USB: {on_usb:?}\nin process:    {in_process:?}");
    // The serial test's tolerances (tests/nxt.rs): rise and settling within 10 %, the
    // final error within 1°. It asserts no overshoot; here within 10 % of the simulator's
    // or 1 percentage point, whichever is larger.
    let close = |a: f64, b: f64| (a - b).abs() <= 0.10 * b.abs().max(0.05);
    let (ru, rs) = (on_usb.rise_time_s.unwrap(), in_process.rise_time_s.unwrap());
    assert!(close(ru, rs), "rise {ru} vs {rs}");
    let (su, ss) = (
        on_usb.settling_time_s.unwrap(),
        in_process.settling_time_s.unwrap(),
    );
    assert!(close(su, ss), "settling {su} vs {ss}");
    let (ou, os) = (on_usb.overshoot_pct, in_process.overshoot_pct);
    assert!(
        (ou - os).abs() <= (0.10 * os.abs()).max(1.0),
        "overshoot {ou} vs {os}"
    );
    assert!(
        on_usb.steady_state_error_deg.abs() <= 1.0,
        "{}",
        on_usb.steady_state_error_deg
    );
    let rtt = nxt.rtt();
    assert!(rtt.count > 100 && rtt.rtt_ms_p50 < 20.0, "{rtt:?}");

    // Every telegram was one bulk transfer of at most a packet, every reply read into a
    // 64-byte buffer, and nothing failed.
    let log = dev.transfers();
    assert!(log.iter().all(|t| t.outcome.is_ok()), "{log:?}");
    let outs: Vec<_> = log.iter().filter(|t| t.is_out()).collect();
    assert_eq!(outs.len() as u64, dev.telegrams());
    assert!(
        outs.iter()
            .all(|t| (2..=PACKET_LEN).contains(&t.data.len()))
    );
    assert!(
        outs.iter()
            .all(|t| matches!(t.data[0], 0x00 | 0x80 | 0x01 | 0x81))
    );
    assert!(
        log.iter()
            .filter(|t| t.is_in())
            .all(|t| t.requested == PACKET_LEN)
    );

    // The engine stopped the motors.
    drop(nxt);
    let st = dev.with_brick(|b| b.sim_mut().read_port(Port::A).unwrap());
    assert_eq!(st.command.power_pct, 0);
    assert_eq!(st.command.run_state, RunState::Idle);
}

#[test]
fn a_telegram_is_one_bulk_transfer_without_a_length_prefix() {
    let dev = fake(FakeFaults::default());
    let mut client = NxtClient::new(Box::new(transport(&dev)));
    match client.call(&Command::GetBatteryLevel).unwrap() {
        Reply::Battery { millivolts } => assert_eq!(millivolts, 8280),
        other => panic!("{other:?}"),
    }
    let coast = Command::SetOutputState {
        port: 0,
        power: 0,
        mode: 0,
        regulation: 0,
        turn_ratio: 0,
        run_state: 0,
        tacho_limit: 0,
    };
    client.send(&coast).unwrap();
    let log = dev.transfers();
    assert_eq!(log.len(), 3, "{log:?}");
    // GETBATTERYLEVEL: the two bytes of the telegram as they are (over Bluetooth they would
    // follow the length 02 00), then its reply read into a 64-byte buffer.
    assert_eq!(log[0].endpoint, ENDPOINT_OUT);
    assert_eq!(log[0].data, vec![0x00, 0x0B]);
    assert_eq!(log[0].outcome, Ok(2));
    assert_eq!(log[1].endpoint, ENDPOINT_IN);
    assert_eq!(log[1].requested, 64);
    assert_eq!(log[1].data, vec![0x02, 0x0B, 0x00, 0x58, 0x20]);
    // The no-reply SETOUTPUTSTATE: one transfer of its 12 bytes, and no read.
    assert_eq!(log[2].endpoint, ENDPOINT_OUT);
    assert_eq!(log[2].data, coast.encode(false).unwrap());
    assert_eq!(log[2].data.len(), 12);
    assert_eq!(log[2].data[..2], [0x80, 0x04]);
}

#[test]
fn a_reply_is_read_as_at_most_one_64_byte_packet() {
    let dev = fake(FakeFaults::default());
    let mut t = transport(&dev);
    // A full packet is a reply.
    let full: Vec<u8> = (0..64).collect();
    dev.push_reply(full.clone());
    assert_eq!(t.recv(TIMEOUT).unwrap(), full);
    // One byte more overflows the 64-byte buffer, as libusb reports it: a read error.
    dev.push_reply(vec![0x02; 65]);
    let e = t.recv(TIMEOUT).unwrap_err();
    assert_eq!(fault(&e), Some(TransferFault::Overflow), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("usb fake NXT") && msg.contains("64 bytes"),
        "{msg}"
    );
    // A telegram longer than a packet never reaches USB.
    let before = dev.transfers().len();
    let e = t.send(&[0x80; 65]).unwrap_err();
    assert!(matches!(e, LinkError::Write { .. }), "{e:?}");
    assert!(e.to_string().contains("64-byte USB packet"), "{e}");
    assert_eq!(dev.transfers().len(), before);
}

#[test]
fn a_short_write_is_an_error() {
    let dev = fake(FakeFaults {
        short_write_at: Some(1),
        ..FakeFaults::default()
    });
    let mut t = transport(&dev);
    let e = t.send(&[0x00, 0x0B]).unwrap_err();
    match &e {
        LinkError::Write { source, .. } => {
            assert_eq!(source.kind(), std::io::ErrorKind::WriteZero)
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("short write: 1 of 2 bytes"), "{e}");
}

#[test]
fn a_brick_that_stops_answering_times_out_after_1000_ms() {
    // The first telegram (the connect's KEEPALIVE) is answered, none after it.
    let dev = fake(FakeFaults {
        timeout_after: Some(1),
        ..FakeFaults::default()
    });
    let mut nxt = connect(&dev);
    let start = Instant::now();
    let e = nxt.read_port(Port::A).unwrap_err().to_string();
    let waited = start.elapsed();
    assert!(
        e.contains("READ IO MAP") && e.contains("usb fake NXT: no reply within 1000 ms"),
        "{e}"
    );
    assert!(
        waited >= Duration::from_millis(900) && waited < Duration::from_millis(2000),
        "{waited:?}"
    );
    // The bare transport names the time-out it was given.
    let mut t = transport(&dev);
    t.send(&[0x00, 0x0B]).unwrap();
    match t.recv(Duration::from_millis(150)).unwrap_err() {
        LinkError::Timeout { timeout_ms, .. } => assert_eq!(timeout_ms, 150),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_stall_is_a_named_error() {
    // Transfer 2 is the read of GETBATTERYLEVEL's reply; transfer 3 the next write.
    let dev = fake(FakeFaults {
        stall_at: Some(2),
        ..FakeFaults::default()
    });
    let mut client = NxtClient::new(Box::new(transport(&dev)));
    let e = link(client.call(&Command::GetBatteryLevel).unwrap_err());
    assert!(matches!(e, LinkError::Read { .. }), "{e:?}");
    assert_eq!(fault(&e), Some(TransferFault::Stalled { endpoint: 0x82 }));
    let msg = e.to_string();
    assert!(
        msg.contains("usb fake NXT") && msg.contains("endpoint 0x82 stalled"),
        "{msg}"
    );
    dev.set_faults(FakeFaults {
        stall_at: Some(3),
        ..FakeFaults::default()
    });
    let e = link(client.call(&Command::GetBatteryLevel).unwrap_err());
    assert!(matches!(e, LinkError::Write { .. }), "{e:?}");
    assert_eq!(fault(&e), Some(TransferFault::Stalled { endpoint: 0x01 }));
    assert!(e.to_string().contains("endpoint 0x01 stalled"), "{e}");
}

#[test]
fn an_unplugged_brick_is_a_named_error() {
    let dev = fake(FakeFaults::default());
    let mut t = transport(&dev);
    dev.unplug();
    let e = t.send(&[0x00, 0x0B]).unwrap_err();
    assert!(matches!(e, LinkError::Write { .. }), "{e:?}");
    assert_eq!(fault(&e), Some(TransferFault::Unplugged));
    assert!(e.to_string().contains("the brick was unplugged"), "{e}");
    let e = t.recv(TIMEOUT).unwrap_err();
    assert!(matches!(e, LinkError::Read { .. }), "{e:?}");
    assert_eq!(fault(&e), Some(TransferFault::Unplugged));
    // Nothing answers an unplugged brick: connecting fails with the reason.
    let e = NxtBackend::connect(Box::new(transport(&dev)))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("KEEPALIVE") && e.contains("unplugged"), "{e}");
}

#[test]
fn a_brick_unplugged_mid_run_fails_the_run_and_says_the_motors_may_still_run() {
    // Transfer 60: well into the run (connecting and readying the run take 8 transfers,
    // then a tick about 3: the read's two and the output's one).
    let dev = fake(FakeFaults {
        unplug_at: Some(60),
        ..FakeFaults::default()
    });
    let mut nxt = connect(&dev);
    let gains = PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.0,
    };
    let mut exp = PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).unwrap();
    let config = EngineConfig::new(0.02, 5.0, Clock::Real);
    let mut mem = MemorySink::default();
    let start = Instant::now();
    let err = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut nxt, &mut exp, &config, &mut sinks).unwrap_err()
    };
    // An unplug is no time-out: the run ends at once, not after 1 s per command.
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "{:?}",
        start.elapsed()
    );
    // The stop cannot reach the brick either: the error says both, and what to expect.
    assert!(matches!(err, EngineError::StopFailed { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("the brick was unplugged") && msg.contains("may still run"),
        "{msg}"
    );
    if let EngineError::StopFailed { stop, .. } = &err {
        let stop = stop.to_string();
        assert!(
            stop.contains("SETOUTPUTSTATE") && stop.contains("unplugged"),
            "{stop}"
        );
    }
    assert!(dev.is_unplugged());
    assert!(mem.0.len() >= 10, "{} samples kept", mem.0.len());
}

#[test]
fn wrong_endpoints_are_invalid() {
    use nxtscope::backend::nxt::usb::BulkEndpoints;
    let mut dev = fake(FakeFaults::default());
    let t = Duration::from_millis(50);
    let mut buf = [0u8; 64];
    assert_eq!(
        dev.write_bulk(ENDPOINT_IN, &[0x00, 0x0B], t),
        Err(rusb::Error::InvalidParam)
    );
    assert_eq!(
        dev.read_bulk(ENDPOINT_OUT, &mut buf, t),
        Err(rusb::Error::InvalidParam)
    );
    assert_eq!(dev.telegrams(), 0);
    // The right ones work, and speed regulation (READ IO MAP) goes through too.
    let mut nxt = connect(&dev);
    let st = common::regulate_b(&mut nxt, 15);
    assert!(st.actual_pwm_pct > 30, "{st:?}");
    nxt.stop_all().unwrap();
}

#[test]
fn a_brick_that_does_not_say_its_firmware_still_connects_and_says_unknown() {
    // Connecting: KEEPALIVE (transfers 1 and 2), then GETFIRMWAREVERSION, whose write
    // (transfer 3) stalls.
    let dev = fake(FakeFaults {
        stall_at: Some(3),
        ..FakeFaults::default()
    });
    let mut nxt = connect(&dev);
    assert_eq!(nxt.info().firmware, None);
    // The link goes on: the next command is answered.
    let s = nxt.read_port(Port::A).unwrap();
    assert_eq!(s.tacho_deg, 0);
    // A brick that answers says its versions.
    let nxt = connect(&fake(FakeFaults::default()));
    let v = nxt.info().firmware.expect("the versions");
    assert_eq!(
        (v.firmware.as_str(), v.protocol.as_str()),
        ("1.29", "1.124")
    );
}
