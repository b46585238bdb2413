//! The virtual brick runs the stock NXT firmware 1.29's output module: each test checks a
//! rule of `c_output.c` / `d_output.c` / `c_cmd.c` (named in the test's comment) through
//! telegrams on a brick with a manual clock (no wall time, so nothing here is
//! timing-flaky), or on the firmware module directly; the last tests serve the brick on
//! its pseudo-terminal to check what happens in wall-clock time and the link's delays.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use nxtscope::backend::Port;
use nxtscope::backend::nxt::brick::NxtClient;
use nxtscope::backend::nxt::codec::{
    self, Command, MotorBlock, OUTPUT_MODULE_ID, OutputState, Reply, iomap,
};
use nxtscope::backend::nxt::emulate::{
    Emulator, EmulatorConfig, LinkProfile, UPDATE_RESET_COUNT_OPCODE, VirtualBrick,
};
use nxtscope::backend::nxt::firmware::{
    Drive, OutputModule, REGULATION_TIME, mode, regstate, run_state,
};
use nxtscope::backend::nxt::serial::SerialTransport;

const ON_BRAKE: u8 = mode::MOTORON | mode::BRAKE;
const ON_BRAKE_REG: u8 = mode::MOTORON | mode::BRAKE | mode::REGULATED;

fn brick() -> VirtualBrick {
    VirtualBrick::with_manual_clock(EmulatorConfig::default()).unwrap()
}

/// Send `cmd` asking for a reply; the decoded reply.
fn call(b: &mut VirtualBrick, cmd: &Command) -> Result<Reply, codec::CodecError> {
    let reply = b
        .handle(&cmd.encode(true).unwrap())
        .expect("a reply was asked for");
    codec::decode_reply(cmd, &reply)
}

/// Send `cmd` without asking for a reply.
fn tell(b: &mut VirtualBrick, cmd: &Command) {
    assert_eq!(b.handle(&cmd.encode(false).unwrap()), None);
}

fn set_out(port: u8, power: i8, mode: u8, reg: u8, state: u8, limit: u32) -> Command {
    Command::SetOutputState {
        port,
        power,
        mode,
        regulation: reg,
        turn_ratio: 0,
        run_state: state,
        tacho_limit: limit,
    }
}

/// GETOUTPUTSTATE of `port`.
fn state(b: &mut VirtualBrick, port: u8) -> OutputState {
    match call(b, &Command::GetOutputState { port }).unwrap() {
        Reply::OutputState(s) => s,
        other => panic!("{other:?}"),
    }
}

/// Motor `port`'s block through READ IO MAP.
fn read_block(b: &mut VirtualBrick, port: u8) -> MotorBlock {
    let cmd = Command::ReadIoMap {
        module: OUTPUT_MODULE_ID,
        offset: 32 * u16::from(port),
        count: 32,
    };
    match call(b, &cmd).unwrap() {
        Reply::IoMapRead { data, .. } => MotorBlock::decode(&data).unwrap(),
        other => panic!("{other:?}"),
    }
}

/// The dead-man the client sends each tick, without a reply: one WRITE IO MAP of the
/// block's bytes 12..27 (TachoLimit to RegMode, 15 bytes) with
/// `UPDATE_RESET_COUNT | UPDATE_MODE | UPDATE_SPEED | UPDATE_TACHO_LIMIT`: TachoCount to
/// 0 and a limit of `limit` counts from here.
fn dead_man(b: &mut VirtualBrick, port: u8, speed: i8, mode: u8, reg: u8, limit: u32) {
    let mut data = Vec::with_capacity(15);
    data.extend_from_slice(&limit.to_le_bytes()); // 12 TachoLimit
    data.extend_from_slice(&[0, 0]); // 16 MotorRPM
    data.push(
        iomap::UPDATE_RESET_COUNT
            | iomap::UPDATE_MODE
            | iomap::UPDATE_SPEED
            | iomap::UPDATE_TACHO_LIMIT,
    ); // 18 Flags
    data.push(mode); // 19 Mode
    data.push(speed as u8); // 20 Speed
    data.push(0); // 21 ActualSpeed (the firmware overwrites it)
    data.extend_from_slice(&[96, 32, 32]); // 22..24 RegP/I/D as they are
    data.push(run_state::RUNNING); // 25 RunState
    data.push(reg); // 26 RegMode
    assert_eq!(data.len(), 15);
    tell(
        b,
        &Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 32 * u16::from(port) + 12,
            data,
        },
    );
}

#[test]
fn each_reset_clears_its_own_counter_and_setoutputstate_none() {
    let mut b = brick();
    tell(&mut b, &set_out(0, 60, ON_BRAKE, 0, run_state::RUNNING, 0));
    b.advance_ms(500);
    let s = state(&mut b, 0);
    // Nothing reset yet: the three counters are the same count.
    assert!(s.tacho_count > 150, "{s:?}");
    assert_eq!(
        (s.block_tacho_count, s.rotation_count),
        (s.tacho_count, s.tacho_count)
    );

    // RESETMOTORPOSITION relative (c_cmd.c RC_RESET_POSITION: UPDATE_RESET_BLOCK_COUNT,
    // dOutputResetBlockTachoLimit): BlockTachoCount only. From then on all three add the
    // same counts (dOutputCtrl), so the differences are exactly the values at the reset.
    let before = state(&mut b, 0).tacho_count;
    tell(
        &mut b,
        &Command::ResetMotorPosition {
            port: 0,
            relative: true,
        },
    );
    b.advance_ms(300);
    let s = state(&mut b, 0);
    assert_eq!(s.tacho_count - s.block_tacho_count, before);
    assert_eq!(s.rotation_count, s.tacho_count);
    assert!(s.block_tacho_count > 100, "{s:?}");

    // RESETMOTORPOSITION absolute (UPDATE_RESET_ROTATION_COUNT,
    // dOutputResetRotationCaptureCount): RotationCount only.
    let r0 = state(&mut b, 0);
    tell(
        &mut b,
        &Command::ResetMotorPosition {
            port: 0,
            relative: false,
        },
    );
    b.advance_ms(300);
    let s = state(&mut b, 0);
    assert_eq!(s.tacho_count - s.rotation_count, r0.tacho_count);
    assert_eq!(s.tacho_count - s.block_tacho_count, before);

    // SETOUTPUTSTATE (RC_SET_OUT_STATE: UPDATE_MODE|SPEED|TACHO_LIMIT, no reset flag),
    // even with a new power, resets none.
    let s0 = state(&mut b, 0);
    tell(&mut b, &set_out(0, 90, ON_BRAKE, 0, run_state::RUNNING, 0));
    b.advance_ms(300);
    let s = state(&mut b, 0);
    assert!(s.tacho_count > s0.tacho_count + 200, "{s0:?} {s:?}");
    assert_eq!(
        s.tacho_count - s.rotation_count,
        s0.tacho_count - s0.rotation_count
    );
    assert_eq!(
        s.tacho_count - s.block_tacho_count,
        s0.tacho_count - s0.block_tacho_count
    );

    // UPDATE_RESET_COUNT through WRITE IO MAP (dOutputResetTachoLimit): TachoCount only.
    let s0 = state(&mut b, 0);
    tell(
        &mut b,
        &Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: iomap::FLAGS,
            data: vec![iomap::UPDATE_RESET_COUNT],
        },
    );
    b.advance_ms(300);
    let s = state(&mut b, 0);
    assert_eq!(s.rotation_count - s.tacho_count, s0.rotation_count);
    assert_eq!(s.block_tacho_count - s.tacho_count, s0.block_tacho_count);
    // The reply reads the IO map, and READ IO MAP reads the same fields.
    let blk = read_block(&mut b, 0);
    assert_eq!(
        (blk.tacho_count, blk.block_tacho_count, blk.rotation_count),
        (s.tacho_count, s.block_tacho_count, s.rotation_count)
    );
}

#[test]
fn update_reset_count_is_also_a_1_29_direct_command() {
    // RC_UPDATE_RESET_COUNT (c_cmd.c 1.29, opcode 0x21): sets UPDATE_RESET_COUNT.
    let mut b = brick();
    tell(&mut b, &set_out(1, 70, ON_BRAKE, 0, run_state::RUNNING, 0));
    b.advance_ms(400);
    let s0 = state(&mut b, 1);
    assert_eq!(
        b.handle(&[0x00, UPDATE_RESET_COUNT_OPCODE, 1]),
        Some(vec![0x02, UPDATE_RESET_COUNT_OPCODE, 0x00])
    );
    b.advance_ms(1);
    let s = state(&mut b, 1);
    assert!(s.tacho_count <= 2, "{s:?}");
    assert!(s.rotation_count > s0.rotation_count, "{s0:?} {s:?}");
    // A port past C is 0xC0; without a reply asked for, nothing comes back.
    assert_eq!(
        b.handle(&[0x00, UPDATE_RESET_COUNT_OPCODE, 3]),
        Some(vec![0x02, UPDATE_RESET_COUNT_OPCODE, 0xC0])
    );
    assert_eq!(b.handle(&[0x80, UPDATE_RESET_COUNT_OPCODE, 0]), None);
}

#[test]
fn tacho_limits_accumulate_with_the_sign_of_the_speed() {
    // dOutputSetTachoLimit: MotorTachoCountToRun += limit (SetSpeed > 0) or -= (< 0).
    let mut fw = OutputModule::new();
    fw.set_output_state(Port::A, 50, ON_BRAKE, 0, 0, run_state::RUNNING, 100);
    fw.ms([0; 3]);
    fw.set_output_state(Port::A, 50, ON_BRAKE, 0, 0, run_state::RUNNING, 100);
    fw.ms([0; 3]);
    assert_eq!(fw.motor(Port::A).tacho_count_to_run, 200);
    assert_eq!(fw.motor(Port::A).run_forever, 0);
    fw.set_output_state(Port::B, -50, ON_BRAKE, 0, 0, run_state::RUNNING, 100);
    fw.ms([0; 3]);
    assert_eq!(fw.motor(Port::B).tacho_count_to_run, -100);
    // A limit of 0 means run for ever and leaves the count to run alone.
    fw.set_output_state(Port::A, 50, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    fw.ms([0; 3]);
    assert_eq!(fw.motor(Port::A).run_forever, 1);
}

#[test]
fn two_limits_of_100_stop_the_motor_after_about_200_degrees() {
    let mut b = brick();
    tell(
        &mut b,
        &set_out(0, 50, ON_BRAKE, 0, run_state::RUNNING, 100),
    );
    b.advance_ms(20);
    tell(
        &mut b,
        &set_out(0, 50, ON_BRAKE, 0, run_state::RUNNING, 100),
    );
    b.advance_ms(3000);
    let s = state(&mut b, 0);
    assert_eq!(s.run_state, run_state::IDLE);
    // Past 200 (not 100), by what the motor coasts after the limit: the PWM falls from
    // 50 to 0 over 50 ms (dOutputMotorIdleControl), then the motor stops.
    let over = s.tacho_count - 200;
    assert!((0..60).contains(&over), "stopped at {}", s.tacho_count);
    let t = b.sim().true_angle_deg(Port::A);
    assert!((t - f64::from(s.tacho_count)).abs() < 1.0, "{t}");
}

#[test]
fn at_the_limit_the_run_state_goes_idle_and_actual_speed_steps_to_0_by_1_per_ms() {
    // dOutputTachoLimitControl: CurrentCaptureCount >= count to run → RunState and
    // RegulationMode IDLE; in the same cycle dOutputMotorIdleControl coasts and steps
    // ActualSpeed (the PWM applied) toward 0 by 1.
    let mut b = brick();
    tell(&mut b, &set_out(0, 80, ON_BRAKE, 0, run_state::RUNNING, 90));
    let mut ms = 0;
    let at_limit = loop {
        b.advance_ms(1);
        ms += 1;
        let o = b.output(Port::A);
        if o.run_state == run_state::IDLE {
            break o;
        }
        assert_eq!(o.actual_speed, 80, "running: the set-point is the PWM");
        assert!(ms < 2000, "never reached the limit");
    };
    assert!(
        (90..93).contains(&at_limit.tacho_count),
        "{}",
        at_limit.tacho_count
    );
    assert_eq!(at_limit.actual_speed, 79);
    assert_eq!(
        b.drive(Port::A),
        Drive {
            pwm: 79,
            brake: false
        }
    );
    for k in 1..=79 {
        b.advance_ms(1);
        assert_eq!(b.output(Port::A).actual_speed, 79 - k);
    }
    assert_eq!(b.drive(Port::A), Drive::default());
    // The motor coasts to a stop a bounded distance past the limit.
    b.advance_ms(800);
    let r1 = state(&mut b, 0).rotation_count;
    b.advance_ms(200);
    let r2 = state(&mut b, 0).rotation_count;
    assert_eq!(r1, r2, "still moving");
    assert!((90..190).contains(&r2), "stopped at {r2}");
    // GETOUTPUTSTATE's power is the set-point the host wrote, not the PWM.
    assert_eq!(state(&mut b, 0).power, 80);
}

#[test]
fn a_limit_of_0_runs_for_ever() {
    // dOutputSetTachoLimit(0): MotorRunForever; dOutputTachoLimitControl then keeps the
    // count to run at TachoCount.
    let mut b = brick();
    tell(&mut b, &set_out(2, 60, ON_BRAKE, 0, run_state::RUNNING, 0));
    b.advance_ms(3000);
    let s1 = state(&mut b, 2);
    b.advance_ms(200);
    let s2 = state(&mut b, 2);
    assert_eq!(s2.run_state, run_state::RUNNING);
    assert!(s1.tacho_count > 1000, "{s1:?}");
    assert!(s2.tacho_count - s1.tacho_count > 80, "{s1:?} {s2:?}");
    assert_eq!(
        b.firmware().motor(Port::C).tacho_count_to_run,
        s2.tacho_count
    );
}

#[test]
fn running_at_power_0_is_hold_for_one_cycle_then_running_and_braked() {
    // dOutputSetSpeed(RUNNING, 0): HOLD; dOutputCtrl's HOLD branch zeroes the speeds and
    // goes back to RUNNING in the same cycle, with the brake bit UPDATE_MODE set.
    let mut fw = OutputModule::new();
    fw.set_output_state(Port::A, 80, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    for _ in 0..50 {
        fw.ms([1, 0, 0]);
    }
    assert_eq!(fw.block(Port::A).actual_speed, 80);
    fw.set_output_state(Port::A, 0, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    fw.apply_flags();
    assert_eq!(fw.motor(Port::A).run_state, run_state::HOLD);
    let drives = fw.control([1, 0, 0]);
    assert_eq!(fw.motor(Port::A).run_state, run_state::RUNNING);
    assert_eq!(fw.block(Port::A).run_state, run_state::RUNNING);
    assert_eq!(
        drives[0],
        Drive {
            pwm: 0,
            brake: true
        }
    );
    // Coast instead (power 0, no MOTORON, IDLE): the PWM only steps down, 1 per ms.
    let mut fw = OutputModule::new();
    fw.set_output_state(Port::A, 80, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    fw.ms([0; 3]);
    fw.set_output_state(Port::A, 0, 0, 0, 0, run_state::IDLE, 0);
    assert_eq!(
        fw.ms([0; 3])[0],
        Drive {
            pwm: 79,
            brake: false
        }
    );
}

#[test]
fn a_start_from_standstill_loses_the_counts_of_its_millisecond() {
    // dOutputSetSpeed with TargetSpeed 0: TACHOCountReset, so the encoder counts not yet
    // read in that cycle are gone; later cycles add theirs (dOutputCtrl).
    let mut fw = OutputModule::new();
    fw.set_output_state(Port::B, 40, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    fw.ms([0, 7, 0]);
    assert_eq!(fw.block(Port::B).tacho_count, 0);
    fw.ms([0, 7, 0]);
    assert_eq!(fw.block(Port::B).tacho_count, 7);
    // Running already (TargetSpeed 40): a new speed keeps them.
    fw.set_output_state(Port::B, 60, ON_BRAKE, 0, 0, run_state::RUNNING, 0);
    fw.ms([0, 7, 0]);
    assert_eq!(fw.block(Port::B).tacho_count, 14);
}

#[test]
fn a_regulated_start_waits_one_regulation_period() {
    // dOutputSetSpeed restarts RegulationTimeCount; dOutputRegulateMotor runs when it
    // exceeds REGULATION_TIME (100), i.e. in the 101st cycle. Until then a regulated
    // motor gets PWM 0; then dOutputCalculateMotorPosition from rest with target 50
    // gives (P 100 + I 12 + D 50) / 2 = 81.
    let mut b = brick();
    tell(
        &mut b,
        &set_out(0, 50, ON_BRAKE_REG, 1, run_state::RUNNING, 0),
    );
    b.advance_ms(u64::from(REGULATION_TIME));
    assert_eq!(b.output(Port::A).actual_speed, 0);
    assert_eq!(b.sim().true_angle_deg(Port::A), 0.0);
    b.advance_ms(1);
    assert_eq!(b.output(Port::A).actual_speed, 81);
    assert_eq!(
        b.firmware().motor(Port::A).regulation_mode,
        regstate::REGULATED
    );
}

/// Mean speed over the second second of a regulated run at power 50, in deg/s, and the
/// RotationCounts at 1 s and 2 s; with the dead-man written every 20 ms when `dead_man`.
fn regulated_run(with_dead_man: bool) -> (f64, i32, i32, i32) {
    let mut b = brick();
    tell(
        &mut b,
        &set_out(0, 50, ON_BRAKE_REG, 1, run_state::RUNNING, 0),
    );
    let mut rot = Vec::new();
    let mut max_tacho = 0;
    for tick in 1..=100 {
        b.advance_ms(20);
        if with_dead_man {
            dead_man(&mut b, 0, 50, ON_BRAKE_REG, 1, 60);
        }
        let o = b.output(Port::A);
        assert_eq!(o.run_state, run_state::RUNNING, "tick {tick}");
        max_tacho = max_tacho.max(o.tacho_count);
        if tick % 50 == 0 {
            rot.push(o.rotation_count);
        }
    }
    (f64::from(rot[1] - rot[0]), rot[0], rot[1], max_tacho)
}

#[test]
fn speed_regulation_reaches_its_speed_and_the_dead_man_does_not_disturb_it() {
    // dOutputCalculateMotorPosition: target 50 counts per 101 ms = 495 deg/s.
    let (speed, r1, r2, _) = regulated_run(false);
    assert!((470.0..520.0).contains(&speed), "{speed} deg/s");
    // The dead-man resets TachoCount (CurrentCaptureCount) and adds a limit of 60 every
    // 20 ms; the regulation uses DeltaCaptureCount, and dOutputSetSpeed with the same
    // speed and state does nothing, so the motor runs exactly the same.
    let (speed_dm, r1_dm, r2_dm, max_tacho) = regulated_run(true);
    assert_eq!((r1_dm, r2_dm), (r1, r2), "{speed} vs {speed_dm}");
    assert!(max_tacho < 60, "TachoCount reached {max_tacho}");
}

#[test]
fn the_dead_man_stops_the_motor_of_a_silent_host_within_a_second() {
    // Unregulated power 100 (about 900 deg/s): 18 deg per 20 ms tick, well inside 60.
    let mut b = brick();
    tell(&mut b, &set_out(0, 100, ON_BRAKE, 0, run_state::RUNNING, 0));
    for _ in 0..50 {
        b.advance_ms(20);
        dead_man(&mut b, 0, 100, ON_BRAKE, 0, 60);
        assert_eq!(b.output(Port::A).run_state, run_state::RUNNING);
    }
    let at_silence = state(&mut b, 0).rotation_count;
    assert!(at_silence > 700, "ran {at_silence}");
    // The host goes silent: the limit is reached, the motor coasts, and two reads of
    // RotationCount 200 ms apart agree within the second.
    b.advance_ms(800);
    let r1 = state(&mut b, 0).rotation_count;
    b.advance_ms(200);
    let r2 = state(&mut b, 0).rotation_count;
    assert_eq!(r1, r2, "still moving a second after the last command");
    assert_eq!(state(&mut b, 0).run_state, run_state::IDLE);
    assert_eq!(b.drive(Port::A), Drive::default());
    let travel = r2 - at_silence;
    assert!((40..200).contains(&travel), "coasted {travel} deg");

    // Without the dead-man (limit 0) the same silent host leaves the motor running.
    let mut b = brick();
    tell(&mut b, &set_out(0, 100, ON_BRAKE, 0, run_state::RUNNING, 0));
    b.advance_ms(1800);
    let r1 = state(&mut b, 0).rotation_count;
    b.advance_ms(200);
    let r2 = state(&mut b, 0).rotation_count;
    assert!(r2 - r1 > 150, "{r1} -> {r2}");
}

#[test]
fn write_io_map_writes_any_range_and_its_flags_apply_at_the_next_ms() {
    let mut b = brick();
    // A partial block: Flags, Mode and Speed (3 bytes at 32 + 18).
    let cmd = Command::WriteIoMap {
        module: OUTPUT_MODULE_ID,
        offset: 32 + iomap::FLAGS,
        data: vec![
            iomap::UPDATE_MODE | iomap::UPDATE_SPEED,
            ON_BRAKE,
            (-40i8) as u8,
        ],
    };
    match call(&mut b, &cmd).unwrap() {
        Reply::IoMapWritten { written, .. } => assert_eq!(written, 3),
        other => panic!("{other:?}"),
    }
    // Not applied yet: the flags wait in the IO map for cOutputCtrl.
    let o = b.output(Port::B);
    assert_eq!(o.flags, iomap::UPDATE_MODE | iomap::UPDATE_SPEED);
    assert_eq!(o.actual_speed, 0);
    // Applied at the next ms, with the RunState the IO map holds: IDLE still (the
    // firmware's own, cOutputUpdateIomap), so dOutputSetSpeed(IDLE) leaves it idle.
    b.advance_ms(1);
    let o = b.output(Port::B);
    assert_eq!(
        (o.flags, o.run_state, o.actual_speed),
        (0, run_state::IDLE, 0)
    );
    // Flags to RunState in one write (18..26, 8 bytes) runs the motor.
    tell(
        &mut b,
        &Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 32 + iomap::FLAGS,
            data: vec![
                iomap::UPDATE_MODE | iomap::UPDATE_SPEED,
                ON_BRAKE,
                (-40i8) as u8,
                0,
                96,
                32,
                32,
                run_state::RUNNING,
            ],
        },
    );
    b.advance_ms(1);
    let o = b.output(Port::B);
    assert_eq!(o.flags, 0);
    assert_eq!(o.actual_speed, -40);
    assert_eq!(o.run_state, run_state::RUNNING);
    // Counters written are the firmware's to overwrite (cOutputUpdateIomap).
    tell(
        &mut b,
        &Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 32,
            data: 12345i32.to_le_bytes().to_vec(),
        },
    );
    b.advance_ms(1);
    assert!(b.output(Port::B).tacho_count.abs() < 5);
    // Past the 100-byte map: status 0x91 (OUTOFBOUNDERY); PwnFreq at 96 is in it.
    let e = call(
        &mut b,
        &Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 98,
            data: vec![0; 3],
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("0x91"), "{e}");
    assert!(
        call(
            &mut b,
            &Command::ReadIoMap {
                module: OUTPUT_MODULE_ID,
                offset: 96,
                count: 4
            }
        )
        .is_ok()
    );
}

#[test]
fn two_synchronised_motors_run_together_and_stop_together() {
    // dOutputSyncMotorPosition keeps B and C (C's motor is 4 % weaker) in step;
    // dOutputSyncTachoLimitControl stops both when one reaches its count to run.
    let mut b = brick();
    for port in [1, 2] {
        tell(
            &mut b,
            &set_out(port, 60, ON_BRAKE_REG, 2, run_state::RUNNING, 720),
        );
        b.advance_ms(1);
    }
    b.advance_ms(500);
    let (sb, sc) = (state(&mut b, 1), state(&mut b, 2));
    assert!(
        sb.tacho_count > 150 && sc.tacho_count > 150,
        "{sb:?} {sc:?}"
    );
    assert!(
        (sb.block_tacho_count - sc.block_tacho_count).abs() < 20,
        "{sb:?} {sc:?}"
    );
    b.advance_ms(4000);
    let (sb, sc) = (state(&mut b, 1), state(&mut b, 2));
    assert_eq!((sb.run_state, sc.run_state), (0, 0), "{sb:?} {sc:?}");
    assert!(
        sb.tacho_count >= 700 && sc.tacho_count >= 700,
        "{sb:?} {sc:?}"
    );
}

#[test]
fn the_firmware_module_survives_any_io_map_contents() {
    // Any bytes the host writes, any encoder counts: no panic (debug builds check every
    // integer overflow).
    let mut fw = OutputModule::new();
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for _ in 0..20_000 {
        let r = next();
        if r % 7 == 0 {
            let offset = (r >> 8) as usize % 100;
            let len = 1 + (r >> 16) as usize % 8;
            let bytes: Vec<u8> = (0..len).map(|i| (r >> (24 + i)) as u8).collect();
            let _ = fw.write_iomap(offset, &bytes);
        }
        let c = |k: u64| ((r >> k) % 41) as i32 - 20;
        fw.ms([c(3), c(11), c(19)]);
    }
    assert!(fw.read_iomap(0, 100).is_ok());
}

/// A served brick on its pseudo-terminal, in a thread.
struct Served {
    path: std::path::PathBuf,
    stop: Arc<AtomicBool>,
    latency_us: Arc<AtomicU64>,
    thread: std::thread::JoinHandle<Emulator>,
}

fn serve(config: EmulatorConfig) -> Served {
    let mut emu = Emulator::open(config).unwrap();
    let path = emu.path().to_path_buf();
    let latency_us = emu.latency_handle();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let thread = std::thread::spawn(move || {
        emu.serve(&s).unwrap();
        emu
    });
    Served {
        path,
        stop,
        latency_us,
        thread,
    }
}

impl Served {
    fn client(&self) -> NxtClient {
        NxtClient::new(Box::new(SerialTransport::open(&self.path).unwrap()))
    }

    fn finish(self) -> Emulator {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

#[test]
fn time_passes_on_the_brick_while_nobody_talks_to_it() {
    let served = serve(EmulatorConfig::default());
    let mut c = served.client();
    let t0 = Instant::now();
    c.send(&set_out(0, 100, ON_BRAKE, 0, run_state::RUNNING, 90))
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let waited = t0.elapsed();
    let emu = served.finish();
    // No telegram came after the first, yet the brick's time followed the wall clock
    // and the motor ran to its limit and went idle: a silent host's motor coasts.
    let now = emu.brick().now_ms();
    assert!(
        now + 100 >= u64::try_from(waited.as_millis()).unwrap(),
        "{now} ms"
    );
    let o = emu.brick().output(Port::A);
    assert_eq!(o.run_state, run_state::IDLE);
    assert!((90..250).contains(&o.tacho_count), "{o:?}");
}

#[test]
fn the_latency_changes_while_serving_and_no_reply_telegrams_do_not_pay_it() {
    let served = serve(EmulatorConfig::default());
    let mut c = served.client();
    c.call(&Command::GetBatteryLevel).unwrap();
    served.latency_us.store(80_000, Ordering::Relaxed);
    let t0 = Instant::now();
    c.call(&Command::GetBatteryLevel).unwrap();
    assert!(
        t0.elapsed() >= Duration::from_millis(80),
        "{:?}",
        t0.elapsed()
    );
    // Five telegrams without a reply and one with: one delay, not six.
    let t0 = Instant::now();
    for _ in 0..5 {
        c.send(&set_out(0, 0, 0, 0, run_state::IDLE, 0)).unwrap();
    }
    c.call(&Command::GetBatteryLevel).unwrap();
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_millis(80) && took < Duration::from_millis(400),
        "{took:?}"
    );
    served.finish();
}

#[test]
fn the_bluetooth_profile_costs_30_ms_a_reply() {
    let served = serve(EmulatorConfig {
        link_profile: LinkProfile::Bluetooth,
        ..EmulatorConfig::default()
    });
    let mut c = served.client();
    for _ in 0..3 {
        c.call(&Command::KeepAlive).unwrap();
    }
    let rtt = c.rtt();
    assert!(rtt.rtt_ms_p50 >= 30.0, "{rtt:?}");
    served.finish();
}
