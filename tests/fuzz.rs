//! Fuzzing as part of the test suite: property tests (proptest) of every parser and of
//! the virtual brick, each "never panics, never hangs, errors are typed", and round
//! trips where they hold. Deterministic (a fixed seed, no failure files written).
//!
//! `NXTSCOPE_FUZZ_CASES=N` sets the number of cases of the cheap targets (the costly
//! ones run N divided by their cost, at least 1); the default keeps the whole file
//! within a few seconds. `NXTSCOPE_FUZZ_SEED=S` changes the seed. Each target prints its
//! cases and rate (`-- --nocapture`); see docs/fuzzing.md.

mod common;

use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};

use nxtscope::backend::Port;
use nxtscope::backend::nxt::codec::{
    self, BtDeframer, CodecError, Command, MAX_IOMAP_WRITE, MAX_TELEGRAM, OUTPUT_MODULE_ID, Status,
    bt_frame, opcode, telegram,
};
use nxtscope::backend::nxt::emulate::{EmulatorConfig, UPDATE_RESET_COUNT_OPCODE, VirtualBrick};
use nxtscope::datalog::{self, DatalogWriter, Sample, Sidecar};
use nxtscope::figure::{self, FigureKind};
use nxtscope::import::{self, AngleUnit, ColumnMap, TimeUnit};
use nxtscope::tui::theme::{COLOUR_KEYS, Theme};

// ---------------------------------------------------------------------------------------
// The harness: a runner per target with its case count, its rate printed, a watchdog.
// ---------------------------------------------------------------------------------------

/// Cases of a target of cost 1 unless `NXTSCOPE_FUZZ_CASES` says otherwise.
const DEFAULT_CASES: u32 = 3000;

/// A case running longer than this is a hang: the watchdog prints the input and aborts.
const HANG_LIMIT: Duration = Duration::from_secs(20);

fn base_cases() -> u32 {
    std::env::var("NXTSCOPE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(DEFAULT_CASES)
}

fn seed() -> u64 {
    std::env::var("NXTSCOPE_FUZZ_SEED")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0x6e78_7473_636f_7065) // "nxtscope"
}

/// The case currently running in one target, for the watchdog.
type Current = Arc<Mutex<Option<(Instant, Box<dyn Debug + Send>)>>>;

/// Run `test` on `cases / cost` inputs of `strategy` (at least 1), deterministically;
/// print the rate; fail with the minimal input proptest shrank to. A case that runs
/// past [`HANG_LIMIT`] aborts the process, printing its input.
fn fuzz<S>(name: &str, cost: u32, strategy: S, test: impl Fn(S::Value) -> Result<(), TestCaseError>)
where
    S: Strategy,
    S::Value: Clone + Debug + Send + 'static,
{
    let cases = (base_cases() / cost.max(1)).max(1);
    let config = Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(seed()),
        max_shrink_iters: 2048,
        max_shrink_time: 20_000,
        ..Config::default()
    };
    let current: Current = Arc::new(Mutex::new(None));
    let done = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (current, done, name) = (Arc::clone(&current), Arc::clone(&done), name.to_string());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
                let cur = current.lock().unwrap_or_else(|e| e.into_inner());
                if let Some((since, input)) = cur.as_ref()
                    && since.elapsed() > HANG_LIMIT
                {
                    eprintln!("fuzz {name}: HANG: a case ran over {HANG_LIMIT:?}: {input:?}");
                    std::process::abort();
                }
            }
        })
    };
    let mut runner = TestRunner::new(config);
    let start = Instant::now();
    let result = runner.run(&strategy, |v| {
        *current.lock().unwrap_or_else(|e| e.into_inner()) =
            Some((Instant::now(), Box::new(v.clone())));
        let r = test(v);
        *current.lock().unwrap_or_else(|e| e.into_inner()) = None;
        r
    });
    let took = start.elapsed();
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    println!(
        "fuzz {name}: {cases} cases in {:.3} s, {:.0} cases/s",
        took.as_secs_f64(),
        f64::from(cases) / took.as_secs_f64().max(1e-9)
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

/// A unique scratch path for one case (a shared temporary folder).
fn scratch(name: &str, ext: &str) -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = DIR.get_or_init(|| tempfile::tempdir().unwrap());
    let n = N.fetch_add(1, Ordering::Relaxed);
    dir.path().join(format!("{name}-{n}.{ext}"))
}

/// An error message must start with the file it is about.
fn names_the_file(msg: &str, path: &Path) -> Result<(), TestCaseError> {
    prop_assert!(
        msg.starts_with(&path.display().to_string()),
        "error does not start with its file {}: {msg}",
        path.display()
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Inputs: telegrams, commands, byte mutations, samples.
// ---------------------------------------------------------------------------------------

const TYPES: [u8; 6] = [
    telegram::DIRECT,
    telegram::DIRECT_NO_REPLY,
    telegram::SYSTEM,
    telegram::SYSTEM_NO_REPLY,
    telegram::REPLY,
    0x55,
];

const OPCODES: [u8; 13] = [
    opcode::STOP_PROGRAM,
    opcode::PLAY_TONE,
    opcode::SET_OUTPUT_STATE,
    opcode::GET_OUTPUT_STATE,
    opcode::RESET_MOTOR_POSITION,
    opcode::GET_BATTERY_LEVEL,
    opcode::KEEP_ALIVE,
    opcode::GET_FIRMWARE_VERSION,
    opcode::READ_IO_MAP,
    opcode::WRITE_IO_MAP,
    opcode::GET_DEVICE_INFO,
    UPDATE_RESET_COUNT_OPCODE,
    0x42,
];

/// A port byte: mostly a real one or "all", sometimes anything.
fn port_byte() -> impl Strategy<Value = u8> {
    prop_oneof![4 => 0u8..3, 1 => Just(0xFF), 1 => any::<u8>()]
}

/// Any command the codec knows, every field arbitrary (ports, modules and offsets
/// mostly near the ones that mean something to the brick).
fn any_command() -> impl Strategy<Value = Command> {
    let module = prop_oneof![3 => Just(OUTPUT_MODULE_ID), 1 => any::<u32>()];
    let offset = prop_oneof![3 => 0u16..110, 1 => any::<u16>()];
    prop_oneof![
        Just(Command::StopProgram),
        (any::<u16>(), any::<u16>()).prop_map(|(freq_hz, duration_ms)| Command::PlayTone {
            freq_hz,
            duration_ms
        }),
        (
            port_byte(),
            any::<i8>(),
            any::<u8>(),
            any::<u8>(),
            any::<i8>(),
            any::<u8>(),
            prop_oneof![Just(0u32), 0u32..2000, any::<u32>()],
        )
            .prop_map(
                |(port, power, mode, regulation, turn_ratio, run_state, tacho_limit)| {
                    Command::SetOutputState {
                        port,
                        power,
                        mode,
                        regulation,
                        turn_ratio,
                        run_state,
                        tacho_limit,
                    }
                }
            ),
        port_byte().prop_map(|port| Command::GetOutputState { port }),
        (port_byte(), any::<bool>())
            .prop_map(|(port, relative)| Command::ResetMotorPosition { port, relative }),
        Just(Command::GetBatteryLevel),
        Just(Command::KeepAlive),
        (
            module.clone(),
            offset.clone(),
            prop_oneof![0u16..64, any::<u16>()]
        )
            .prop_map(|(module, offset, count)| Command::ReadIoMap {
                module,
                offset,
                count
            }),
        (module, offset, vec(any::<u8>(), 0..=MAX_IOMAP_WRITE)).prop_map(
            |(module, offset, data)| Command::WriteIoMap {
                module,
                offset,
                data
            }
        ),
        Just(Command::GetFirmwareVersion),
        Just(Command::GetDeviceInfo),
    ]
}

/// Telegram-like bytes: anything, a known type and opcode with any rest, or a real
/// request mutated.
fn telegram_bytes() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        vec(any::<u8>(), 0..80),
        (
            prop::sample::select(TYPES.to_vec()),
            prop::sample::select(OPCODES.to_vec()),
            vec(any::<u8>(), 0..70)
        )
            .prop_map(|(t, o, rest)| {
                let mut v = vec![t, o];
                v.extend(rest);
                v
            }),
        (any_command(), any::<bool>(), vec(mutation(), 0..3)).prop_map(|(c, r, m)| {
            let t = c.encode(r).unwrap();
            mutate(&t, &m)
        }),
    ]
}

/// One change to a file's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    /// Set byte `at` (modulo the length) to a value.
    Set(usize, u8),
    /// Flip one bit of byte `at`.
    Flip(usize, u8),
    /// Cut the file at `at`.
    Truncate(usize),
    /// Insert bytes at `at`.
    Insert(usize, Vec<u8>),
    /// Remove `len` bytes from `at`.
    Remove(usize, usize),
    /// Duplicate line `n`.
    DupLine(usize),
    /// Delete line `n`.
    DelLine(usize),
    /// Swap lines `a` and `b`.
    SwapLines(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let interesting =
        prop::sample::select(b",;\t\n\r\"{}[]:-.0123456789eE+ \x00\xef\xbb\xbf".to_vec());
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Mutation::Set(a, b)),
        (any::<usize>(), interesting.clone()).prop_map(|(a, b)| Mutation::Set(a, b)),
        (any::<usize>(), 0u8..8).prop_map(|(a, b)| Mutation::Flip(a, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), vec(interesting, 1..6)).prop_map(|(a, b)| Mutation::Insert(a, b)),
        (any::<usize>(), 1usize..40).prop_map(|(a, n)| Mutation::Remove(a, n)),
        any::<usize>().prop_map(Mutation::DupLine),
        any::<usize>().prop_map(Mutation::DelLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
    ]
}

fn mutate(seed: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for m in muts {
        let len = v.len();
        let at = |i: usize| if len == 0 { 0 } else { i % len };
        match m {
            Mutation::Set(i, b) if len > 0 => v[at(*i)] = *b,
            Mutation::Flip(i, bit) if len > 0 => v[at(*i)] ^= 1 << bit,
            Mutation::Truncate(i) => v.truncate(i % (len + 1)),
            Mutation::Insert(i, b) => {
                let i = i % (len + 1);
                v.splice(i..i, b.iter().copied());
            }
            Mutation::Remove(i, n) if len > 0 => {
                let i = at(*i);
                v.drain(i..(i + n).min(len));
            }
            Mutation::DupLine(_) | Mutation::DelLine(_) | Mutation::SwapLines(..) => {
                let mut lines: Vec<Vec<u8>> = v
                    .split_inclusive(|&b| b == b'\n')
                    .map(<[u8]>::to_vec)
                    .collect();
                if lines.is_empty() {
                    continue;
                }
                let n = lines.len();
                match m {
                    Mutation::DupLine(i) => {
                        let l = lines[i % n].clone();
                        lines.insert(i % n, l);
                    }
                    Mutation::DelLine(i) => {
                        lines.remove(i % n);
                    }
                    Mutation::SwapLines(a, b) => lines.swap(a % n, b % n),
                    _ => {}
                }
                v = lines.concat();
            }
            _ => {}
        }
    }
    v
}

/// A finite number: small, round, or anywhere in f64's finite range.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -1000.0f64..1000.0,
        1 => (-100i32..100).prop_map(f64::from),
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
    ]
}

fn any_port() -> impl Strategy<Value = Port> {
    prop::sample::select(Port::ALL.to_vec())
}

/// One sample, every number finite; the event without surrounding whitespace (the
/// reader trims fields).
fn any_sample() -> impl Strategy<Value = Sample> {
    let event = prop_oneof![
        Just(String::new()),
        Just("step".to_string()),
        Just("hold_on".to_string()),
        "[ -~]{0,12}".prop_map(|s| s.trim().to_string()),
        "\\PC{0,8}".prop_map(|s| s.trim().to_string()),
    ];
    (
        (
            finite(),
            any_port(),
            proptest::option::of(finite()),
            proptest::option::of(finite()),
            finite(),
            finite(),
            finite(),
        ),
        (
            finite(),
            finite(),
            proptest::option::of(finite()),
            proptest::option::of(finite()),
            proptest::option::of(finite()),
            any::<bool>(),
            event,
        ),
    )
        .prop_map(
            |(
                (t_s, port, setpoint_deg, setpoint_dps, angle_deg, speed_dps, pwm_pct),
                (actual_pwm_pct, battery_v, kp, ki, kd, hold, event),
            )| Sample {
                t_s,
                port,
                setpoint_deg,
                setpoint_dps,
                angle_deg,
                speed_dps,
                pwm_pct,
                actual_pwm_pct,
                battery_v,
                kp,
                ki,
                kd,
                hold,
                event,
            },
        )
}

/// A real datalog and its sidecar, as `nxtscope run position --duration 0.5 --out`
/// writes them (the simulator, a virtual clock): the seed corpus of the file readers.
fn seed_files() -> &'static (Vec<u8>, Vec<u8>) {
    static SEED: OnceLock<(Vec<u8>, Vec<u8>)> = OnceLock::new();
    SEED.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = common::arg(dir.path(), "seed.csv");
        common::run_json(&["run", "position", "--duration", "0.5", "--out", &out]);
        let csv = std::fs::read(&out).unwrap();
        let json = std::fs::read(datalog::sidecar_path(Path::new(&out))).unwrap();
        assert!(csv.len() > 1000 && json.len() > 100);
        (csv, json)
    })
}

// ---------------------------------------------------------------------------------------
// The codec.
// ---------------------------------------------------------------------------------------

#[test]
fn request_decoder() {
    fuzz("request decoder", 1, telegram_bytes(), |bytes| {
        match Command::decode(&bytes) {
            // What decodes is a valid request: encoding it gives a request that decodes
            // to the same command (the same bytes, but for RESETMOTORPOSITION's flag,
            // where any non-zero byte is "relative" and encodes as 1).
            Ok((cmd, reply)) => {
                let again = cmd.encode(reply).unwrap();
                prop_assert_eq!(again.len(), bytes.len());
                prop_assert_eq!(Command::decode(&again).unwrap(), (cmd.clone(), reply));
                if !matches!(cmd, Command::ResetMotorPosition { .. }) {
                    prop_assert_eq!(again, bytes);
                }
            }
            Err(e) => {
                // Typed: a status the brick can answer, a message.
                let _ = e.status();
                prop_assert!(!e.to_string().is_empty());
            }
        }
        Ok(())
    });
}

#[test]
fn request_round_trip() {
    fuzz(
        "request round trip",
        1,
        (any_command(), any::<bool>()),
        |(cmd, reply)| {
            let t = cmd.encode(reply).unwrap();
            prop_assert!(t.len() <= MAX_TELEGRAM);
            prop_assert_eq!(Command::decode(&t).unwrap(), (cmd, reply));
            Ok(())
        },
    );
    // A WRITE IO MAP over the 64-byte telegram is refused, not cut.
    fuzz(
        "request too long",
        4,
        (
            any::<u32>(),
            any::<u16>(),
            vec(any::<u8>(), MAX_IOMAP_WRITE + 1..300),
        ),
        |(module, offset, data)| {
            let cmd = Command::WriteIoMap {
                module,
                offset,
                data,
            };
            prop_assert!(matches!(cmd.encode(true), Err(CodecError::TooLong(_))));
            Ok(())
        },
    );
}

/// The reply bytes to try for `cmd`: anything, a reply header with any rest, the
/// virtual brick's real reply mutated, or a status.
fn reply_case() -> impl Strategy<Value = (Command, Vec<u8>)> {
    any_command().prop_flat_map(|cmd| {
        let op = cmd.opcode();
        let mut brick = VirtualBrick::with_manual_clock(EmulatorConfig::default()).unwrap();
        let real = brick.handle(&cmd.encode(true).unwrap()).unwrap();
        let bytes = prop_oneof![
            vec(any::<u8>(), 0..80),
            (prop_oneof![Just(0u8), any::<u8>()], vec(any::<u8>(), 0..66)).prop_map(
                move |(status, rest)| {
                    let mut v = vec![telegram::REPLY, op, status];
                    v.extend(rest);
                    v
                }
            ),
            vec(mutation(), 0..3).prop_map(move |m| mutate(&real, &m)),
        ];
        (Just(cmd), bytes)
    })
}

#[test]
fn reply_decoder() {
    fuzz("reply decoder", 2, reply_case(), |(cmd, bytes)| {
        match codec::decode_reply(&cmd, &bytes) {
            Ok(reply) => {
                // Only a success reply to this very command decodes.
                prop_assert_eq!(&bytes[..3], &[telegram::REPLY, cmd.opcode(), 0][..]);
                // And it is the reply the brick would send with that payload: the same
                // bytes, but for GETDEVICEINFO, whose decoding is lenient by design (a
                // 15-byte name without its NUL, bytes after the NUL, invalid UTF-8 and
                // the address's 7th byte are not kept): there, the same length, and
                // a reply that decodes.
                let again = codec::encode_reply(&cmd, Ok(&reply));
                if cmd == Command::GetDeviceInfo {
                    prop_assert_eq!(again.len(), bytes.len());
                    prop_assert!(codec::decode_reply(&cmd, &again).is_ok());
                } else {
                    prop_assert_eq!(again, bytes);
                }
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        Ok(())
    });
}

#[test]
fn a_status_reply_decodes_to_its_status() {
    fuzz(
        "status reply",
        1,
        (any_command(), 1u8..=255),
        |(cmd, code)| {
            let Some(status) = Status::from_code(code) else {
                return Ok(());
            };
            let bytes = codec::encode_status(cmd.opcode(), status);
            prop_assert_eq!(
                codec::decode_reply(&cmd, &bytes),
                Err(CodecError::Status(status))
            );
            Ok(())
        },
    );
}

/// Drain every complete telegram; never more iterations than bytes pushed (no hang).
fn drain(
    d: &mut BtDeframer,
    pushed: usize,
) -> Result<Vec<Result<Vec<u8>, CodecError>>, TestCaseError> {
    let mut out = Vec::new();
    for _ in 0..=pushed {
        match d.next_telegram() {
            Ok(None) => {
                // What is left is less than one telegram and its prefix.
                prop_assert!(d.buffered() < 2 + MAX_TELEGRAM, "{} left", d.buffered());
                return Ok(out);
            }
            Ok(Some(t)) => {
                prop_assert!((1..=MAX_TELEGRAM).contains(&t.len()));
                out.push(Ok(t));
            }
            Err(e) => {
                prop_assert!(matches!(e, CodecError::FrameLength(_)), "{e:?}");
                prop_assert_eq!(d.buffered(), 0);
                out.push(Err(e));
            }
        }
    }
    Err(TestCaseError::fail("the deframer keeps yielding"))
}

#[test]
fn bluetooth_deframer() {
    fuzz(
        "bt deframer chunks",
        1,
        vec(
            prop_oneof![
                vec(any::<u8>(), 0..80),
                vec(any::<u8>(), 1..=MAX_TELEGRAM).prop_map(|t| bt_frame(&t)),
            ],
            0..12,
        ),
        |chunks| {
            let mut d = BtDeframer::default();
            for c in &chunks {
                d.push(c);
                drain(&mut d, c.len())?;
            }
            Ok(())
        },
    );
    // Whole frames cut anywhere come out whole, in order.
    fuzz(
        "bt deframer round trip",
        1,
        (
            vec(vec(any::<u8>(), 1..=MAX_TELEGRAM), 0..8),
            vec(any::<usize>(), 0..10),
        ),
        |(telegrams, cuts)| {
            let stream: Vec<u8> = telegrams.iter().flat_map(|t| bt_frame(t)).collect();
            let mut cuts: Vec<usize> = cuts.iter().map(|c| c % (stream.len() + 1)).collect();
            cuts.push(stream.len());
            cuts.sort_unstable();
            let mut d = BtDeframer::default();
            let mut got = Vec::new();
            let mut from = 0;
            for c in cuts {
                d.push(&stream[from..c]);
                got.extend(drain(&mut d, c - from)?);
                from = c;
            }
            let want: Vec<Result<Vec<u8>, CodecError>> = telegrams.into_iter().map(Ok).collect();
            prop_assert_eq!(got, want);
            prop_assert_eq!(d.buffered(), 0);
            Ok(())
        },
    );
}

// ---------------------------------------------------------------------------------------
// The virtual brick.
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
enum BrickOp {
    Raw(Vec<u8>),
    Cmd(Command, bool),
    Advance(u16),
}

#[test]
fn virtual_brick() {
    let op = prop_oneof![
        2 => telegram_bytes().prop_map(BrickOp::Raw),
        4 => (any_command(), any::<bool>()).prop_map(|(c, r)| BrickOp::Cmd(c, r)),
        2 => (0u16..40).prop_map(BrickOp::Advance),
    ];
    fuzz("virtual brick", 10, vec(op, 1..24), |ops| {
        let mut brick = VirtualBrick::with_manual_clock(EmulatorConfig::default()).unwrap();
        for op in &ops {
            match op {
                BrickOp::Raw(t) => {
                    if let Some(r) = brick.handle(t) {
                        // An answer is a reply telegram to that opcode, at most 64 bytes.
                        prop_assert!(r.len() >= 3 && r.len() <= MAX_TELEGRAM, "{r:?}");
                        prop_assert_eq!(r[0], telegram::REPLY);
                        prop_assert_eq!(r[1], t[1]);
                    }
                }
                BrickOp::Cmd(cmd, wanted) => {
                    let r = brick.handle(&cmd.encode(*wanted).unwrap());
                    prop_assert_eq!(r.is_some(), *wanted);
                    if let Some(r) = r {
                        // The brick's reply always decodes: a success or a named status.
                        match codec::decode_reply(cmd, &r) {
                            Ok(_) | Err(CodecError::Status(_)) => {}
                            Err(e) => {
                                return Err(TestCaseError::fail(format!(
                                    "the client cannot read the brick's reply {r:?}: {e}"
                                )));
                            }
                        }
                    }
                }
                BrickOp::Advance(ms) => brick.advance_ms(u64::from(*ms)),
            }
        }
        brick.advance_ms(50);
        for port in Port::ALL {
            let b = brick.output(port);
            prop_assert!((-100..=100).contains(&b.actual_speed), "{port}: {b:?}");
            let v = brick.sim().true_speed_dps(port);
            prop_assert!(v.is_finite(), "{port}: speed {v}");
        }
        Ok(())
    });
}

// ---------------------------------------------------------------------------------------
// The datalog and its sidecar.
// ---------------------------------------------------------------------------------------

fn check_log(bytes: &[u8]) -> Result<(), TestCaseError> {
    let name = Path::new("fuzz.csv");
    match datalog::read_log_from(bytes, name) {
        Ok(samples) => {
            for s in &samples {
                let all = [
                    s.t_s,
                    s.angle_deg,
                    s.speed_dps,
                    s.pwm_pct,
                    s.actual_pwm_pct,
                    s.battery_v,
                ];
                prop_assert!(all.iter().all(|v| v.is_finite()), "{s:?}");
                let opt = [s.setpoint_deg, s.setpoint_dps, s.kp, s.ki, s.kd];
                prop_assert!(opt.iter().flatten().all(|v| v.is_finite()), "{s:?}");
            }
        }
        Err(e) => names_the_file(&e.to_string(), name)?,
    }
    Ok(())
}

#[test]
fn datalog_reader_on_arbitrary_bytes() {
    let header = b"t_s,port,setpoint_deg,setpoint_dps,angle_deg,speed_dps,pwm_pct,actual_pwm_pct,battery_v,kp,ki,kd,hold,event\n";
    fuzz(
        "datalog reader bytes",
        2,
        prop_oneof![
            vec(any::<u8>(), 0..400),
            vec(any::<u8>(), 0..300).prop_map(move |rest| [&header[..], &rest].concat()),
        ],
        |bytes| check_log(&bytes),
    );
}

#[test]
fn datalog_reader_on_mutated_real_logs() {
    let (csv, _) = seed_files();
    assert!(datalog::read_log_from(&csv[..], Path::new("seed.csv")).is_ok());
    fuzz("datalog reader mutations", 10, vec(mutation(), 1..6), |m| {
        check_log(&mutate(csv, &m))
    });
}

/// Samples a run can produce: every value within `datalog::limits` (clamped there, so
/// the limits themselves are tried), the times sorted and less than a day apart.
fn within_limits(mut samples: Vec<Sample>) -> Vec<Sample> {
    use nxtscope::datalog::limits::*;
    let c = |v: f64, m: f64| v.clamp(-m, m);
    for s in samples.iter_mut() {
        s.t_s = s.t_s.abs() % 1000.0;
        s.setpoint_deg = s.setpoint_deg.map(|v| c(v, MAX_ANGLE_DEG));
        s.setpoint_dps = s.setpoint_dps.map(|v| c(v, MAX_SPEED_DPS));
        s.angle_deg = c(s.angle_deg, MAX_ANGLE_DEG);
        s.speed_dps = c(s.speed_dps, MAX_SPEED_DPS);
        s.pwm_pct = c(s.pwm_pct, MAX_PWM_PCT);
        s.actual_pwm_pct = c(s.actual_pwm_pct, MAX_PWM_PCT);
        s.battery_v = s.battery_v.abs().min(MAX_BATTERY_V);
        for g in [&mut s.kp, &mut s.ki, &mut s.kd] {
            *g = g.map(|v| c(v, MAX_GAIN));
        }
    }
    samples.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    samples
}

#[test]
fn datalog_round_trip() {
    fuzz(
        "datalog round trip",
        4,
        vec(any_sample(), 0..20).prop_map(within_limits),
        |samples| {
            let mut w = DatalogWriter::new(Vec::new(), "rt.csv").unwrap();
            for s in &samples {
                w.write(s).unwrap();
            }
            let bytes = w.finish().unwrap();
            let back = datalog::read_log_from(&bytes[..], Path::new("rt.csv"));
            prop_assert!(back.is_ok(), "{:?}", back.err().map(|e| e.to_string()));
            prop_assert_eq!(back.unwrap(), samples);
            Ok(())
        },
    );
}

fn check_sidecar(bytes: &[u8]) -> Result<(), TestCaseError> {
    let path = scratch("sidecar", "json");
    std::fs::write(&path, bytes).unwrap();
    let r = datalog::read_sidecar(&path);
    let _ = std::fs::remove_file(&path);
    if let Err(e) = r {
        names_the_file(&e.to_string(), &path)?;
    }
    Ok(())
}

#[test]
fn sidecar_reader() {
    let (_, json) = seed_files();
    fuzz(
        "sidecar reader",
        10,
        prop_oneof![
            vec(any::<u8>(), 0..300),
            vec(mutation(), 1..6).prop_map(|m| mutate(json, &m)),
        ],
        |bytes| check_sidecar(&bytes),
    );
    fuzz(
        "sidecar round trip",
        10,
        (
            "\\PC{0,12}",
            "\\PC{0,12}",
            finite(),
            any::<bool>(),
            proptest::option::of(any::<u64>()),
            vec(any_port(), 0..3),
        ),
        |(experiment, backend, period_ms, realtime, seed, ports)| {
            let mut s = Sidecar::new(experiment, backend, period_ms, realtime);
            s.seed = seed;
            s.ports = ports;
            let path = scratch("sidecar-rt", "json");
            datalog::write_sidecar(&path, &s).unwrap();
            let back = datalog::read_sidecar(&path);
            let _ = std::fs::remove_file(&path);
            let back = back.unwrap();
            // serde_json's `float_roundtrip` parses floats exactly: the period comes back
            // to the bit (see `sidecar_period_round_trips_exactly`).
            prop_assert_eq!(back.period_ms.to_bits(), s.period_ms.to_bits());
            prop_assert_eq!(back, s);
            Ok(())
        },
    );
}

/// FOUND BY FUZZING (sidecar round trip): a sidecar's `period_ms` did not read back
/// exactly: `write_sidecar` writes -94.44006406658247 (the shortest round-trip form) but
/// `read_sidecar` (`serde_json::from_slice`) parsed it as -94.44006406658248, one ulp
/// off, because serde_json's default float parser is not exact. Fixed by its
/// `float_roundtrip` feature (Cargo.toml).
#[test]
fn sidecar_period_round_trips_exactly() {
    let s = Sidecar::new("position", "sim", -94.44006406658247, false);
    let path = scratch("sidecar-ulp", "json");
    datalog::write_sidecar(&path, &s).unwrap();
    let back = datalog::read_sidecar(&path).unwrap();
    assert_eq!(
        back.period_ms.to_bits(),
        s.period_ms.to_bits(),
        "{}",
        back.period_ms
    );
}

// ---------------------------------------------------------------------------------------
// The importer of other tools' CSV files.
// ---------------------------------------------------------------------------------------

const NAMES: [&str; 5] = ["time", "t", "deg", "motorPIDdegrees", "power"];

fn foreign_csv() -> impl Strategy<Value = Vec<u8>> {
    let cell = prop_oneof![
        4 => finite().prop_map(|v| v.to_string()),
        4 => (0i64..100_000).prop_map(|v| v.to_string()),
        1 => Just(String::new()),
        1 => prop::sample::select(vec!["nan", "inf", "-inf", "1e999", "abc", "\"1\"", " 5 "])
            .prop_map(str::to_string),
    ];
    let header = vec(
        prop_oneof![
            4 => prop::sample::select(NAMES.to_vec()).prop_map(str::to_string),
            1 => "[a-z\u{feff} ]{0,6}"
        ],
        0..5,
    );
    (
        prop::sample::select(vec![",", ";", "\t"]),
        header,
        vec(vec(cell, 0..6), 0..12),
        prop::sample::select(vec!["\n", "\r\n"]),
    )
        .prop_map(|(sep, header, rows, eol)| {
            let mut s = header.join(sep);
            for r in rows {
                s.push_str(eol);
                s.push_str(&r.join(sep));
            }
            s.into_bytes()
        })
}

fn column_map() -> impl Strategy<Value = ColumnMap> {
    let name = prop::sample::select(NAMES.to_vec()).prop_map(str::to_string);
    (
        name.clone(),
        name.clone(),
        proptest::option::of(name),
        prop::sample::select(vec![TimeUnit::S, TimeUnit::Ms]),
        prop::sample::select(vec![AngleUnit::Deg, AngleUnit::Rad]),
    )
        .prop_map(
            |(time_col, angle_col, pwm_col, time_unit, angle_unit)| ColumnMap {
                time_col,
                angle_col,
                pwm_col,
                time_unit,
                angle_unit,
            },
        )
}

#[test]
fn importer_with_column_mappings() {
    fuzz(
        "importer",
        2,
        (
            prop_oneof![4 => foreign_csv(), 1 => vec(any::<u8>(), 0..200)],
            column_map(),
            any_port(),
            finite(),
        ),
        |(bytes, map, port, battery)| {
            let path = Path::new("foreign.csv");
            match import::read_mapped_from(&bytes, path, &map, port, battery) {
                Ok(samples) => {
                    // Times from the first row, strictly increasing.
                    prop_assert!(!samples.is_empty());
                    prop_assert_eq!(samples[0].t_s, 0.0);
                    for w in samples.windows(2) {
                        prop_assert!(w[0].t_s < w[1].t_s, "{} then {}", w[0].t_s, w[1].t_s);
                    }
                    prop_assert!(samples.iter().all(|s| s.port == port));
                }
                Err(e) => names_the_file(&e.to_string(), path)?,
            }
            Ok(())
        },
    );
}

// ---------------------------------------------------------------------------------------
// The theme parser.
// ---------------------------------------------------------------------------------------

fn themes() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("themes");
    let mut v: Vec<Vec<u8>> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    v.sort();
    assert!(!v.is_empty());
    v
}

fn check_theme(text: &str) -> Result<(), TestCaseError> {
    let source = Path::new("fuzz-theme.toml");
    if let Err(e) = Theme::parse("fuzz", text, source) {
        prop_assert_eq!(e.file(), source);
        prop_assert!(!e.to_string().is_empty());
        if let Some(line) = e.line() {
            prop_assert!(
                line >= 1 && line <= text.lines().count() + 1,
                "line {line} of {} lines: {e}",
                text.lines().count()
            );
        }
    }
    Ok(())
}

#[test]
fn theme_parser() {
    let seeds = themes();
    let colour = prop_oneof![
        Just("#a0b0c0".to_string()),
        Just("ansi:255".to_string()),
        Just("ansi:256".to_string()),
        Just("light-blue".to_string()),
        "[#a-z0-9: _-]{0,10}",
    ];
    let key = prop_oneof![
        4 => prop::sample::select(COLOUR_KEYS.to_vec()).prop_map(str::to_string),
        1 => "[a-z_]{1,8}",
    ];
    fuzz(
        "theme parser",
        4,
        prop_oneof![
            "\\PC{0,200}",
            vec((key, colour), 0..20).prop_map(|kv| {
                kv.iter()
                    .map(|(k, v)| format!("{k} = \"{v}\"\n"))
                    .collect::<String>()
            }),
            (prop::sample::select(seeds), vec(mutation(), 1..5))
                .prop_map(|(s, m)| String::from_utf8_lossy(&mutate(&s, &m)).into_owned()),
        ],
        |text| check_theme(&text),
    );
}

// ---------------------------------------------------------------------------------------
// The figure builder, drawn to SVG in memory.
// ---------------------------------------------------------------------------------------

const KINDS: [FigureKind; 8] = [
    FigureKind::SpeedPwm,
    FigureKind::Oscillation,
    FigureKind::Step,
    FigureKind::ModelFit,
    FigureKind::ClosedLoop,
    FigureKind::Bode,
    FigureKind::CrossCoupled,
    FigureKind::Trace,
];

#[test]
fn figure_builder() {
    fuzz(
        "figure builder",
        100,
        (
            prop::sample::select(KINDS.to_vec()),
            vec(any_sample(), 0..12),
            any_port(),
            proptest::option::of(finite()),
            proptest::option::of(finite()),
        ),
        |(kind, samples, port, setpoint, x_max)| {
            let mut ctx = figure::build::Context::bare("fuzz.csv");
            ctx.setpoint_deg = setpoint;
            ctx.x_max = x_max;
            if let Ok(fig) = figure::build::figure(kind, &samples, port, &ctx) {
                match figure::render_svg(&fig, (400, 250)) {
                    Ok(svg) => prop_assert!(svg.contains("<svg")),
                    Err(e) => prop_assert!(!e.to_string().is_empty()),
                }
            }
            Ok(())
        },
    );
}
