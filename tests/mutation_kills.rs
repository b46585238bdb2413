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
