//! The engine's ways out: a brick that fails mid-run and a stop request both leave the
//! motors stopped and the datalog with every sample up to the end.

use std::sync::atomic::Ordering;

use nxtscope::backend::sim::{SimBrick, SimConfig};
use nxtscope::backend::{
    Backend, BackendError, BackendInfo, OutputCommand, Port, PortState, RunState,
};
use nxtscope::control::pid::{PidConfig, PidGains};
use nxtscope::datalog::{self, DatalogWriter};
use nxtscope::engine::{self, Clock, EngineConfig, EngineError, MemorySink, SampleSink};
use nxtscope::experiment::{PositionExperiment, StepExperiment};

/// A simulated brick whose link fails from `fail_at_s` on, and that remembers the last
/// command of each port even after the failure (as a real brick's outputs would be).
struct FlakyBrick {
    sim: SimBrick,
    fail_at_s: f64,
    now_s: f64,
    stop_calls: u32,
    /// The link dies just when the motors are to be stopped.
    stop_fails: bool,
}

impl Backend for FlakyBrick {
    fn info(&self) -> BackendInfo {
        self.sim.info()
    }
    fn advance_to(&mut self, t_s: f64) -> Result<(), BackendError> {
        self.now_s = t_s;
        self.sim.advance_to(t_s)
    }
    fn read_port(&mut self, port: Port) -> Result<PortState, BackendError> {
        if self.now_s >= self.fail_at_s {
            return Err(BackendError::Link(
                "reply timed out after 1000 ms".to_string(),
            ));
        }
        self.sim.read_port(port)
    }
    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        self.sim.set_output(port, command)
    }
    fn reset_tacho(&mut self, port: Port) -> Result<(), BackendError> {
        self.sim.reset_tacho(port)
    }
    fn battery_v(&mut self) -> Result<f64, BackendError> {
        self.sim.battery_v()
    }
    fn stop_all(&mut self) -> Result<(), BackendError> {
        self.stop_calls += 1;
        if self.stop_fails {
            return Err(BackendError::Link(
                "SETOUTPUTSTATE: no reply within 1000 ms".to_string(),
            ));
        }
        self.sim.stop_all()
    }
}

fn position() -> PositionExperiment {
    let gains = PidGains {
        kp: 1.0,
        ki: 0.0,
        kd: 0.0,
    };
    PositionExperiment::new(Port::A, 500.0, PidConfig::new(gains)).unwrap()
}

#[test]
fn a_brick_error_mid_run_stops_the_motors_and_keeps_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fault.csv");
    let mut brick = FlakyBrick {
        sim: SimBrick::new(SimConfig::default()).unwrap(),
        fail_at_s: 1.0,
        now_s: 0.0,
        stop_calls: 0,
        stop_fails: false,
    };
    let mut writer = DatalogWriter::create(&path).unwrap();
    let mut exp = position();
    let config = EngineConfig::new(0.02, 10.0, Clock::Virtual);
    let err = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut writer];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap_err()
    };
    assert!(matches!(err, EngineError::Backend { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("t = 1.000 s") && msg.contains("timed out"),
        "{msg}"
    );
    assert_eq!(brick.stop_calls, 1);
    let st = brick.sim.read_port(Port::A).unwrap();
    assert_eq!(st.command, OutputCommand::COAST);
    assert_eq!(st.command.run_state, RunState::Idle);
    drop(writer);
    // Ticks 0.00 .. 0.98 s were recorded: 50 rows, none lost.
    let rows = datalog::read_log(&path).unwrap();
    assert_eq!(rows.len(), 50);
    assert!((rows[49].t_s - 0.98).abs() < 1e-9);
    // The run had driven the motor up to the fault (Kp 1 on a 500° step: 100 %), so the
    // COAST above is the stop's doing, not the fresh simulator's.
    assert_eq!(rows[0].pwm_pct, 100.0);
    assert!(rows[49].angle_deg > 100.0, "{:?}", rows[49]);
}

/// A sink that raises the run's stop flag once it has seen a sample at `at_s` or later
/// (what a signal handler does in the middle of a run), keeping every sample.
struct StopAt {
    at_s: f64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    seen: Vec<nxtscope::datalog::Sample>,
}

impl SampleSink for StopAt {
    fn push(&mut self, s: &nxtscope::datalog::Sample) -> Result<(), datalog::DatalogError> {
        if s.t_s >= self.at_s {
            self.stop.store(true, Ordering::Relaxed);
        }
        self.seen.push(s.clone());
        Ok(())
    }
}

/// The motor is driven: a PWM command in force and the wheel turning (a fresh simulator
/// coasts at rest, so a COAST check after a run means nothing without this first).
fn assert_driven(brick: &mut SimBrick, what: &str) {
    let st = brick.read_port(Port::A).unwrap();
    assert_ne!(st.command, OutputCommand::COAST, "{what}: not driven");
    assert_ne!(st.command.power_pct, 0, "{what}: {:?}", st.command);
    let v = brick.true_speed_dps(Port::A);
    assert!(v.abs() > 100.0, "{what}: the wheel turns at only {v} deg/s");
}

#[test]
fn a_stop_request_ends_the_run_with_the_motors_stopped() {
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    // Driven before the run (a previous command still in force): a stop raised before
    // the first tick must still stop it.
    brick.set_output(Port::A, &OutputCommand::pwm(80)).unwrap();
    brick.advance_to(0.5).unwrap();
    assert_driven(&mut brick, "before the run");
    let mut exp = StepExperiment::new(Port::A, 100).unwrap();
    let config = EngineConfig::new(0.02, 10.0, Clock::Virtual);
    config.stop.store(true, Ordering::Relaxed);
    let mut mem = MemorySink::default();
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap()
    };
    assert!(report.stopped);
    assert_eq!(report.samples, 0);
    assert_eq!(
        brick.read_port(Port::A).unwrap().command,
        OutputCommand::COAST
    );
}

#[test]
fn a_stop_request_mid_run_stops_the_motor_the_run_was_driving() {
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    let mut exp = StepExperiment::new(Port::A, 100).unwrap();
    let config = EngineConfig::new(0.02, 10.0, Clock::Virtual);
    let mut sink = StopAt {
        at_s: 0.5,
        stop: std::sync::Arc::clone(&config.stop),
        seen: Vec::new(),
    };
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut sink];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap()
    };
    assert!(report.stopped);
    // Ticks 0.00 .. 0.50 s ran (26), each at 100 %, and the wheel was turning fast at
    // the last one: the run drove the motor until the stop.
    assert_eq!(sink.seen.len(), 26);
    assert!(sink.seen.iter().all(|s| s.pwm_pct == 100.0));
    let last = sink.seen.last().unwrap();
    assert!(last.speed_dps > 500.0, "{last:?}");
    // Then: coasting, and the wheel comes to rest within half a second.
    assert_eq!(
        brick.read_port(Port::A).unwrap().command,
        OutputCommand::COAST
    );
    brick.advance_to(1.1).unwrap();
    assert!(brick.true_speed_dps(Port::A).abs() < 1.0);
}

#[test]
fn after_a_normal_end_the_motor_coasts_to_a_stop() {
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    let mut exp = StepExperiment::new(Port::A, 100).unwrap();
    let config = EngineConfig::new(0.02, 1.0, Clock::Virtual);
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap();
    }
    assert_eq!(mem.0.len(), 51);
    let st = brick.read_port(Port::A).unwrap();
    assert_eq!(st.command, OutputCommand::COAST);
    // With 0 V the motor decelerates; half a second later it is at rest.
    brick.advance_to(1.5).unwrap();
    assert!(brick.true_speed_dps(Port::A).abs() < 1.0);
    // ActualSpeed steps toward 0 by 1 per ms when idle: from 100 to 0 within 100 ms.
    assert_eq!(brick.read_port(Port::A).unwrap().actual_pwm_pct, 0);
}

#[test]
fn real_clock_holds_the_period_on_average() {
    // Not a timing assertion on a shared machine: the run's own clock must tick 26 times
    // over 0.5 s and report a median period near 20 ms.
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    let mut exp = position();
    let config = EngineConfig::new(0.02, 0.5, Clock::Real);
    let mut mem = MemorySink::default();
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap()
    };
    assert_eq!(report.ticks, 26);
    assert!(report.end_s >= 0.5);
    assert!(
        (report.loop_stats.period_ms_p50 - 20.0).abs() < 5.0,
        "{:?}",
        report.loop_stats
    );
}

#[test]
fn gains_set_point_and_a_queued_hold_are_in_force_at_the_first_tick() {
    use nxtscope::engine::{Control, run_controlled};
    use nxtscope::experiment::{Experiment, ExperimentControl};
    let (tx, rx) = std::sync::mpsc::channel();
    let mut brick = SimBrick::new(SimConfig::default()).unwrap();
    let mut exp = position();
    let config = EngineConfig::new(0.02, 0.1, Clock::Virtual);
    let g = PidGains {
        kp: 2.0,
        ki: 0.5,
        kd: 0.01,
    };
    // The experiment's own controls, before the run; the engine's hold, queued before
    // the run: both in force at the first tick.
    exp.control(&ExperimentControl::Gains(g)).unwrap();
    exp.control(&ExperimentControl::Setpoint(-90.0)).unwrap();
    tx.send(Control::Hold {
        port: Port::A,
        held: true,
    })
    .unwrap();
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        run_controlled(&mut brick, &mut exp, &config, &mut sinks, &rx).unwrap();
    }
    let first = &mem.0[0];
    assert_eq!(
        (first.kp, first.ki, first.kd),
        (Some(2.0), Some(0.5), Some(0.01))
    );
    assert_eq!(first.setpoint_deg, Some(-90.0));
    assert!(first.hold);
    // −90° error at Kp 2 asks for −180 %: clipped to −100.
    assert_eq!(first.pwm_pct, -100.0);
    assert!(mem.0.iter().all(|s| s.hold));

    // A stop control ends the run with the motors stopped. The first run ended with a
    // coast, so drive the motor first, or COAST afterwards would prove nothing.
    brick.set_hold(Port::A, false).unwrap();
    brick.set_output(Port::A, &OutputCommand::pwm(-70)).unwrap();
    let t = brick.now_s();
    brick.advance_to(t + 0.5).unwrap();
    assert_driven(&mut brick, "before the stop control");
    let (tx, rx) = std::sync::mpsc::channel();
    tx.send(Control::Stop).unwrap();
    let mut mem = MemorySink::default();
    let report = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        run_controlled(&mut brick, &mut exp, &config, &mut sinks, &rx).unwrap()
    };
    assert!(report.stopped);
    assert_eq!(
        brick.read_port(Port::A).unwrap().command,
        OutputCommand::COAST
    );
}

#[test]
fn spawned_engine_runs_on_its_own_thread_and_gives_everything_back() {
    use nxtscope::engine::{ChannelSink, spawn};
    let (tx, rx) = std::sync::mpsc::sync_channel(1024);
    let handle = spawn(
        Box::new(SimBrick::new(SimConfig::default()).unwrap()),
        Box::new(position()),
        EngineConfig::new(0.02, 0.2, Clock::Real),
        vec![Box::new(ChannelSink::new(tx))],
    )
    .unwrap();
    let run = handle.join().expect("the engine thread did not panic");
    let report = run.result.unwrap();
    assert_eq!(report.ticks, 11);
    let got: Vec<f64> = rx.try_iter().map(|s| s.t_s).collect();
    assert_eq!(got.len(), 11);
    assert!(got.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(run.experiment.name(), "position");
}

/// Records every output it is given, in front of a simulated brick.
struct Recording {
    sim: SimBrick,
    outputs: Vec<(Port, OutputCommand)>,
}

impl Backend for Recording {
    fn info(&self) -> BackendInfo {
        self.sim.info()
    }
    fn advance_to(&mut self, t_s: f64) -> Result<(), BackendError> {
        self.sim.advance_to(t_s)
    }
    fn read_port(&mut self, port: Port) -> Result<PortState, BackendError> {
        self.sim.read_port(port)
    }
    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        self.outputs.push((port, *command));
        self.sim.set_output(port, command)
    }
    fn reset_tacho(&mut self, port: Port) -> Result<(), BackendError> {
        self.sim.reset_tacho(port)
    }
    fn battery_v(&mut self) -> Result<f64, BackendError> {
        self.sim.battery_v()
    }
}

/// Drives B and C for five ticks, then only B.
struct TwoThenOne {
    ticks: u32,
}

impl nxtscope::experiment::Experiment for TwoThenOne {
    fn name(&self) -> nxtscope::experiment::ExperimentKind {
        // Two motors, as the cross-coupled comparison drives them.
        nxtscope::experiment::ExperimentKind::CrossCoupled
    }
    fn ports(&self) -> &[Port] {
        if self.ticks < 5 {
            &[Port::B, Port::C]
        } else {
            &[Port::B]
        }
    }
    fn tick(
        &mut self,
        tick: &nxtscope::experiment::Tick<'_>,
        out: &mut Vec<nxtscope::experiment::Actuation>,
    ) -> Result<nxtscope::experiment::Flow, nxtscope::experiment::ExperimentError> {
        self.ticks += 1;
        for r in tick.readings {
            out.push(nxtscope::experiment::Actuation::new(
                r.port,
                OutputCommand::pwm(50),
            ));
        }
        Ok(nxtscope::experiment::Flow::Continue)
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({})
    }
    fn results(&self) -> nxtscope::experiment::ExperimentResults {
        nxtscope::experiment::ExperimentResults::None
    }
}

#[test]
fn a_port_the_experiment_stops_driving_is_left_stopped_at_once() {
    let mut brick = Recording {
        sim: SimBrick::new(SimConfig::default()).unwrap(),
        outputs: Vec::new(),
    };
    let mut exp = TwoThenOne { ticks: 0 };
    let config = EngineConfig::new(0.02, 0.4, Clock::Virtual);
    let mut mem = MemorySink::default();
    {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap();
    }
    // C got 50 %, then COAST when the experiment dropped it, long before the final stop.
    let c: Vec<&OutputCommand> = brick
        .outputs
        .iter()
        .filter(|(p, _)| *p == Port::C)
        .map(|(_, c)| c)
        .collect();
    assert_eq!(c[0].power_pct, 50);
    assert_eq!(*c[1], OutputCommand::COAST);
    let first_coast = brick
        .outputs
        .iter()
        .position(|(p, c)| *p == Port::C && *c == OutputCommand::COAST)
        .unwrap();
    assert!(
        first_coast < brick.outputs.len() - 3,
        "coasted at the switch, not at the end"
    );
}

#[test]
fn a_run_whose_final_stop_fails_says_the_motors_may_still_run() {
    let mut brick = FlakyBrick {
        sim: SimBrick::new(SimConfig::default()).unwrap(),
        fail_at_s: f64::INFINITY,
        now_s: 0.0,
        stop_calls: 0,
        stop_fails: true,
    };
    let mut exp = StepExperiment::new(Port::A, 100).unwrap();
    let config = EngineConfig::new(0.02, 1.0, Clock::Virtual);
    let mut mem = MemorySink::default();
    let err = {
        let mut sinks: [&mut dyn SampleSink; 1] = [&mut mem];
        engine::run(&mut brick, &mut exp, &config, &mut sinks).unwrap_err()
    };
    assert!(matches!(err, EngineError::StopUnconfirmed { .. }), "{err}");
    assert_eq!(
        err.to_string(),
        "the run ended at t = 1.000 s, but stopping the motors failed (link to the brick \
         failed: SETOUTPUTSTATE: no reply within 1000 ms): they may still run"
    );
    // The whole run was recorded before the stop.
    assert_eq!(mem.0.len(), 51);
}
