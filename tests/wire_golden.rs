//! Golden wire bytes, written by hand from the LEGO Bluetooth Developer Kit's documented
//! layouts (Appendix 1, system commands; Appendix 2, direct commands; the byte tables are
//! in `shared/reference/nxt-protocol.md`), independent of our codec.
//!
//! The client (`brick.rs`) and the virtual brick (`emulate.rs`) share the codec, so a
//! decoder bug that mirrors the encoder (reading BlockTachoCount where TachoCount is, and
//! writing it there too) passes every end-to-end test. Here:
//! - (a) the encoder gives exactly the documented request bytes;
//! - (b) the decoder reads a hand-built reply, with a distinct value in every field, into
//!   the right fields;
//! - (c) the virtual brick, fed hand-built request bytes through its public telegram
//!   handler ([`VirtualBrick::handle`], what the pseudo-terminal server and the fake USB
//!   device call), answers bytes that are checked at hand-written offsets, against the
//!   firmware's raw IO map and the motor's physical angle, never through our decoder.
//!
//! Where a byte string comes from a published client's tests, the comment says so:
//! nxt-python (github.com/schodet/nxt-python, `tests/test_brick.py`, classes `TestDirect`
//! and `TestSystem`), whose expected telegrams were written from the same LEGO documents.

use nxtscope::backend::nxt::brick::NxtBackend;
use nxtscope::backend::nxt::codec::{Command, OUTPUT_MODULE_ID, OutputState, Reply, decode_reply};
use nxtscope::backend::nxt::emulate::{EmulatorConfig, VirtualBrick};
use nxtscope::backend::nxt::usb::UsbTransport;
use nxtscope::backend::nxt::usb_fake::{FakeFaults, FakeUsbNxt};
use nxtscope::backend::{Backend, OutputCommand, Port};

/// `0x12 0x34 …` hex (spaces ignored) as bytes, so a golden string reads as the
/// published one does.
fn hex(s: &str) -> Vec<u8> {
    let digits: Vec<u8> = s.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    assert!(digits.len().is_multiple_of(2), "odd hex string {s:?}");
    digits
        .chunks(2)
        .map(|d| u8::from_str_radix(std::str::from_utf8(d).unwrap(), 16).unwrap())
        .collect()
}

/// Little-endian s32 at `at` (hand offsets: the test never uses our codec to read).
fn le_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    le_i32(b, at) as u32
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

// ---- (a) requests: our encoder gives the documented bytes -------------------------

/// nxt-python's TestDirect.test_set_output_state: port B, power −100, MOTORON, regulation
/// IDLE, turn −5, RUNNING, limit 0x04030201.
const NXT_PYTHON_SET: Command = Command::SetOutputState {
    port: 1,
    power: -100,
    mode: 0x01,
    regulation: 0,
    turn_ratio: -5,
    run_state: 0x20,
    tacho_limit: 0x0403_0201,
};

#[test]
fn setoutputstate_request_is_the_documented_telegram() {
    // BDK Appendix 2, SETOUTPUTSTATE: byte 0 0x00 (reply) / 0x80 (no reply), 1 0x04,
    // 2 port, 3 power s8, 4 mode, 5 regulation mode, 6 turn ratio s8, 7 run state,
    // 8..11 tacho limit u32 LE.
    // nxt-python TestDirect.test_set_output_state: port B, power −100, MOTORON, regulation
    // IDLE, turn −5, RUNNING, limit 0x04030201, sent without a reply:
    // "8004 01 9c 01 00 fb 20 01020304".
    let cmd = NXT_PYTHON_SET;
    assert_eq!(
        cmd.encode(false).unwrap(),
        hex("8004 01 9c 01 00 fb 20 01020304")
    );
    // The same with a reply wanted: only the type byte changes.
    assert_eq!(
        cmd.encode(true).unwrap(),
        hex("0004 01 9c 01 00 fb 20 01020304")
    );
    // Motor C, +75 %, MOTORON|BRAKE|REGULATED (0x07), MOTOR_SPEED (1), turn +50 (0x32),
    // RAMPUP (0x10), 360° (0x00000168): every field distinct from its neighbours.
    let cmd = Command::SetOutputState {
        port: 2,
        power: 75,
        mode: 0x07,
        regulation: 1,
        turn_ratio: 50,
        run_state: 0x10,
        tacho_limit: 360,
    };
    assert_eq!(
        cmd.encode(true).unwrap(),
        hex("0004 02 4b 07 01 32 10 68010000")
    );
}

#[test]
fn small_direct_requests_are_the_documented_telegrams() {
    // GETOUTPUTSTATE: [type, 0x06, port]; nxt-python test_get_output_state: "0006 01".
    assert_eq!(
        Command::GetOutputState { port: 1 }.encode(true).unwrap(),
        hex("0006 01")
    );
    // RESETMOTORPOSITION: [type, 0x0A, port, relative bool]; nxt-python
    // test_reset_motor_position (port B, relative): "000a 01 01".
    assert_eq!(
        Command::ResetMotorPosition {
            port: 1,
            relative: true
        }
        .encode(true)
        .unwrap(),
        hex("000a 01 01")
    );
    // Absolute (RotationCount) on motor C: relative byte 0.
    assert_eq!(
        Command::ResetMotorPosition {
            port: 2,
            relative: false
        }
        .encode(false)
        .unwrap(),
        hex("800a 02 00")
    );
    // GETBATTERYLEVEL: [type, 0x0B]; nxt-python test_get_battery_level: "000b".
    assert_eq!(Command::GetBatteryLevel.encode(true).unwrap(), hex("000b"));
    // KEEPALIVE: [type, 0x0D]; nxt-python test_keep_alive: "000d".
    assert_eq!(Command::KeepAlive.encode(true).unwrap(), hex("000d"));
    assert_eq!(Command::KeepAlive.encode(false).unwrap(), hex("800d"));
}

#[test]
fn io_map_requests_are_the_documented_telegrams() {
    // BDK Appendix 1, READ IO MAP: [0x01, 0x94, module id u32, offset u16, count u16].
    // nxt-python TestSystem.test_read_io_map (module 0x04030201, offset 0x3231, count
    // 0x4241): "0194 01020304 3132 4142".
    let read = Command::ReadIoMap {
        module: 0x0403_0201,
        offset: 0x3231,
        count: 0x4241,
    };
    assert_eq!(read.encode(true).unwrap(), hex("0194 01020304 3132 4142"));
    // As the project uses it: the output module (0x00020001), motor B's block and C's up
    // to ActualSpeed (offset 32, 54 bytes).
    let read = Command::ReadIoMap {
        module: OUTPUT_MODULE_ID,
        offset: 32,
        count: 54,
    };
    assert_eq!(read.encode(true).unwrap(), hex("0194 01000200 2000 3600"));
    // WRITE IO MAP: [0x01 / 0x81, 0x95, module id u32, offset u16, count u16, data...].
    // nxt-python test_write_io_map: "0195 01020304 3132 0700 21222324252627".
    let write = Command::WriteIoMap {
        module: 0x0403_0201,
        offset: 0x3231,
        data: hex("21222324252627"),
    };
    assert_eq!(
        write.encode(true).unwrap(),
        hex("0195 01020304 3132 0700 21222324252627")
    );
    // As the dead-man uses it, without a reply: motor A's bytes 12..26 (TachoLimit 90,
    // MotorRPM, Flags RESET_COUNT|MODE|SPEED|TACHO_LIMIT = 0x0F, Mode 0x03, Speed 60,
    // ActualSpeed, P/I/D 96/32/32, RUNNING, RegMode IDLE).
    let write = Command::WriteIoMap {
        module: OUTPUT_MODULE_ID,
        offset: 12,
        data: hex("5a000000 0000 0f 03 3c 00 60 20 20 20 00"),
    };
    assert_eq!(
        write.encode(false).unwrap(),
        hex("8195 01000200 0c00 0f00 5a000000 0000 0f 03 3c 00 60 20 20 20 00")
    );
}

// ---- (b) replies: our decoder reads hand-built bytes into the right fields ---------

#[test]
fn getoutputstate_reply_fields_land_where_documented() {
    // BDK Appendix 2, GETOUTPUTSTATE reply: 0 0x02, 1 0x06, 2 status, 3 port, 4 power s8,
    // 5 mode, 6 regulation, 7 turn ratio s8, 8 run state, 9..12 tacho limit u32,
    // 13..16 TachoCount s32, 17..20 BlockTachoCount s32, 21..24 RotationCount s32.
    // nxt-python test_get_output_state's reply: every multi-byte field has its own bytes,
    // so any two fields swapped read as different numbers.
    let bytes = hex("020600 01 9c 01 00 fb 20 01020304 11121314 21222324 31323334");
    assert_eq!(bytes.len(), 25);
    let reply = decode_reply(&Command::GetOutputState { port: 1 }, &bytes).unwrap();
    assert_eq!(
        reply,
        Reply::OutputState(OutputState {
            port: 1,
            power: -100,
            mode: 0x01,
            regulation: 0,
            turn_ratio: -5,
            run_state: 0x20,
            tacho_limit: 0x0403_0201,
            tacho_count: 0x1413_1211,
            block_tacho_count: 0x2423_2221,
            rotation_count: 0x3433_3231,
        })
    );
    // Negative counts (a motor turned backwards), each its own value: TachoCount −1000
    // (0xFFFFFC18), BlockTachoCount −250 (0xFFFFFF06), RotationCount +77 (0x4D), limit 0.
    let bytes = hex("020600 02 b5 07 01 ce 40 00000000 18fcffff 06ffffff 4d000000");
    let Reply::OutputState(s) = decode_reply(&Command::GetOutputState { port: 2 }, &bytes).unwrap()
    else {
        panic!("not an output state");
    };
    assert_eq!(
        (
            s.port,
            s.power,
            s.mode,
            s.regulation,
            s.turn_ratio,
            s.run_state
        ),
        (2, -75, 0x07, 1, -50, 0x40)
    );
    assert_eq!(s.tacho_limit, 0);
    assert_eq!(s.tacho_count, -1000, "TachoCount is bytes 13..16");
    assert_eq!(s.block_tacho_count, -250, "BlockTachoCount is bytes 17..20");
    assert_eq!(s.rotation_count, 77, "RotationCount is bytes 21..24");
}

#[test]
fn small_replies_decode_as_documented() {
    // Status-only replies [0x02, opcode, 0x00]; nxt-python test_reset_motor_position's
    // reply "020a00".
    let reset = Command::ResetMotorPosition {
        port: 1,
        relative: true,
    };
    assert_eq!(decode_reply(&reset, &hex("020a00")).unwrap(), Reply::Ok);
    assert_eq!(
        decode_reply(&NXT_PYTHON_SET, &hex("020400")).unwrap(),
        Reply::Ok
    );
    // GETBATTERYLEVEL: millivolts u16 at 3..4; nxt-python: "020b00 2823" is 9000 mV.
    assert_eq!(
        decode_reply(&Command::GetBatteryLevel, &hex("020b00 2823")).unwrap(),
        Reply::Battery { millivolts: 9000 }
    );
    // KEEPALIVE: sleep time-out u32 ms at 3..6; nxt-python: "020d00 01020304".
    assert_eq!(
        decode_reply(&Command::KeepAlive, &hex("020d00 01020304")).unwrap(),
        Reply::KeepAlive {
            sleep_ms: 0x0403_0201
        }
    );
    // A non-zero status (0xC0, value out of range: a port past C) is an error.
    assert!(decode_reply(&Command::GetOutputState { port: 7 }, &hex("0206c0")).is_err());
}

#[test]
fn io_map_replies_decode_as_documented() {
    // READ IO MAP reply: [0x02, 0x94, status, module id u32, count u16, data...].
    // nxt-python test_read_io_map's reply is "029400 01020304 0700 21222324252627" with
    // two padding bytes after the data (its reader ignores them); our decoder takes the
    // exact length, so here without them.
    let read = Command::ReadIoMap {
        module: 0x0403_0201,
        offset: 0x3231,
        count: 7,
    };
    assert_eq!(
        decode_reply(&read, &hex("029400 01020304 0700 21222324252627")).unwrap(),
        Reply::IoMapRead {
            module: 0x0403_0201,
            data: hex("21222324252627"),
        }
    );
    // WRITE IO MAP reply: [0x02, 0x95, status, module id u32, written u16]; nxt-python
    // test_write_io_map: "029500 01020304 0700".
    let write = Command::WriteIoMap {
        module: 0x0403_0201,
        offset: 0x3231,
        data: hex("21222324252627"),
    };
    assert_eq!(
        decode_reply(&write, &hex("029500 01020304 0700")).unwrap(),
        Reply::IoMapWritten {
            module: 0x0403_0201,
            written: 7
        }
    );
}

// ---- (c) the virtual brick answers documented bytes ---------------------------------

/// A virtual brick with a manual clock: time passes only by `advance_ms`.
fn brick() -> VirtualBrick {
    VirtualBrick::with_manual_clock(EmulatorConfig::default()).unwrap()
}

/// Send hand-built `request` bytes; the reply bytes (a reply must come).
fn ask(b: &mut VirtualBrick, request: &[u8]) -> Vec<u8> {
    b.handle(request)
        .unwrap_or_else(|| panic!("no reply to {request:02X?}"))
}

/// Motor `port`'s TachoCount, BlockTachoCount and RotationCount as the firmware's raw IO map
/// holds them (offsets 0, 4, 8 of the output module), read without our codec.
fn raw_counts(b: &VirtualBrick, port: usize) -> (i32, i32, i32) {
    let m = b.firmware().iomap();
    let at = 32 * port;
    (le_i32(m, at), le_i32(m, at + 4), le_i32(m, at + 8))
}

#[test]
fn the_virtual_brick_answers_getoutputstate_with_each_counter_at_its_offset() {
    let mut b = brick();
    // SETOUTPUTSTATE motor A, 75 %, MOTORON|BRAKE (0x03), regulation IDLE, turn 0,
    // RUNNING, no limit, reply wanted: the reply is exactly [0x02, 0x04, 0x00].
    assert_eq!(
        ask(&mut b, &hex("0004 00 4b 03 00 00 20 00000000")),
        hex("020400")
    );
    b.advance_ms(500);
    // RESETMOTORPOSITION relative (BlockTachoCount) at 0.5 s, absolute (RotationCount)
    // at 0.8 s: from then on the three counters differ by what had been counted at the
    // resets (c_cmd.c RC_RESET_POSITION; tests/firmware.rs checks the rules).
    let (tacho_at_block_reset, _, _) = raw_counts(&b, 0);
    assert_eq!(ask(&mut b, &hex("000a 00 01")), hex("020a00"));
    b.advance_ms(300);
    let (tacho_at_rotation_reset, _, _) = raw_counts(&b, 0);
    assert_eq!(ask(&mut b, &hex("000a 00 00")), hex("020a00"));
    b.advance_ms(200);

    let r = ask(&mut b, &hex("0006 00"));
    assert_eq!(r.len(), 25, "{r:02X?}");
    assert_eq!(&r[..3], &[0x02, 0x06, 0x00], "reply, GETOUTPUTSTATE, ok");
    assert_eq!(r[3], 0x00, "port A");
    assert_eq!(r[4] as i8, 75, "power");
    assert_eq!(r[5], 0x03, "mode MOTORON|BRAKE");
    assert_eq!(r[6], 0x00, "regulation IDLE");
    assert_eq!(r[7] as i8, 0, "turn ratio");
    assert_eq!(r[8], 0x20, "run state RUNNING");
    assert_eq!(le_u32(&r, 9), 0, "tacho limit");
    let (tacho, block, rotation) = (le_i32(&r, 13), le_i32(&r, 17), le_i32(&r, 21));
    // TachoCount counts every degree since power-on: the motor's own angle (the encoder
    // counts whole degrees, and the firmware's count is at most the last 1 ms behind).
    let angle = b.sim().true_angle_deg(Port::A);
    assert!(
        (f64::from(tacho) - angle).abs() <= 2.0,
        "TachoCount (bytes 13..16) {tacho} vs the motor's angle {angle:.1}°"
    );
    assert!(tacho > 300, "the motor turned: {tacho}");
    assert_eq!(
        block,
        tacho - tacho_at_block_reset,
        "BlockTachoCount (bytes 17..20): counts since the relative reset"
    );
    assert_eq!(
        rotation,
        tacho - tacho_at_rotation_reset,
        "RotationCount (bytes 21..24): counts since the absolute reset"
    );
    assert!(
        tacho > block && block > rotation && rotation > 0,
        "{r:02X?}"
    );
    // And the reply's bytes are the IO map's own (offsets 0, 4, 8, 12 of motor A's block).
    let m = b.firmware().iomap();
    assert_eq!(&r[13..25], &m[0..12]);
    assert_eq!(&r[9..13], &m[12..16]);

    // Motor B was never driven: its reply has port 1 and zero counts.
    let r = ask(&mut b, &hex("0006 01"));
    assert_eq!(&r[..4], &[0x02, 0x06, 0x00, 0x01]);
    assert_eq!(&r[13..25], &[0; 12]);
    // A port past C: status 0xC0 (value out of range) and nothing more.
    assert_eq!(ask(&mut b, &hex("0006 03")), hex("0206c0"));
}

#[test]
fn the_virtual_brick_takes_the_published_setoutputstate_bytes() {
    let mut b = brick();
    // nxt-python's SETOUTPUTSTATE (no reply): motor B, −100, MOTORON, IDLE, turn −5,
    // RUNNING, limit 0x04030201. No reply comes.
    assert_eq!(b.handle(&hex("8004 01 9c 01 00 fb 20 01020304")), None);
    // c_cmd.c RC_SET_OUT_STATE copies the fields into motor B's block (offset 32) and sets
    // UPDATE_MODE | UPDATE_SPEED | UPDATE_TACHO_LIMIT (0x07) in Flags; read raw.
    let m = b.firmware().iomap();
    let blk = &m[32..64];
    assert_eq!(blk[20] as i8, -100, "Speed (+20)");
    assert_eq!(blk[19], 0x01, "Mode (+19)");
    assert_eq!(blk[26], 0x00, "RegMode (+26)");
    assert_eq!(blk[28] as i8, -5, "SyncTurnParameter (+28)");
    assert_eq!(blk[25], 0x20, "RunState (+25)");
    assert_eq!(le_u32(blk, 12), 0x0403_0201, "TachoLimit (+12)");
    assert_eq!(
        blk[18] & 0x7F,
        0x07,
        "Flags (+18): MODE | SPEED | TACHO_LIMIT"
    );
    // Motor A and C untouched.
    assert_eq!(m[20], 0, "A's Speed");
    assert_eq!(m[64 + 20], 0, "C's Speed");
    // After the next cycle the flags are applied and the firmware drives −100 %
    // (unregulated: ActualSpeed = Speed), backwards.
    b.advance_ms(200);
    let m = b.firmware().iomap();
    assert_eq!(m[32 + 18] & 0x7F, 0, "flags applied");
    assert_eq!(m[32 + 21] as i8, -100, "ActualSpeed (+21)");
    let (tacho, _, _) = raw_counts(&b, 1);
    assert!(tacho < -50, "motor B turned backwards: {tacho}");
}

#[test]
fn the_virtual_brick_answers_io_map_reads_and_writes_as_documented() {
    let mut b = brick();
    // Drive motor A at 60 % (no reply), reset its BlockTachoCount at 0.3 s.
    assert_eq!(b.handle(&hex("8004 00 3c 03 00 00 20 00000000")), None);
    b.advance_ms(300);
    let (t_reset, _, _) = raw_counts(&b, 0);
    assert_eq!(b.handle(&hex("800a 00 01")), None);
    b.advance_ms(300);

    // READ IO MAP of the output module (0x00020001), offset 0, 32 bytes: motor A's block.
    let r = ask(&mut b, &hex("0194 01000200 0000 2000"));
    assert_eq!(r.len(), 9 + 32, "{r:02X?}");
    assert_eq!(&r[..3], &[0x02, 0x94, 0x00]);
    assert_eq!(le_u32(&r, 3), 0x0002_0001, "module id (3..6)");
    assert_eq!(le_u16(&r, 7), 32, "count (7..8)");
    let d = &r[9..];
    let tacho = le_i32(d, 0);
    let angle = b.sim().true_angle_deg(Port::A);
    assert!(
        (f64::from(tacho) - angle).abs() <= 2.0,
        "TachoCount (+0) {tacho} vs angle {angle:.1}"
    );
    assert_eq!(le_i32(d, 4), tacho - t_reset, "BlockTachoCount (+4)");
    assert_eq!(le_i32(d, 8), tacho, "RotationCount (+8): never reset");
    assert_eq!(le_u32(d, 12), 0, "TachoLimit (+12)");
    assert_eq!(d[18] & 0x7F, 0, "Flags (+18): applied");
    assert_eq!(d[19], 0x03, "Mode (+19)");
    assert_eq!(d[20] as i8, 60, "Speed (+20)");
    assert_eq!(
        d[21] as i8, 60,
        "ActualSpeed (+21): unregulated, the set-point"
    );
    assert_eq!(
        &d[22..25],
        &[96, 32, 32],
        "RegP/I/D (+22..24): the defaults"
    );
    assert_eq!(d[25], 0x20, "RunState (+25)");
    assert_eq!(d[26], 0x00, "RegMode (+26)");
    assert_eq!(d[28], 0x00, "SyncTurnParameter (+28)");
    assert!(tacho > le_i32(d, 4) && le_i32(d, 4) > 0);

    // READ IO MAP of offsets 32..85 (the project's one read for B and C): count 54.
    let r = ask(&mut b, &hex("0194 01000200 2000 3600"));
    assert_eq!(r.len(), 9 + 54);
    assert_eq!(le_u16(&r, 7), 54);
    assert_eq!(&r[9..], &b.firmware().iomap()[32..86]);

    // WRITE IO MAP motor B's RegP/I/D (offset 32 + 22 = 54, 3 bytes), reply wanted:
    // [0x02, 0x95, 0x00, module id, written = 3].
    let r = ask(&mut b, &hex("0195 01000200 3600 0300 40 10 08"));
    assert_eq!(r, hex("029500 01000200 0300"));
    assert_eq!(&b.firmware().iomap()[54..57], &[0x40, 0x10, 0x08]);
    // Without a reply: nothing comes back, the bytes are written all the same.
    assert_eq!(b.handle(&hex("8195 01000200 5600 0100 7f")), None);
    assert_eq!(b.firmware().iomap()[86], 0x7F, "C's RegP (64 + 22)");
    // Another module: status 0x90 (module not found).
    assert_eq!(ask(&mut b, &hex("0194 01000900 0000 0100")), hex("029490"));
}

#[test]
fn the_virtual_brick_answers_battery_and_keepalive_as_documented() {
    let mut b = brick();
    // GETBATTERYLEVEL: the simulated battery is 8.28 V = 8280 mV = 0x2058, u16 LE.
    assert_eq!(ask(&mut b, &hex("000b")), hex("020b00 5820"));
    // KEEPALIVE: the sleep time-out, u32 LE: 600 000 ms (10 min) = 0x000927C0.
    assert_eq!(ask(&mut b, &hex("000d")), hex("020d00 c0270900"));
    assert_eq!(b.handle(&hex("800d")), None);
    // An opcode the brick does not know (0x02 STARTPROGRAM here): 0xBE.
    assert_eq!(ask(&mut b, &hex("0002")), hex("0202be"));
}

// ---- the client on the wire: what it sends and how it reads the reply ----------------

/// The bytes of the host's writes to the bulk OUT endpoint since transfer `after`, and
/// the replies it read, in order.
fn wire(fake: &FakeUsbNxt, after: u64) -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let t: Vec<_> = fake
        .transfers()
        .into_iter()
        .filter(|t| t.number > after)
        .collect();
    let out = t.iter().filter(|t| t.is_out()).map(|t| t.data.clone());
    let inn = t.iter().filter(|t| t.is_in()).map(|t| t.data.clone());
    (out.collect(), inn.collect())
}

fn last_transfer(fake: &FakeUsbNxt) -> u64 {
    fake.transfers().last().map_or(0, |t| t.number)
}

#[test]
fn the_client_sends_documented_telegrams_and_reads_rotationcount_at_its_offset() {
    // The real client (NxtBackend) through the real USB transport on the fake device
    // (one telegram per bulk transfer, no length prefix), the virtual brick behind it.
    let fake = FakeUsbNxt::open(EmulatorConfig::default(), FakeFaults::default()).unwrap();
    let mut nxt =
        NxtBackend::connect(Box::new(UsbTransport::with_endpoints(fake.clone()))).unwrap();
    // Connecting asks KEEPALIVE, and the brick answers its 10 min sleep time-out.
    let (out, inn) = wire(&fake, 0);
    assert_eq!(out[0], hex("000d"));
    assert_eq!(inn[0], hex("020d00 c0270900"));

    // A PWM command on B: one WRITE IO MAP without a reply of B's bytes 12..26, the
    // dead-man (nxt-protocol.md: TachoLimit, MotorRPM, Flags RESET_COUNT | MODE | SPEED |
    // TACHO_LIMIT, Mode, Speed, ActualSpeed, RegP/I/D, RunState, RegMode).
    let mark = last_transfer(&fake);
    nxt.set_output(Port::B, &OutputCommand::pwm(60)).unwrap();
    let (out, inn) = wire(&fake, mark);
    assert_eq!(out.len(), 1, "{out:02X?}");
    assert!(inn.is_empty(), "no reply asked for");
    let t = &out[0];
    assert_eq!(t.len(), 10 + 15, "{t:02X?}");
    assert_eq!(
        &t[..2],
        &[0x81, 0x95],
        "system command, no reply, WRITE IO MAP"
    );
    assert_eq!(le_u32(t, 2), 0x0002_0001, "the output module");
    assert_eq!(le_u16(t, 6), 32 + 12, "B's TachoLimit");
    assert_eq!(le_u16(t, 8), 15, "count");
    assert!(le_u32(t, 10) > 0, "a dead-man limit: {}", le_u32(t, 10));
    assert_eq!(&t[14..16], &[0, 0], "MotorRPM");
    assert_eq!(t[16], 0x08 | 0x01 | 0x02 | 0x04, "Flags");
    assert_eq!(t[17], 0x03, "Mode MOTORON | BRAKE");
    assert_eq!(t[18] as i8, 60, "Speed");
    assert_eq!(&t[20..23], &[96, 32, 32], "RegP/I/D as they are");
    assert_eq!(t[23], 0x20, "RunState RUNNING");
    assert_eq!(t[24], 0x00, "RegMode IDLE");

    // Commanded again every 20 ms for 0.3 s, as the loop does (each re-arms the dead-man
    // and so resets TachoCount; a host silent that long would see the motor coast).
    for _ in 0..15 {
        std::thread::sleep(std::time::Duration::from_millis(20));
        nxt.set_output(Port::B, &OutputCommand::pwm(60)).unwrap();
    }
    // A few of the firmware's 1 ms cycles, so that the last command's flags are applied
    // and ActualSpeed is the firmware's own again (the write carries the last value read).
    std::thread::sleep(std::time::Duration::from_millis(5));
    // Reading B: READ IO MAP of B's whole block (offset 32, 32 bytes), reply wanted.
    let mark = last_transfer(&fake);
    let st = nxt.read_port(Port::B).unwrap();
    let (out, inn) = wire(&fake, mark);
    assert_eq!(out, vec![hex("0194 01000200 2000 2000")]);
    let r = &inn[0];
    assert_eq!(r.len(), 9 + 32);
    assert_eq!(&r[..9], &hex("029400 01000200 2000")[..]);
    // The angle the client reports is RotationCount, bytes +8..11 of the block (the
    // dead-man resets TachoCount, +0..3, every command), and it is the motor's own angle.
    assert_eq!(st.tacho_deg, le_i32(r, 9 + 8), "{r:02X?}");
    assert!(
        le_i32(r, 9) < le_i32(r, 9 + 8) / 2,
        "TachoCount (+0), reset by each command, is well below RotationCount: {r:02X?}"
    );
    let angle = fake.with_brick(|b| b.sim().true_angle_deg(Port::B));
    assert!(
        (f64::from(st.tacho_deg) - angle).abs() <= 2.0,
        "{} vs {angle:.1}",
        st.tacho_deg
    );
    assert!(st.tacho_deg > 50, "B turned: {}", st.tacho_deg);
    assert_eq!(st.actual_pwm_pct, r[9 + 21] as i8, "ActualSpeed at +21");
    assert_eq!(st.actual_pwm_pct, 60);
    assert_eq!(st.command.power_pct, r[9 + 20] as i8, "Speed at +20");
    assert_eq!(st.command.mode.0, r[9 + 19], "Mode at +19");

    // B and C together: one READ IO MAP from B's RotationCount (32 + 8 = 40) to C's
    // Overloaded (64 + 27), 52 bytes; B's angle at data 0..3, C's at 32..35.
    let mark = last_transfer(&fake);
    let mut both = Vec::new();
    nxt.read_ports(&[Port::B, Port::C], &mut both).unwrap();
    let (out, inn) = wire(&fake, mark);
    assert_eq!(out, vec![hex("0194 01000200 2800 3400")]);
    let r = &inn[0];
    assert_eq!(r.len(), 9 + 52);
    assert_eq!(both[0].tacho_deg, le_i32(r, 9));
    assert_eq!(both[1].tacho_deg, le_i32(r, 9 + 32));
    assert_eq!(both[1].tacho_deg, 0, "C never moved");
    assert!(both[0].tacho_deg >= st.tacho_deg);
}

#[test]
fn the_virtual_brick_on_its_terminal_frames_each_telegram_with_its_length() {
    use std::io::{Read, Write};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};
    // Bluetooth framing (BDK, nxt-protocol.md): each telegram preceded by its length, 2
    // bytes LE, not counting themselves. Hand-framed bytes on the pseudo-terminal the
    // emulator serves (raw on its side), its answer read back as bytes.
    let mut emu =
        nxtscope::backend::nxt::emulate::Emulator::open(EmulatorConfig::default()).unwrap();
    let path = emu.path().to_path_buf();
    let stop = Arc::new(AtomicBool::new(false));
    let server = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || emu.serve(&stop))
    };
    let mut tty = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .unwrap();
    nxtscope::backend::nxt::serial::set_raw(&tty).unwrap();
    let mut exchange = |framed: &[u8], want: usize| {
        tty.write_all(framed).unwrap();
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(5);
        while got.len() < want {
            assert!(
                nxtscope::backend::nxt::serial::wait_readable(&tty, deadline).unwrap(),
                "only {got:02X?} within 5 s"
            );
            let mut buf = [0u8; 64];
            let n = tty.read(&mut buf).unwrap();
            got.extend_from_slice(&buf[..n]);
        }
        got
    };
    // KEEPALIVE, 2 bytes: "0200 000d" → 7 bytes back: "0700 020d00 c0270900".
    assert_eq!(exchange(&hex("0200 000d"), 9), hex("0700 020d00 c0270900"));
    // GETBATTERYLEVEL and GETOUTPUTSTATE of C in one write: two framed replies, in order.
    let mut two = hex("0200 000b");
    two.extend(hex("0300 0006 02"));
    let got = exchange(&two, 7 + 27);
    assert_eq!(&got[..7], &hex("0500 020b00 5820")[..]);
    assert_eq!(le_u16(&got, 7), 25, "GETOUTPUTSTATE's length prefix");
    assert_eq!(
        &got[9..13],
        &[0x02, 0x06, 0x00, 0x02],
        "reply, opcode, ok, port C"
    );
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap().unwrap();
}
