//! Tests that kill the mutants `cargo mutants` found surviving the rest of the suite
//! (see docs/mutants.md). Grouped by the source file the mutants are in; each test says
//! which mutant(s) it kills, and where its expected numbers come from (a closed form,
//! the papers' numbers in the control reference, python-control), never from the
//! program's own output.

// ---------------------------------------------------------------------------------------
// src/backend/nxt/codec.rs
// Expected bytes come from the LEGO Bluetooth Developer Kit's layouts (little-endian
// fields, the IO map offsets of the output module), worked out by hand in the comments.
// ---------------------------------------------------------------------------------------

mod codec {
    use nxtscope::backend::nxt::codec::{Command, iomap};

    /// Kills "replace Command::name -> &'static str with \"\"" and "... with \"xyzzy\"":
    /// the direct commands' names as the BDK's Appendix 2 (direct commands) spells them,
    /// one word in capitals. The system commands' names are only checked to be distinct
    /// and non-empty (the BDK writes them with spaces, "READ IO MAP COMMAND").
    #[test]
    fn command_names_are_the_bdk_names() {
        let direct = [
            (Command::StopProgram, "STOPPROGRAM"),
            (
                Command::PlayTone {
                    freq_hz: 440,
                    duration_ms: 100,
                },
                "PLAYTONE",
            ),
            (
                Command::SetOutputState {
                    port: 0,
                    power: 0,
                    mode: 0,
                    regulation: 0,
                    turn_ratio: 0,
                    run_state: 0,
                    tacho_limit: 0,
                },
                "SETOUTPUTSTATE",
            ),
            (Command::GetOutputState { port: 0 }, "GETOUTPUTSTATE"),
            (
                Command::ResetMotorPosition {
                    port: 0,
                    relative: false,
                },
                "RESETMOTORPOSITION",
            ),
            (Command::GetBatteryLevel, "GETBATTERYLEVEL"),
            (Command::KeepAlive, "KEEPALIVE"),
        ];
        for (cmd, name) in &direct {
            assert_eq!(cmd.name(), *name);
        }
        let system = [
            Command::ReadIoMap {
                module: 0,
                offset: 0,
                count: 0,
            },
            Command::WriteIoMap {
                module: 0,
                offset: 0,
                data: vec![],
            },
            Command::GetFirmwareVersion,
            Command::GetDeviceInfo,
        ];
        let mut names: Vec<&str> = direct.iter().map(|(c, _)| c.name()).collect();
        names.extend(system.iter().map(Command::name));
        assert!(names.iter().all(|n| !n.is_empty()));
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
    }

    /// Kills "replace iomap::read_u32 -> Result<u32, CodecError> with Ok(0)" (and with
    /// Ok(1)): a TachoLimit read out of a motor block. Bytes 12..16 of block A are the
    /// u32 TachoLimit (offset 12 in the BDK's output-module map); 0x12345678 little-endian
    /// is 78 56 34 12.
    #[test]
    fn read_u32_reads_little_endian_at_the_offset() {
        let mut block = [0u8; 32];
        block[12..16].copy_from_slice(&[0x78, 0x56, 0x34, 0x12]);
        let at = usize::from(iomap::TACHO_LIMIT);
        assert_eq!(iomap::read_u32(&block, at), Ok(0x1234_5678));
        // 0xFFFF_FFFF is u32::MAX (not -1: the field is unsigned).
        block[12..16].copy_from_slice(&[0xFF; 4]);
        assert_eq!(iomap::read_u32(&block, at), Ok(u32::MAX));
        // Past the end: a length error, not a value.
        assert!(iomap::read_u32(&block, 30).is_err());
    }
}

// ---------------------------------------------------------------------------------------
// src/control/tuning.rs
// ---------------------------------------------------------------------------------------

mod tuning {
    use nxtscope::control::tuning::{TuningError, rules};

    /// Kills "replace && with || in rules" (both `&&` of the overflow check
    /// `!(kp.is_finite() && ki.is_finite() && kd.is_finite())`): an overflow of Ki alone.
    /// With Ku = 1 %/deg and Tu = 1e-320 s (finite, > 0, subnormal), the first rule with
    /// integral action, Z-N PI, has Kp = 0.45 and Ti = Tu/1.2 ≈ 8.3e-321 s, so
    /// Ki = Kp/Ti ≈ 5.4e319 > f64::MAX: infinite, while Kp and Kd (0, no D) stay finite.
    /// Z-N P before it has Ki = Kd = 0.
    #[test]
    fn an_infinite_ki_alone_is_an_overflow() {
        match rules(1.0, 1e-320) {
            Err(TuningError::Overflow { rule, ku, tu }) => {
                assert_eq!(rule, "Z-N PI");
                assert_eq!((ku, tu), (1.0, 1e-320));
            }
            other => panic!("expected an overflow in Z-N PI, got {other:?}"),
        }
    }

    /// An overflow of Kd alone: Ku = 1e308, Tu = 1e300. Z-N P: Kp = 5e307, no I or D.
    /// Z-N PI: Ki = 0.45e308·1.2/1e300 = 5.4e7, finite. Z-N PID: Kd = 0.6e308 · 0.125e300
    /// = inf. (Tu must stay well below f64::MAX/2.2, or T-L's Ti = 2.2 Tu is itself
    /// infinite and refused as a bad Ti first.)
    #[test]
    fn an_infinite_kd_alone_is_an_overflow() {
        match rules(1e308, 1e300) {
            Err(TuningError::Overflow { rule, .. }) => assert_eq!(rule, "Z-N PID"),
            other => panic!("expected an overflow in Z-N PID, got {other:?}"),
        }
    }
}

// ---------------------------------------------------------------------------------------
// src/control/metrics.rs
// ---------------------------------------------------------------------------------------

mod metrics {
    use nxtscope::control::metrics::{MetricsError, StepInfoOptions, step_info, step_metrics};

    /// Kills "replace - with + in step_info_detailed" and "replace - with /" on
    /// `prev_index: i - 1` and "replace - with /" on `prev: t_s[i - 1]`: the error names
    /// both samples of the first pair that does not increase. t = [0, 2, 1]: the pair is
    /// (1, 2), t[1] = 2 s, t[2] = 1 s.
    #[test]
    fn time_not_increasing_names_both_samples() {
        let e = step_info(
            &[0.0, 2.0, 1.0],
            &[0.0, 0.5, 1.0],
            &StepInfoOptions::default(),
        )
        .unwrap_err();
        assert_eq!(
            e,
            MetricsError::TimeNotIncreasing {
                prev_index: 1,
                index: 2,
                prev: 2.0,
                next: 1.0,
            }
        );
    }

    /// Kills "replace < with <= in step_info_detailed" on `t_s.len() < 2`: two samples
    /// are enough. t = [0, 1], y = [0, 1], final value 1 (the last sample): both the 10 %
    /// and the 90 % line are first reached at t = 1, so the rise time is 0; y[0] = 0 is
    /// the last sample outside the 2 % band, so it settles at t[1] = 1; no overshoot;
    /// peak 1 at t = 1.
    #[test]
    fn two_samples_are_a_step_response() {
        let i = step_info(&[0.0, 1.0], &[0.0, 1.0], &StepInfoOptions::default()).unwrap();
        assert_eq!(i.rise_time_s, 0.0);
        assert_eq!(i.settling_time_s, Some(1.0));
        assert_eq!(i.overshoot_pct, 0.0);
        assert_eq!((i.peak, i.peak_time_s), (1.0, 1.0));
        assert_eq!(i.final_value, 1.0);
    }

    /// Kills "replace * with / in step_info_detailed" on both sides of
    /// `s * v < s * y[i_us]` (the search for the first minimum of s·y) and "replace /
    /// with * in step_info_detailed" on `-100.0 * y_us / yf`: the undershoot is the
    /// deepest wrong-way sample in percent of the final value. With yf = 2 (the last
    /// sample) and the minimum −0.2, it is 100·0.2/2 = 10 %, whichever of the two wrong-way
    /// samples comes first (a final value other than ±1 tells `/ yf` from `* yf`).
    #[test]
    fn undershoot_is_the_deepest_wrong_way_sample() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let o = StepInfoOptions::default();
        for y in [[0.0, -0.2, -0.1, 2.0], [0.0, -0.1, -0.2, 2.0]] {
            let i = step_info(&t, &y, &o).unwrap();
            assert!((i.undershoot_pct - 10.0).abs() < 1e-12, "{y:?}: {i:?}");
        }
    }

    /// Kills "replace < with <= in step_info_detailed" on `s * y_us < 0.0`: a response
    /// that never goes the wrong way (its minimum is the 0 it starts from) has an
    /// undershoot of +0 (python-control's `step_info` gives 0), not −0, which prints
    /// as "-0" in the JSON and the tables.
    #[test]
    fn no_undershoot_is_a_positive_zero() {
        let i = step_info(
            &[0.0, 1.0, 2.0],
            &[0.0, 1.0, 2.0],
            &StepInfoOptions::default(),
        )
        .unwrap();
        assert_eq!(i.undershoot_pct.to_bits(), 0.0f64.to_bits(), "{i:?}");
    }

    /// Kills "replace < with <= in step_metrics" on `t.len() < 2`: two samples at or
    /// after the step are enough. A 0 → 500° step reached at the second sample: rise 0
    /// (10 % and 90 % both first reached at t = 1 s), settled at t = 1 s, no overshoot.
    #[test]
    fn step_metrics_with_two_samples() {
        let m = step_metrics(&[0.0, 1.0], &[0.0, 500.0], 0.0, 0.0, 500.0, 0.02).unwrap();
        assert_eq!(m.rise_time_s, Some(0.0));
        assert_eq!(m.settling_time_s, Some(1.0));
        assert_eq!(m.overshoot_pct, 0.0);
        assert_eq!((m.peak_deg, m.peak_time_s), (500.0, 1.0));
        assert_eq!(m.steady_state_error_deg, 0.0);
    }

    /// Kills "replace > with == / < / >= in step_metrics" and "replace + with - / *
    /// in step_metrics" in the branch of a loop that never reaches 90 % of its step:
    /// the peak is the first largest |angle − y0|, reported as an absolute angle. Step
    /// 10° → 510° (500°), the angle stalls at 210° (200° of travel, 40 %): the peak is
    /// 10 + 200 = 210° first reached at t = 2 s (not the repeat at 3 s), and the error
    /// is 510 − 210 = 300°.
    #[test]
    fn a_stalled_step_reports_its_first_peak() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let a = [10.0, 110.0, 210.0, 210.0];
        let m = step_metrics(&t, &a, 0.0, 10.0, 510.0, 0.02).unwrap();
        assert_eq!((m.rise_time_s, m.settling_time_s), (None, None));
        assert_eq!(m.peak_deg, 210.0);
        assert_eq!(m.peak_time_s, 2.0);
        assert_eq!(m.steady_state_error_deg, 300.0);
    }

    /// Kills "replace - with + in step_metrics" on `setpoint: setpoint_deg - y0_deg`
    /// (the shifted set-point handed to step_info, checked to be finite there): a step
    /// from 1e308° to 1.5e308° is 0.5e308°, finite, though the sum of the two is not.
    /// The step is reached at t = 1 s and held.
    #[test]
    fn a_step_near_the_float_limit_is_measured() {
        let m = step_metrics(
            &[0.0, 1.0, 2.0],
            &[1e308, 1.5e308, 1.5e308],
            0.0,
            1e308,
            1.5e308,
            0.02,
        )
        .unwrap();
        assert_eq!(m.rise_time_s, Some(0.0));
        assert_eq!(m.settling_time_s, Some(1.0));
    }
}

// ---------------------------------------------------------------------------------------
// src/control/pid.rs
// ---------------------------------------------------------------------------------------

mod pid {
    use nxtscope::control::pid::{Pid, PidConfig, PidGains};

    fn integrator() -> Pid {
        // A pure integrator, I ← I + ki·e·dt with ki = 1 %/(deg·s), limits ±100 %.
        Pid::new(PidConfig::new(PidGains {
            kp: 0.0,
            ki: 1.0,
            kd: 0.0,
        }))
        .unwrap()
    }

    /// Kills "replace < with <= in Pid::update" on `trial < min` (the anti-windup test;
    /// the upper half, `trial > max` → `>=`, is already caught by pid's unit tests and
    /// checked here too): a trial output exactly at a limit is not beyond it, so the
    /// integral still advances. Error 50° for 1 s
    /// twice: I = 50, then the trial 50 + 50 = 100 % is exactly the limit and I = 100.
    #[test]
    fn an_integral_that_reaches_the_limit_exactly_still_advances() {
        for sign in [1.0, -1.0] {
            let mut pid = integrator();
            assert_eq!(pid.update(sign * 50.0, 0.0, 1.0).unwrap(), sign * 50.0);
            assert_eq!(pid.update(sign * 50.0, 0.0, 1.0).unwrap(), sign * 100.0);
            let t = pid.terms();
            assert_eq!(t.i, sign * 100.0);
            assert!(!t.saturated, "exactly at the limit is not beyond it");
        }
    }

    /// Kills "replace || with && in Pid::set_gains" on `old.kd == 0.0 ||
    /// self.derivative == 0.0`: a zero derivative state stays zero under any new kd,
    /// without computing `0 · kd_new/kd_old`, which is 0 · ∞ = NaN when the ratio
    /// overflows (1e300 / 1e-300). The loop at rest (set-point = measurement) has D = 0.
    #[test]
    fn a_zero_derivative_state_survives_any_kd_change() {
        let mut pid = Pid::new(PidConfig::new(PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 1e-300,
        }))
        .unwrap();
        assert_eq!(pid.update(0.0, 0.0, 0.02).unwrap(), 0.0);
        pid.set_gains(PidGains {
            kp: 1.0,
            ki: 0.0,
            kd: 1e300,
        })
        .unwrap();
        // Still at rest: no output, no derivative.
        assert_eq!(pid.update(0.0, 0.0, 0.02).unwrap(), 0.0);
        assert_eq!(pid.terms().d, 0.0);
    }

    /// Kills "replace + with - in Pid::update" on `trial = p + I + increment + d` (the
    /// D term's share of the anti-windup trial output), and "replace < with == / <="
    /// on `trial < min` and "replace < with == / >" on `push < 0.0` (the downward
    /// half of the test). kp = 0, ki = kd = 1, dt = 1 s, a ±60° step from rest:
    /// D = kd·(±60 − 0)/1 = ±60 %, the increment ki·e·dt = ±60 %, so the trial
    /// 0 + 0 + 60 + 60 = ±120 % is beyond the ±100 % limit with the error pushing
    /// further: the integral does not advance (stays 0), the output is P + I + D = ±60 %.
    #[test]
    fn the_derivative_counts_in_the_anti_windup_trial() {
        for sign in [1.0, -1.0] {
            let mut pid = Pid::new(PidConfig::new(PidGains {
                kp: 0.0,
                ki: 1.0,
                kd: 1.0,
            }))
            .unwrap();
            assert_eq!(pid.update(sign * 60.0, 0.0, 1.0).unwrap(), sign * 60.0);
            let t = pid.terms();
            assert_eq!((t.p, t.i, t.d), (0.0, 0.0, sign * 60.0));
        }
    }
}

// ---------------------------------------------------------------------------------------
// src/import.rs
// Expected values are the CSV's own numbers converted by hand (ms → s is ×1e-3,
// rad → deg is ×180/π, speed is Δangle/Δt over each row's interval).
// ---------------------------------------------------------------------------------------

mod import {
    use std::path::Path;

    use nxtscope::backend::Port;
    use nxtscope::import::{
        AngleUnit, ColumnMap, ImportError, TimeUnit, read_columns, read_mapped, read_mapped_from,
    };

    fn map(time_unit: TimeUnit, angle_unit: AngleUnit, pwm: Option<&str>) -> ColumnMap {
        ColumnMap {
            time_col: "t".into(),
            angle_col: "a".into(),
            pwm_col: pwm.map(str::to_string),
            time_unit,
            angle_unit,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1.0)
    }

    /// Kills the mutants of `TimeUnit::to_s` and of the time, angle, speed and PWM
    /// arithmetic in `read_mapped_from` for an NXC-style log in ms and degrees: ticks
    /// 1000, 1020, 1060 ms are 0, 0.02, 0.06 s from the first row; angles 10, 12, 20° are
    /// 0, 2, 10°; speeds 0 (first row), 2/0.02 = 100 and 8/0.04 = 200 deg/s; the PWM
    /// column is both the commanded and the applied PWM.
    #[test]
    fn ms_and_degrees_from_the_first_row() {
        let csv = b"t,a,p\n1000,10,50\n1020,12,60\n1060,20,70\n";
        let m = map(TimeUnit::Ms, AngleUnit::Deg, Some("p"));
        let s = read_mapped_from(csv, Path::new("nxc.csv"), &m, Port::B, 7.5).unwrap();
        let want = [
            (0.0, 0.0, 0.0, 50.0),
            (0.02, 2.0, 100.0, 60.0),
            (0.06, 10.0, 200.0, 70.0),
        ];
        assert_eq!(s.len(), 3);
        for (row, (t, a, v, p)) in s.iter().zip(want) {
            assert!(close(row.t_s, t), "t {} vs {t}", row.t_s);
            assert!(close(row.angle_deg, a), "angle {} vs {a}", row.angle_deg);
            assert!(close(row.speed_dps, v), "speed {} vs {v}", row.speed_dps);
            assert_eq!((row.pwm_pct, row.actual_pwm_pct), (p, p));
            assert_eq!((row.port, row.battery_v), (Port::B, 7.5));
        }
    }

    /// Kills the mutants of `AngleUnit::to_deg` (180/π) and `TimeUnit::S`: seconds and
    /// radians. 0.5, 1.5 s are 0, 1 s; 1, 1.5 rad are 0 and 0.5 rad = 28.64788975654116°
    /// (0.5·180/π); the speed is that over 1 s. No PWM column: NaN.
    #[test]
    fn seconds_and_radians() {
        let csv = b"t,a\n0.5,1\n1.5,1.5\n";
        let m = map(TimeUnit::S, AngleUnit::Rad, None);
        let s = read_mapped_from(csv, Path::new("x.csv"), &m, Port::A, 8.28).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].t_s, s[0].angle_deg, s[0].speed_dps), (0.0, 0.0, 0.0));
        assert!(close(s[1].t_s, 1.0));
        assert!(
            close(s[1].angle_deg, 28.64788975654116),
            "{}",
            s[1].angle_deg
        );
        assert!(
            close(s[1].speed_dps, 28.64788975654116),
            "{}",
            s[1].speed_dps
        );
        assert!(s[1].pwm_pct.is_nan() && s[1].actual_pwm_pct.is_nan());
    }

    /// Kills "replace <= with >" on `t_s <= pt` and "replace - with + / /" on
    /// `previous: cols[0][i - 1]`: a time that goes back is an error naming the file's
    /// line (header = line 1, so the third data row is line 4) and both times as written
    /// (5 after 10; a repeated time is refused the same way, by `<=`).
    #[test]
    fn a_time_going_back_is_refused_with_its_line() {
        let csv = b"t,a\n0,0\n10,1\n5,2\n";
        let m = map(TimeUnit::Ms, AngleUnit::Deg, None);
        match read_mapped_from(csv, Path::new("x.csv"), &m, Port::A, 8.28) {
            Err(ImportError::TimeNotIncreasing {
                line,
                column,
                text,
                previous,
                ..
            }) => {
                assert_eq!(line, 4);
                assert_eq!(column, "t");
                assert_eq!((text.as_str(), previous.as_str()), ("5", "10"));
            }
            other => panic!("expected TimeNotIncreasing, got {other:?}"),
        }
    }

    /// Kills "replace read_columns -> ... with Ok(vec![])" / "Ok(vec![vec![]])" and the
    /// like for `read_mapped` and `read_file`: the file-reading entry points return the
    /// file's numbers (the same bytes as the in-memory tests: a header and two rows).
    #[test]
    fn the_file_entry_points_read_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.csv");
        std::fs::write(&path, "t,a\n0,2\n1000,3\n").unwrap();
        assert_eq!(
            read_columns(&path, &["a", "t"]).unwrap(),
            vec![vec![2.0, 3.0], vec![0.0, 1000.0]]
        );
        let m = map(TimeUnit::Ms, AngleUnit::Deg, None);
        let s = read_mapped(&path, &m, Port::C, 8.0).unwrap();
        assert_eq!(s.len(), 2);
        // 1000 ms = 1 s, 3 − 2 = 1°, 1°/1 s.
        assert_eq!((s[1].t_s, s[1].angle_deg, s[1].speed_dps), (1.0, 1.0, 1.0));
        assert_eq!(s[1].port, Port::C);
    }
}
