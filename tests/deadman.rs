//! The dead-man stop, end to end: the nxtscope binary drives a motor on the virtual brick
//! (which runs the stock firmware's output module), is SIGKILLed mid-motion — no signal
//! handler, no destructor, no last telegram — and a second client then reads the motor:
//! it has stopped moving within 1 s, on its own, by the tacho limit nxtscope re-arms with
//! every command (`backend::nxt::deadman`).

mod common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::Brick;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use nxtscope::backend::nxt::brick::NxtBackend;
use nxtscope::backend::nxt::emulate::EmulatorConfig;
use nxtscope::backend::{Backend, BackendError, OutputCommand, Port, RunState};

const EXE: &str = env!("CARGO_BIN_EXE_nxtscope");

/// A second client on the brick's link. The killed one may have left half a telegram on
/// the line, which the brick drops after a second of silence: try again until then.
fn second_client(brick: &Brick) -> NxtBackend {
    let t0 = Instant::now();
    loop {
        let t = nxtscope::backend::nxt::serial::SerialTransport::open(&brick.path).unwrap();
        match NxtBackend::connect(Box::new(t)) {
            Ok(b) => return b,
            Err(e) if t0.elapsed() < Duration::from_secs(4) => {
                eprintln!("second client: {e}; again");
            }
            Err(e) => panic!("no second client: {e}"),
        }
    }
}

/// What the second client sees after the kill: the angle right after it, 1 s after it
/// and 0.2 s later, and the run state then.
fn watch_after_kill(brick: &Brick, port: Port, killed: Instant) -> (i32, i32, i32, RunState) {
    let mut b = second_client(brick);
    let at_kill = b.read_port(port).unwrap().tacho_deg;
    let since = killed.elapsed();
    assert!(
        since < Duration::from_millis(900),
        "the first read came {since:?} after the kill"
    );
    std::thread::sleep(Duration::from_secs(1).saturating_sub(killed.elapsed()));
    let at_1s = b.read_port(port).unwrap().tacho_deg;
    std::thread::sleep(Duration::from_millis(200));
    let st = b.read_port(port).unwrap();
    eprintln!(
        "after the kill: {at_kill}° at once, {at_1s}° 1 s on, {}° 0.2 s later, {:?}",
        st.tacho_deg, st.command.run_state
    );
    (at_kill, at_1s, st.tacho_deg, st.command.run_state)
}

fn sigkill(child: &mut Child) -> Instant {
    kill(Pid::from_raw(child.id() as i32), Signal::SIGKILL).unwrap();
    let t = Instant::now();
    let _ = child.wait();
    t
}

#[test]
fn a_killed_headless_lab_1_run_leaves_a_motor_that_stops_by_itself() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("speed.csv");
    let mut child = Command::new(EXE)
        .args(["run", "speed-reg", "--speed", "50", "--duration", "60"])
        .arg("--backend")
        .arg(format!("serial:{}", brick.path.display()))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Let the firmware's regulation bring the motor up to speed (500 deg/s).
    std::thread::sleep(Duration::from_millis(1800));
    let killed = sigkill(&mut child);
    let (at_kill, at_1s, later, state) = watch_after_kill(&brick, Port::A, killed);
    // Still moving when killed (500 deg/s would be 500° in that second)…
    assert!(at_kill > 300, "the motor had turned {at_kill}° at the kill");
    // …then it coasts to a stop within its dead-man travel: 193° at 500 deg/s, plus the
    // coast (without the dead-man: 500° in that second, and on).
    let after = at_1s - at_kill;
    assert!(
        (1..=300).contains(&after),
        "it went on {after}° in the second after the kill"
    );
    assert!(
        (later - at_1s).abs() <= 1,
        "still moving 1 s after the kill: {at_1s}° then {later}°"
    );
    assert_eq!(state, RunState::Idle, "the firmware stopped it");
}

#[test]
fn a_killed_tui_mid_step_leaves_a_motor_that_stops_by_itself() {
    let _one_at_a_time = common::realtime_lock();
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let args = common::tui_args(&brick.path, dir.path());
    let mut tui = common::TuiInPty::start(&args, None);
    std::thread::sleep(Duration::from_millis(1500));
    // Lab 2's 500° step: at full power for its first few tenths of a second.
    tui.keys(b"s");
    std::thread::sleep(Duration::from_millis(150));
    let killed = sigkill(&mut tui.child);
    let (at_kill, at_1s, later, state) = watch_after_kill(&brick, Port::A, killed);
    // On its way to 500° when killed; without the dead-man it would run on at 100 %
    // for ever (hundreds of degrees a second).
    assert!(
        (20..450).contains(&at_kill),
        "{at_kill}° at the kill: not mid-step"
    );
    // The limit at full power is 350°, plus the coast (without the dead-man: 916° in
    // that second, and on).
    let after = at_1s - at_kill;
    assert!(
        after <= 450,
        "it went on {after}° in the second after the kill"
    );
    assert!(
        (later - at_1s).abs() <= 1,
        "still moving 1 s after the kill: {at_1s}° then {later}°"
    );
    assert_eq!(state, RunState::Idle, "the firmware stopped it");
    let (status, _) = tui.finish();
    assert!(!status.success(), "SIGKILL: {status}");
}

#[test]
fn a_run_frozen_past_its_dead_man_ends_with_the_reason_instead_of_driving_on() {
    let _one_at_a_time = common::realtime_lock();
    // A laptop lid closed for a second, or a Ctrl-Z: the process stops, the brick's
    // dead-man coasts the motor; when the process goes on, its run must not drive the
    // motor again as if nothing happened.
    let brick = Brick::start(EmulatorConfig::default());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frozen.csv");
    let mut child = Command::new(EXE)
        .args([
            "run",
            "position",
            "--setpoint",
            "100000",
            "--duration",
            "20",
        ])
        .arg("--backend")
        .arg(format!("serial:{}", brick.path.display()))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Freeze it once its loop has run for a second or so: the datalog's rows (written at
    // least once a second) say so, however slow the start on a busy machine. Stopped
    // before its first command, it would have no dead-man to run out, and would drive
    // on for its 20 s.
    let t0 = Instant::now();
    while std::fs::read(&out).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count()) < 60 {
        assert!(t0.elapsed() < Duration::from_secs(10), "no rows after 10 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let pid = Pid::from_raw(child.id() as i32);
    kill(pid, Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    kill(pid, Signal::SIGCONT).unwrap();
    let status = common::wait_exit(&mut child, Duration::from_secs(10));
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains("the brick's dead-man stopped motor A") && err.contains("the loop stalled"),
        "{err}"
    );
    assert!(err.contains("keep every sample up to the failure"), "{err}");
    // Whatever the run recorded before the freeze is kept, whole.
    let rows = nxtscope::datalog::read_log(&out).unwrap();
    assert!(rows.len() > 50, "{} rows", rows.len());
    let mut emu = brick.finish();
    common::assert_stopped(&mut emu, "after the freeze");
}

/// A healthy loop at full power on port A for 0.5 s: read, command, end of tick, 20 ms.
fn drive_full_power(b: &mut NxtBackend) {
    let mut states = Vec::new();
    for _ in 0..25 {
        b.read_ports(&[Port::A], &mut states).unwrap();
        b.set_output(Port::A, &OutputCommand::pwm(100)).unwrap();
        b.end_tick().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_stall_that_ends_between_a_ticks_read_and_its_command_is_caught_before_the_restart() {
    let _one_at_a_time = common::realtime_lock();
    // The process is stopped right after a tick's read, for 1 s: the motor runs its
    // limit (about 350° at full power, some 0.4 s) and the firmware idles it. The
    // command that comes first after the stall must not restart it, which it would do
    // (its run state is not IDLE), so that the next read found it running.
    let brick = Brick::start(EmulatorConfig::default());
    let mut b = brick.connect();
    b.set_command_period(0.02);
    drive_full_power(&mut b);
    let mut states = Vec::new();
    b.read_ports(&[Port::A], &mut states).unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let err = b.set_output(Port::A, &OutputCommand::pwm(100)).unwrap_err();
    assert!(
        matches!(err, BackendError::DeadMan { port: Port::A, .. }),
        "{err}"
    );
    let st = b.read_port(Port::A).unwrap();
    assert_eq!(st.command.run_state, RunState::Idle, "it was restarted");

    // A pause past half the window (0.15 s at 20 ms) that is shorter than the limit's
    // travel: the firmware still runs the motor, and the command goes on. (A coast
    // first: it takes the motor out of the dead-man's watch.)
    b.set_output(Port::A, &OutputCommand::COAST).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    drive_full_power(&mut b);
    std::thread::sleep(Duration::from_millis(200));
    b.set_output(Port::A, &OutputCommand::pwm(100)).unwrap();
    let st = b.read_port(Port::A).unwrap();
    assert_eq!(st.command.run_state, RunState::Running);
    // Stopped, and a round trip after it so that the brick has taken the stop before
    // it is shut down (a client's last telegram on `drop` may come after that).
    b.set_output(Port::A, &OutputCommand::COAST).unwrap();
    assert_eq!(
        b.read_port(Port::A).unwrap().command.run_state,
        RunState::Idle
    );
    drop(b);
    let mut emu = brick.finish();
    common::assert_stopped(&mut emu, "after the coast");
}
