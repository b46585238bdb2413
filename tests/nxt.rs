//! The serial backend end to end against the virtual brick over a real pseudo-terminal:
//! lab 2 on the brick gives the same step as on the in-process simulator, the motors end
//! stopped, the brick stays up for a second client, and link faults are named errors
//! that keep the datalog.

mod common;

use std::time::Duration;

use common::Brick;

use nxtscope::backend::nxt::codec::{Command, Reply};
use nxtscope::backend::nxt::emulate::EmulatorConfig;
use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::backend::{Backend, Port, RunState};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::engine::{self, Clock, EngineConfig, EngineError, MemorySink, SampleSink};
use nxtscope::experiment::PositionExperiment;

#[test]
fn lab_2_on_the_virtual_brick_matches_the_in_process_simulator() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let mut nxt = brick.connect();
    let on_brick = common::lab2_step(&common::lab2_run(&mut nxt, Clock::Real, 2.0));
    let mut sim = SimBrick::new(SimConfig::default()).unwrap();
    let in_process = common::lab2_step(&common::lab2_run(&mut sim, Clock::Virtual, 2.0));
    let close = |a: f64, b: f64| (a - b).abs() <= 0.10 * b.abs().max(0.05);
    let (rb, rs) = (
        on_brick.rise_time_s.unwrap(),
        in_process.rise_time_s.unwrap(),
    );
    assert!(close(rb, rs), "rise {rb} vs {rs}");
    let (sb, ss) = (
        on_brick.settling_time_s.unwrap(),
        in_process.settling_time_s.unwrap(),
    );
    assert!(close(sb, ss), "settling {sb} vs {ss}");
    assert!(on_brick.steady_state_error_deg.abs() <= 1.0);
    let rtt = nxt.rtt();
    assert!(rtt.count > 100 && rtt.rtt_ms_p50 < 20.0, "{rtt:?}");

    // The engine stopped the motors: a second client reads power 0, idle.
    drop(nxt);
    let mut second = brick.connect();
    let st = second.read_port(Port::A).unwrap();
    assert_eq!(st.command.power_pct, 0);
    assert_eq!(st.command.run_state, RunState::Idle);
}

#[test]
fn the_virtual_brick_answers_with_the_firmwares_status_codes() {
    let brick = Brick::start(EmulatorConfig::default());
    let mut nxt = brick.connect();
    let c = nxt.client_mut();
    // Port 5 does not exist: status 0xC0, named.
    let e = c.call(&Command::GetOutputState { port: 5 }).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    // No program runs: STOPPROGRAM answers 0xEC.
    let e = c.call(&Command::StopProgram).unwrap_err();
    assert!(e.to_string().contains("0xEC"), "{e}");
    match c.call(&Command::GetBatteryLevel).unwrap() {
        Reply::Battery { millivolts } => assert_eq!(millivolts, 8280),
        other => panic!("{other:?}"),
    }
    match c.call(&Command::GetFirmwareVersion).unwrap() {
        Reply::FirmwareVersion { firmware, .. } => assert_eq!(firmware, (1, 29)),
        other => panic!("{other:?}"),
    }
    // Speed regulation reads ActualSpeed through the IO map; each 20 ms "tick" ends
    // with the dead-man re-armed, as the engine's do.
    let st = common::regulate_b(&mut nxt, 20);
    assert!(st.actual_pwm_pct > 30, "{st:?}");
    assert_eq!(st.command.run_state, RunState::Running);
    // A host that stops re-arming it: the motor stops by itself, within its limit.
    // (Its limit at 50 % regulated is 193°: 0.39 s at 500 deg/s.)
    let at = st.tacho_deg;
    std::thread::sleep(Duration::from_millis(800));
    let st = nxt.read_port(Port::B).unwrap();
    assert_eq!(st.command.run_state, RunState::Idle, "{st:?}");
    assert!(st.tacho_deg - at < 260, "{} then {}", at, st.tacho_deg);
    nxt.stop_all().unwrap();
}

#[test]
fn a_link_that_drops_mid_run_is_a_named_error_and_the_log_keeps_every_sample() {
    let brick = Brick::start(EmulatorConfig {
        drop_after: Some(60),
        ..EmulatorConfig::default()
    });
    let mut nxt = brick.connect();
    nxt.client_mut().set_timeout(Duration::from_millis(200));
    let gains = PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.0,
    };
    let mut exp = PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).unwrap();
    let config = EngineConfig::new(0.02, 5.0, Clock::Real);
    let mut mem = MemorySink::default();
    let err = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut nxt, &mut exp, &config, &mut sinks).unwrap_err()
    };
    // The link is gone, so the stop cannot reach the brick either: the error says both.
    assert!(matches!(err, EngineError::StopFailed { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("no reply within 200 ms") && msg.contains("may still run"),
        "{msg}"
    );
    // 60 telegrams: keep-alive, reset, battery, then a read and a write a tick.
    assert!(mem.0.len() >= 20, "{} samples kept", mem.0.len());
}

#[test]
fn garbage_on_the_line_is_a_named_error() {
    let brick = Brick::start(EmulatorConfig {
        garbage_after: Some(1),
        ..EmulatorConfig::default()
    });
    let mut nxt = brick.connect();
    let e = nxt.read_port(Port::A).unwrap_err();
    assert!(e.to_string().contains("READ IO MAP"), "{e}");
}

#[test]
fn a_truncated_reply_is_a_named_error() {
    let brick = Brick::start(EmulatorConfig {
        truncate_after: Some(1),
        ..EmulatorConfig::default()
    });
    let mut nxt = brick.connect();
    let e = nxt.read_port(Port::A).unwrap_err().to_string();
    // READ IO MAP's reply of a 32-byte block is 41 bytes; the link delivered 21.
    assert!(
        e.contains("READ IO MAP") && e.contains("41") && e.contains("21"),
        "{e}"
    );
}

#[test]
fn a_reply_later_than_the_time_out_is_a_named_error() {
    let brick = Brick::start(EmulatorConfig {
        latency: Duration::from_millis(300),
        ..EmulatorConfig::default()
    });
    let t = nxtscope::backend::nxt::serial::SerialTransport::open(&brick.path).unwrap();
    let mut client = nxtscope::backend::nxt::brick::NxtClient::new(Box::new(t));
    client.set_timeout(Duration::from_millis(100));
    let e = client
        .call(&Command::GetBatteryLevel)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("GETBATTERYLEVEL") && e.contains("no reply within 100 ms"),
        "{e}"
    );
}

#[test]
fn the_firmware_regulator_gains_change_through_the_io_map() {
    let brick = Brick::start(EmulatorConfig::default());
    let mut nxt = brick.connect();
    nxt.set_regulator_pid(Port::B, [64, 16, 0]).unwrap();
    let reply = nxt
        .client_mut()
        .call(&Command::ReadIoMap {
            module: nxtscope::backend::nxt::codec::OUTPUT_MODULE_ID,
            offset: 32,
            count: 32,
        })
        .unwrap();
    let Reply::IoMapRead { data, .. } = reply else {
        panic!("{reply:?}")
    };
    let b = nxtscope::backend::nxt::codec::MotorBlock::decode(&data).unwrap();
    assert_eq!((b.reg_p, b.reg_i, b.reg_d), (64, 16, 0));
    let mut emu = brick.finish();
    let r = *emu.sim_mut().regulator_mut(Port::B);
    assert_eq!((r.reg_p, r.reg_i, r.reg_d), (64, 16, 0));
}

#[test]
fn probe_lists_the_virtual_brick_and_explains_usb() {
    let brick = Brick::start(EmulatorConfig::default());
    let report = nxtscope::backend::nxt::probe::probe(std::slice::from_ref(&brick.path));
    assert_eq!(report.bricks.len(), 1, "{report:?}");
    let b = &report.bricks[0];
    assert_eq!(b.name, "nxtscope-sim");
    assert_eq!(b.firmware, "1.29");
    assert!((b.battery_v - 8.28).abs() < 1e-9);
    // Without bricks on USB the report says why, never a bare error.
    if !report.problems.is_empty() {
        let p = report.problems.join("\n");
        assert!(
            p.contains("libusb unavailable") || p.contains("no NXT brick on USB"),
            "{p}"
        );
    }
}

#[test]
fn an_unknown_opcode_gets_the_firmwares_status_0xbe() {
    use nxtscope::backend::nxt::serial::Transport;
    let brick = Brick::start(EmulatorConfig::default());
    let mut t = nxtscope::backend::nxt::serial::SerialTransport::open(&brick.path).unwrap();
    // Direct command, reply wanted, opcode 0x77 (none such).
    t.send(&[0x00, 0x77]).unwrap();
    let reply = t.recv(Duration::from_secs(1)).unwrap();
    assert_eq!(reply, vec![0x02, 0x77, 0xBE]);
    // An insane packet (SETOUTPUTSTATE cut short) gets 0xBF.
    t.send(&[0x00, 0x04, 0x00]).unwrap();
    let reply = t.recv(Duration::from_secs(1)).unwrap();
    assert_eq!(reply, vec![0x02, 0x04, 0xBF]);
}

#[test]
fn a_second_client_on_a_busy_link_is_told_so() {
    use nxtscope::backend::nxt::serial::{LinkError, SerialTransport};
    let brick = Brick::start(EmulatorConfig::default());
    let first = brick.connect();
    let start = std::time::Instant::now();
    let Err(e) = SerialTransport::open(&brick.path) else {
        panic!("two clients on one link");
    };
    assert!(matches!(e, LinkError::Busy { .. }), "{e}");
    assert!(
        e.to_string()
            .ends_with("in use by another program (another nxtscope?) for 3 s: one client at a time on a brick's link"),
        "{e}"
    );
    // It waited for the first client to leave, in case it was on its way out.
    assert!(start.elapsed() >= Duration::from_secs(3));
    // Once the first has gone, the link is free at once.
    drop(first);
    let mut second = brick.connect();
    assert!(second.battery_v().unwrap() > 8.0);
}
