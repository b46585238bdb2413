//! The NXT direct and system commands as bytes, both ways: encoding requests and decoding
//! replies for the client, decoding requests and encoding replies for the virtual brick,
//! the Bluetooth length prefix, and the firmware's status codes as a typed error with
//! their names. Pure: no I/O.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The largest telegram (type byte included, Bluetooth prefix excluded) sent or accepted.
pub const MAX_TELEGRAM: usize = 64;

/// The module id of the output module in the IO map.
pub const OUTPUT_MODULE_ID: u32 = 0x0002_0001;

/// The most data bytes a READ IO MAP reply carries: what fits in one 64-byte telegram
/// (the firmware caps the count at 55 over USB).
pub const MAX_IOMAP_READ: usize = MAX_TELEGRAM - 9;

/// The most data bytes a WRITE IO MAP request carries in one 64-byte telegram.
pub const MAX_IOMAP_WRITE: usize = MAX_TELEGRAM - 10;

/// Telegram type bytes (byte 0 of every telegram).
pub mod telegram {
    /// Direct command, reply wanted.
    pub const DIRECT: u8 = 0x00;
    /// Direct command, no reply.
    pub const DIRECT_NO_REPLY: u8 = 0x80;
    /// System command, reply wanted.
    pub const SYSTEM: u8 = 0x01;
    /// System command, no reply.
    pub const SYSTEM_NO_REPLY: u8 = 0x81;
    /// A reply.
    pub const REPLY: u8 = 0x02;
}

/// The opcodes (byte 1) of the commands this codec knows.
pub mod opcode {
    pub const STOP_PROGRAM: u8 = 0x01;
    pub const PLAY_TONE: u8 = 0x03;
    pub const SET_OUTPUT_STATE: u8 = 0x04;
    pub const GET_OUTPUT_STATE: u8 = 0x06;
    pub const RESET_MOTOR_POSITION: u8 = 0x0A;
    pub const GET_BATTERY_LEVEL: u8 = 0x0B;
    pub const KEEP_ALIVE: u8 = 0x0D;
    /// System command.
    pub const GET_FIRMWARE_VERSION: u8 = 0x88;
    /// System command.
    pub const READ_IO_MAP: u8 = 0x94;
    /// System command.
    pub const WRITE_IO_MAP: u8 = 0x95;
    /// System command.
    pub const GET_DEVICE_INFO: u8 = 0x9B;
}

/// IO map: motor p's 32-byte block at offset 32*p; field offsets inside a block, and the
/// update bits of the Flags field.
pub mod iomap {
    use super::CodecError;

    pub const TACHO_COUNT: u16 = 0;
    pub const BLOCK_TACHO_COUNT: u16 = 4;
    pub const ROTATION_COUNT: u16 = 8;
    pub const TACHO_LIMIT: u16 = 12;
    /// MotorRPM (s16): not updated by the firmware.
    pub const MOTOR_RPM: u16 = 16;
    pub const FLAGS: u16 = 18;
    pub const MODE: u16 = 19;
    /// Set-point power (s8).
    pub const SPEED: u16 = 20;
    /// The PWM duty the firmware really applies (s8, -100..100).
    pub const ACTUAL_SPEED: u16 = 21;
    pub const REG_P: u16 = 22;
    pub const REG_I: u16 = 23;
    pub const REG_D: u16 = 24;
    pub const RUN_STATE: u16 = 25;
    pub const REG_MODE: u16 = 26;
    pub const OVERLOADED: u16 = 27;
    pub const SYNC_TURN: u16 = 28;
    /// The size of one motor's block.
    pub const BLOCK_LEN: u16 = 32;

    pub const UPDATE_MODE: u8 = 0x01;
    pub const UPDATE_SPEED: u8 = 0x02;
    pub const UPDATE_TACHO_LIMIT: u8 = 0x04;
    pub const UPDATE_RESET_COUNT: u8 = 0x08;
    /// Needed for new P/I/D values to take effect.
    pub const UPDATE_PID_VALUES: u8 = 0x10;
    pub const UPDATE_RESET_BLOCK_COUNT: u8 = 0x20;
    pub const UPDATE_RESET_ROTATION_COUNT: u8 = 0x40;

    /// The offset of motor `port`'s block in the output module (32 × port).
    pub fn motor_offset(port: u8) -> u16 {
        BLOCK_LEN * u16::from(port)
    }

    fn field<const N: usize>(data: &[u8], at: usize) -> Result<[u8; N], CodecError> {
        data.get(at..)
            .and_then(|rest| rest.first_chunk::<N>())
            .copied()
            .ok_or(CodecError::Length {
                what: "IO map field",
                expected: at.saturating_add(N),
                got: data.len(),
            })
    }

    /// The little-endian s32 at `at` in data read from the IO map (e.g. a TachoCount in a
    /// read that spans several blocks).
    pub fn read_i32(data: &[u8], at: usize) -> Result<i32, CodecError> {
        field::<4>(data, at).map(i32::from_le_bytes)
    }

    /// The little-endian u32 at `at` in data read from the IO map.
    pub fn read_u32(data: &[u8], at: usize) -> Result<u32, CodecError> {
        field::<4>(data, at).map(u32::from_le_bytes)
    }

    /// The s8 at `at` in data read from the IO map (e.g. an ActualSpeed).
    pub fn read_i8(data: &[u8], at: usize) -> Result<i8, CodecError> {
        field::<1>(data, at).map(i8::from_le_bytes)
    }

    /// The u8 at `at` in data read from the IO map.
    pub fn read_u8(data: &[u8], at: usize) -> Result<u8, CodecError> {
        field::<1>(data, at).map(u8::from_le_bytes)
    }
}

/// Reads little-endian fields off a telegram whose length has been checked.
struct Reader<'a> {
    rest: &'a [u8],
    what: &'static str,
    expected: usize,
    got: usize,
}

impl<'a> Reader<'a> {
    /// A reader of `bytes`, which must be exactly `expected` long, past its first `skip`
    /// bytes (the header).
    fn exact(
        bytes: &'a [u8],
        skip: usize,
        what: &'static str,
        expected: usize,
    ) -> Result<Self, CodecError> {
        let err = CodecError::Length {
            what,
            expected,
            got: bytes.len(),
        };
        if bytes.len() != expected {
            return Err(err);
        }
        let rest = bytes.get(skip..).ok_or(err)?;
        Ok(Reader {
            rest,
            what,
            expected,
            got: bytes.len(),
        })
    }

    fn chunk<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let (head, rest) = self
            .rest
            .split_first_chunk::<N>()
            .ok_or(CodecError::Length {
                what: self.what,
                expected: self.expected,
                got: self.got,
            })?;
        self.rest = rest;
        Ok(*head)
    }

    fn u8(&mut self) -> Result<u8, CodecError> {
        self.chunk().map(u8::from_le_bytes)
    }
    fn i8(&mut self) -> Result<i8, CodecError> {
        self.chunk().map(i8::from_le_bytes)
    }
    fn u16(&mut self) -> Result<u16, CodecError> {
        self.chunk().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Result<u32, CodecError> {
        self.chunk().map(u32::from_le_bytes)
    }
    fn i32(&mut self) -> Result<i32, CodecError> {
        self.chunk().map(i32::from_le_bytes)
    }
    fn rest(self) -> &'a [u8] {
        self.rest
    }
}

/// A request to the brick: the direct and system commands nxtscope uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// STOPPROGRAM (direct 0x01).
    StopProgram,
    /// PLAYTONE (direct 0x03).
    PlayTone { freq_hz: u16, duration_ms: u16 },
    /// SETOUTPUTSTATE (direct 0x04). `port` 0xFF = all; `tacho_limit` 0 = run forever.
    SetOutputState {
        port: u8,
        power: i8,
        mode: u8,
        regulation: u8,
        turn_ratio: i8,
        run_state: u8,
        tacho_limit: u32,
    },
    /// GETOUTPUTSTATE (direct 0x06).
    GetOutputState { port: u8 },
    /// RESETMOTORPOSITION (direct 0x0A): `relative` true resets BlockTachoCount, false
    /// RotationCount.
    ResetMotorPosition { port: u8, relative: bool },
    /// GETBATTERYLEVEL (direct 0x0B).
    GetBatteryLevel,
    /// KEEPALIVE (direct 0x0D).
    KeepAlive,
    /// READ IO MAP (system 0x94).
    ReadIoMap {
        module: u32,
        offset: u16,
        count: u16,
    },
    /// WRITE IO MAP (system 0x95); the count sent is `data.len()`.
    WriteIoMap {
        module: u32,
        offset: u16,
        data: Vec<u8>,
    },
    /// GETFIRMWAREVERSION (system 0x88).
    GetFirmwareVersion,
    /// GETDEVICEINFO (system 0x9B).
    GetDeviceInfo,
}

impl Command {
    /// The command's opcode (byte 1 of its request and of its reply).
    pub fn opcode(&self) -> u8 {
        match self {
            Command::StopProgram => opcode::STOP_PROGRAM,
            Command::PlayTone { .. } => opcode::PLAY_TONE,
            Command::SetOutputState { .. } => opcode::SET_OUTPUT_STATE,
            Command::GetOutputState { .. } => opcode::GET_OUTPUT_STATE,
            Command::ResetMotorPosition { .. } => opcode::RESET_MOTOR_POSITION,
            Command::GetBatteryLevel => opcode::GET_BATTERY_LEVEL,
            Command::KeepAlive => opcode::KEEP_ALIVE,
            Command::ReadIoMap { .. } => opcode::READ_IO_MAP,
            Command::WriteIoMap { .. } => opcode::WRITE_IO_MAP,
            Command::GetFirmwareVersion => opcode::GET_FIRMWARE_VERSION,
            Command::GetDeviceInfo => opcode::GET_DEVICE_INFO,
        }
    }

    /// Whether this is a system command (IO map, firmware version, device info) rather
    /// than a direct command.
    pub fn is_system(&self) -> bool {
        matches!(
            self,
            Command::ReadIoMap { .. }
                | Command::WriteIoMap { .. }
                | Command::GetFirmwareVersion
                | Command::GetDeviceInfo
        )
    }

    /// The command's name as in the LEGO documentation, e.g. "SETOUTPUTSTATE".
    pub fn name(&self) -> &'static str {
        match self {
            Command::StopProgram => "STOPPROGRAM",
            Command::PlayTone { .. } => "PLAYTONE",
            Command::SetOutputState { .. } => "SETOUTPUTSTATE",
            Command::GetOutputState { .. } => "GETOUTPUTSTATE",
            Command::ResetMotorPosition { .. } => "RESETMOTORPOSITION",
            Command::GetBatteryLevel => "GETBATTERYLEVEL",
            Command::KeepAlive => "KEEPALIVE",
            Command::ReadIoMap { .. } => "READ IO MAP",
            Command::WriteIoMap { .. } => "WRITE IO MAP",
            Command::GetFirmwareVersion => "GETFIRMWAREVERSION",
            Command::GetDeviceInfo => "GETDEVICEINFO",
        }
    }

    /// The telegram (type byte first, no BT prefix). `reply` false → 0x80 / 0x81 type (no
    /// reply). Errors if over 64 bytes (WriteIoMap with more than 54 data bytes).
    pub fn encode(&self, reply: bool) -> Result<Vec<u8>, CodecError> {
        let ty = match (self.is_system(), reply) {
            (false, true) => telegram::DIRECT,
            (false, false) => telegram::DIRECT_NO_REPLY,
            (true, true) => telegram::SYSTEM,
            (true, false) => telegram::SYSTEM_NO_REPLY,
        };
        let mut t = Vec::with_capacity(16);
        t.push(ty);
        t.push(self.opcode());
        match self {
            Command::StopProgram
            | Command::GetBatteryLevel
            | Command::KeepAlive
            | Command::GetFirmwareVersion
            | Command::GetDeviceInfo => {}
            Command::PlayTone {
                freq_hz,
                duration_ms,
            } => {
                t.extend_from_slice(&freq_hz.to_le_bytes());
                t.extend_from_slice(&duration_ms.to_le_bytes());
            }
            Command::SetOutputState {
                port,
                power,
                mode,
                regulation,
                turn_ratio,
                run_state,
                tacho_limit,
            } => {
                t.push(*port);
                t.extend_from_slice(&power.to_le_bytes());
                t.push(*mode);
                t.push(*regulation);
                t.extend_from_slice(&turn_ratio.to_le_bytes());
                t.push(*run_state);
                t.extend_from_slice(&tacho_limit.to_le_bytes());
            }
            Command::GetOutputState { port } => t.push(*port),
            Command::ResetMotorPosition { port, relative } => {
                t.push(*port);
                t.push(u8::from(*relative));
            }
            Command::ReadIoMap {
                module,
                offset,
                count,
            } => {
                t.extend_from_slice(&module.to_le_bytes());
                t.extend_from_slice(&offset.to_le_bytes());
                t.extend_from_slice(&count.to_le_bytes());
            }
            Command::WriteIoMap {
                module,
                offset,
                data,
            } => {
                let len = 10 + data.len();
                let count = match u16::try_from(data.len()) {
                    Ok(count) if len <= MAX_TELEGRAM => count,
                    _ => return Err(CodecError::TooLong(len)),
                };
                t.extend_from_slice(&module.to_le_bytes());
                t.extend_from_slice(&offset.to_le_bytes());
                t.extend_from_slice(&count.to_le_bytes());
                t.extend_from_slice(data);
            }
        }
        Ok(t)
    }

    /// Server side: parse a request telegram → (command, reply wanted). Unknown opcode →
    /// [`CodecError::UnknownOpcode`] (the brick answers status 0xBE), wrong length →
    /// [`CodecError::Length`]; a reply or other type byte → [`CodecError::WrongType`].
    /// Lengths are exact: trailing bytes are an error.
    pub fn decode(bytes: &[u8]) -> Result<(Command, bool), CodecError> {
        let &ty = bytes.first().ok_or(CodecError::Empty)?;
        if bytes.len() > MAX_TELEGRAM {
            return Err(CodecError::TooLong(bytes.len()));
        }
        let (system, reply) = match ty {
            telegram::DIRECT => (false, true),
            telegram::DIRECT_NO_REPLY => (false, false),
            telegram::SYSTEM => (true, true),
            telegram::SYSTEM_NO_REPLY => (true, false),
            other => return Err(CodecError::WrongType(other)),
        };
        let &op = bytes.get(1).ok_or(CodecError::Length {
            what: "request",
            expected: 2,
            got: bytes.len(),
        })?;
        let req = |what, expected| Reader::exact(bytes, 2, what, expected);
        let cmd = match (system, op) {
            (false, opcode::STOP_PROGRAM) => {
                req("STOPPROGRAM request", 2)?;
                Command::StopProgram
            }
            (false, opcode::PLAY_TONE) => {
                let mut r = req("PLAYTONE request", 6)?;
                Command::PlayTone {
                    freq_hz: r.u16()?,
                    duration_ms: r.u16()?,
                }
            }
            (false, opcode::SET_OUTPUT_STATE) => {
                let mut r = req("SETOUTPUTSTATE request", 12)?;
                Command::SetOutputState {
                    port: r.u8()?,
                    power: r.i8()?,
                    mode: r.u8()?,
                    regulation: r.u8()?,
                    turn_ratio: r.i8()?,
                    run_state: r.u8()?,
                    tacho_limit: r.u32()?,
                }
            }
            (false, opcode::GET_OUTPUT_STATE) => {
                let mut r = req("GETOUTPUTSTATE request", 3)?;
                Command::GetOutputState { port: r.u8()? }
            }
            (false, opcode::RESET_MOTOR_POSITION) => {
                let mut r = req("RESETMOTORPOSITION request", 4)?;
                Command::ResetMotorPosition {
                    port: r.u8()?,
                    relative: r.u8()? != 0,
                }
            }
            (false, opcode::GET_BATTERY_LEVEL) => {
                req("GETBATTERYLEVEL request", 2)?;
                Command::GetBatteryLevel
            }
            (false, opcode::KEEP_ALIVE) => {
                req("KEEPALIVE request", 2)?;
                Command::KeepAlive
            }
            (true, opcode::READ_IO_MAP) => {
                let mut r = req("READ IO MAP request", 10)?;
                Command::ReadIoMap {
                    module: r.u32()?,
                    offset: r.u16()?,
                    count: r.u16()?,
                }
            }
            (true, opcode::WRITE_IO_MAP) => write_io_map_request(bytes)?,
            (true, opcode::GET_FIRMWARE_VERSION) => {
                req("GETFIRMWAREVERSION request", 2)?;
                Command::GetFirmwareVersion
            }
            (true, opcode::GET_DEVICE_INFO) => {
                req("GETDEVICEINFO request", 2)?;
                Command::GetDeviceInfo
            }
            (_, op) => return Err(CodecError::UnknownOpcode(op)),
        };
        Ok((cmd, reply))
    }
}

/// A WRITE IO MAP request: the module, the offset, the count of bytes, then that many
/// bytes.
fn write_io_map_request(bytes: &[u8]) -> Result<Command, CodecError> {
    const WHAT: &str = "WRITE IO MAP request";
    let short = CodecError::Length {
        what: WHAT,
        expected: 10,
        got: bytes.len(),
    };
    let (head, _) = bytes.split_at_checked(10).ok_or(short)?;
    let mut h = Reader::exact(head, 2, WHAT, 10)?;
    let (module, offset, count) = (h.u32()?, h.u16()?, h.u16()?);
    let r = Reader::exact(bytes, 2, WHAT, 10 + usize::from(count))?;
    let data = r.rest().get(8..).unwrap_or_default().to_vec();
    Ok(Command::WriteIoMap {
        module,
        offset,
        data,
    })
}

/// What GETOUTPUTSTATE answers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputState {
    pub port: u8,
    pub power: i8,
    pub mode: u8,
    pub regulation: u8,
    pub turn_ratio: i8,
    pub run_state: u8,
    pub tacho_limit: u32,
    pub tacho_count: i32,
    pub block_tacho_count: i32,
    pub rotation_count: i32,
}

/// What GETDEVICEINFO answers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviceInfo {
    /// The brick's name (at most 14 bytes go on the wire, then a NUL).
    pub name: String,
    pub bt_address: [u8; 6],
    pub signal_strength: u32,
    /// Free user flash, bytes.
    pub free_flash: u32,
}

/// A successful reply's payload, one variant per kind of command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    /// Status-only replies (stop program, tone, set output, reset position).
    Ok,
    OutputState(OutputState),
    Battery {
        millivolts: u16,
    },
    KeepAlive {
        sleep_ms: u32,
    },
    IoMapRead {
        module: u32,
        data: Vec<u8>,
    },
    IoMapWritten {
        module: u32,
        written: u16,
    },
    /// (major, minor) each.
    FirmwareVersion {
        protocol: (u8, u8),
        firmware: (u8, u8),
    },
    DeviceInfo(DeviceInfo),
}

/// Client side: decode the reply to `cmd`: checks length, type byte 0x02, opcode, status
/// (non-zero → [`CodecError::Status`] with the named status, whatever follows it), then
/// the payload layout (exact length). Fields are not compared with the request (the
/// port of GETOUTPUTSTATE, the module of an IO map reply are returned as the brick sent
/// them; a READ IO MAP reply may carry fewer bytes than asked for).
pub fn decode_reply(cmd: &Command, bytes: &[u8]) -> Result<Reply, CodecError> {
    check_reply_head(cmd, bytes)?;
    decode_reply_payload(cmd, bytes)
}

/// A reply's first three bytes: a reply telegram, to `cmd`'s opcode, of status 0 (else
/// the status, named).
fn check_reply_head(cmd: &Command, bytes: &[u8]) -> Result<(), CodecError> {
    let &ty = bytes.first().ok_or(CodecError::Empty)?;
    if bytes.len() > MAX_TELEGRAM {
        return Err(CodecError::TooLong(bytes.len()));
    }
    if ty != telegram::REPLY {
        return Err(CodecError::WrongType(ty));
    }
    if let Some(&op) = bytes.get(1)
        && op != cmd.opcode()
    {
        return Err(CodecError::WrongOpcode {
            expected: cmd.opcode(),
            got: op,
        });
    }
    let &status = bytes.get(2).ok_or(CodecError::Length {
        what: "reply",
        expected: 3,
        got: bytes.len(),
    })?;
    match Status::from_code(status) {
        Some(status) => Err(CodecError::Status(status)),
        None => Ok(()),
    }
}

/// The payload of a successful reply to `cmd` (its head checked), of exactly the length
/// the command's reply has.
fn decode_reply_payload(cmd: &Command, bytes: &[u8]) -> Result<Reply, CodecError> {
    let rep = |what, expected| Reader::exact(bytes, 3, what, expected);
    Ok(match cmd {
        Command::StopProgram => {
            rep("STOPPROGRAM reply", 3)?;
            Reply::Ok
        }
        Command::PlayTone { .. } => {
            rep("PLAYTONE reply", 3)?;
            Reply::Ok
        }
        Command::SetOutputState { .. } => {
            rep("SETOUTPUTSTATE reply", 3)?;
            Reply::Ok
        }
        Command::ResetMotorPosition { .. } => {
            rep("RESETMOTORPOSITION reply", 3)?;
            Reply::Ok
        }
        Command::GetOutputState { .. } => {
            let mut r = rep("GETOUTPUTSTATE reply", 25)?;
            Reply::OutputState(OutputState {
                port: r.u8()?,
                power: r.i8()?,
                mode: r.u8()?,
                regulation: r.u8()?,
                turn_ratio: r.i8()?,
                run_state: r.u8()?,
                tacho_limit: r.u32()?,
                tacho_count: r.i32()?,
                block_tacho_count: r.i32()?,
                rotation_count: r.i32()?,
            })
        }
        Command::GetBatteryLevel => {
            let mut r = rep("GETBATTERYLEVEL reply", 5)?;
            Reply::Battery {
                millivolts: r.u16()?,
            }
        }
        Command::KeepAlive => {
            let mut r = rep("KEEPALIVE reply", 7)?;
            Reply::KeepAlive { sleep_ms: r.u32()? }
        }
        Command::ReadIoMap { .. } => read_io_map_reply(bytes)?,
        Command::WriteIoMap { .. } => {
            let mut r = rep("WRITE IO MAP reply", 9)?;
            Reply::IoMapWritten {
                module: r.u32()?,
                written: r.u16()?,
            }
        }
        Command::GetFirmwareVersion => {
            let mut r = rep("GETFIRMWAREVERSION reply", 7)?;
            let (pmin, pmaj, fmin, fmaj) = (r.u8()?, r.u8()?, r.u8()?, r.u8()?);
            Reply::FirmwareVersion {
                protocol: (pmaj, pmin),
                firmware: (fmaj, fmin),
            }
        }
        Command::GetDeviceInfo => device_info_reply(bytes)?,
    })
}

/// A READ IO MAP reply: the module, the count of bytes read, then that many bytes.
fn read_io_map_reply(bytes: &[u8]) -> Result<Reply, CodecError> {
    const WHAT: &str = "READ IO MAP reply";
    let short = CodecError::Length {
        what: WHAT,
        expected: 9,
        got: bytes.len(),
    };
    let (head, _) = bytes.split_at_checked(9).ok_or(short)?;
    let mut h = Reader::exact(head, 3, WHAT, 9)?;
    let (module, count) = (h.u32()?, h.u16()?);
    let r = Reader::exact(bytes, 3, WHAT, 9 + usize::from(count))?;
    let data = r.rest().get(6..).unwrap_or_default().to_vec();
    Ok(Reply::IoMapRead { module, data })
}

/// A GETDEVICEINFO reply: the name (15 bytes, NUL-padded), the Bluetooth address (6 of
/// 7 bytes), the signal strength and the free flash.
fn device_info_reply(bytes: &[u8]) -> Result<Reply, CodecError> {
    let mut r = Reader::exact(bytes, 3, "GETDEVICEINFO reply", 33)?;
    let name: [u8; 15] = r.chunk()?;
    let bt: [u8; 7] = r.chunk()?;
    let (used, _) = bt.split_first_chunk::<6>().ok_or(CodecError::Length {
        what: "GETDEVICEINFO reply",
        expected: 33,
        got: bytes.len(),
    })?;
    let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
    let name = String::from_utf8_lossy(name.get(..end).unwrap_or_default()).into_owned();
    Ok(Reply::DeviceInfo(DeviceInfo {
        name,
        bt_address: *used,
        signal_strength: r.u32()?,
        free_flash: r.u32()?,
    }))
}

/// The payload bytes (after the status byte) of a successful reply.
fn reply_payload(reply: &Reply) -> Vec<u8> {
    let mut p = Vec::with_capacity(32);
    match reply {
        Reply::Ok => {}
        Reply::OutputState(s) => {
            p.push(s.port);
            p.extend_from_slice(&s.power.to_le_bytes());
            p.push(s.mode);
            p.push(s.regulation);
            p.extend_from_slice(&s.turn_ratio.to_le_bytes());
            p.push(s.run_state);
            p.extend_from_slice(&s.tacho_limit.to_le_bytes());
            p.extend_from_slice(&s.tacho_count.to_le_bytes());
            p.extend_from_slice(&s.block_tacho_count.to_le_bytes());
            p.extend_from_slice(&s.rotation_count.to_le_bytes());
        }
        Reply::Battery { millivolts } => p.extend_from_slice(&millivolts.to_le_bytes()),
        Reply::KeepAlive { sleep_ms } => p.extend_from_slice(&sleep_ms.to_le_bytes()),
        Reply::IoMapRead { module, data } => {
            let data = data.get(..MAX_IOMAP_READ).unwrap_or(data);
            p.extend_from_slice(&module.to_le_bytes());
            // At most MAX_IOMAP_READ (55) bytes, so the count fits.
            p.extend_from_slice(&(data.len() as u16).to_le_bytes());
            p.extend_from_slice(data);
        }
        Reply::IoMapWritten { module, written } => {
            p.extend_from_slice(&module.to_le_bytes());
            p.extend_from_slice(&written.to_le_bytes());
        }
        Reply::FirmwareVersion { protocol, firmware } => {
            p.extend_from_slice(&[protocol.1, protocol.0, firmware.1, firmware.0]);
        }
        Reply::DeviceInfo(d) => {
            let mut name = [0u8; 15];
            let mut end = d.name.len().min(14);
            while !d.name.is_char_boundary(end) {
                end -= 1;
            }
            for (slot, b) in name.iter_mut().zip(d.name.bytes().take(end)) {
                *slot = b;
            }
            p.extend_from_slice(&name);
            p.extend_from_slice(&d.bt_address);
            p.push(0);
            p.extend_from_slice(&d.signal_strength.to_le_bytes());
            p.extend_from_slice(&d.free_flash.to_le_bytes());
        }
    }
    p
}

/// Server side: the reply telegram to `cmd` (opcode from the command), with `status` 0
/// and the payload, or a non-zero status and no payload. The payload is the `Reply`'s as
/// given: the caller pairs each command with its kind of reply. A READ IO MAP reply
/// carries at most [`MAX_IOMAP_READ`] data bytes (more are cut off, and the count says
/// so, as the firmware caps it); a device name is cut to 14 bytes and NUL-padded.
pub fn encode_reply(cmd: &Command, reply: Result<&Reply, Status>) -> Vec<u8> {
    match reply {
        Ok(reply) => {
            let payload = reply_payload(reply);
            let mut t = Vec::with_capacity(3 + payload.len());
            t.extend_from_slice(&[telegram::REPLY, cmd.opcode(), 0]);
            t.extend_from_slice(&payload);
            t
        }
        Err(status) => encode_status(cmd.opcode(), status),
    }
}

/// Server side when the request could not even be parsed: [0x02, opcode, status].
pub fn encode_status(opcode: u8, status: Status) -> Vec<u8> {
    vec![telegram::REPLY, opcode, status.code()]
}

/// Server side: the reply a brick sends to `request` that [`Command::decode`] refused
/// with `err` (`[0x02, opcode, err.status()]`), or `None` when no reply is due: the
/// request asked for none (type 0x80 / 0x81), is not a request at all, or has no opcode.
pub fn error_reply(request: &[u8], err: &CodecError) -> Option<Vec<u8>> {
    match request {
        [telegram::DIRECT | telegram::SYSTEM, op, ..] => Some(encode_status(*op, err.status())),
        _ => None,
    }
}

/// The firmware's status codes (the reference table), each with its name for messages.
/// [`Status::from_code`] gives the canonical variant of a code: a named variant where
/// there is one, `System` for 0x81..=0x93, `Other` for anything else.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// 0x20
    PendingI2c,
    /// 0x40
    MailboxEmpty,
    /// 0xBD
    RequestFailed,
    /// 0xBE
    UnknownOpcode,
    /// 0xBF
    InsanePacket,
    /// 0xC0
    OutOfRange,
    /// 0xDD
    BusError,
    /// 0xDE
    CommBufferFull,
    /// 0xDF
    ChannelInvalid,
    /// 0xE0
    ChannelBusy,
    /// 0xEC
    NoActiveProgram,
    /// 0xED
    IllegalSize,
    /// 0xEE
    IllegalMailbox,
    /// 0xEF
    InvalidField,
    /// 0xF0
    BadIo,
    /// 0xFB
    OutOfMemory,
    /// 0xFF
    BadArguments,
    /// The system-command codes 0x81..=0x93 (file system, module lookup).
    System(u8),
    /// Any other non-zero code.
    Other(u8),
}

impl Status {
    /// The status byte.
    pub fn code(self) -> u8 {
        match self {
            Status::PendingI2c => 0x20,
            Status::MailboxEmpty => 0x40,
            Status::RequestFailed => 0xBD,
            Status::UnknownOpcode => 0xBE,
            Status::InsanePacket => 0xBF,
            Status::OutOfRange => 0xC0,
            Status::BusError => 0xDD,
            Status::CommBufferFull => 0xDE,
            Status::ChannelInvalid => 0xDF,
            Status::ChannelBusy => 0xE0,
            Status::NoActiveProgram => 0xEC,
            Status::IllegalSize => 0xED,
            Status::IllegalMailbox => 0xEE,
            Status::InvalidField => 0xEF,
            Status::BadIo => 0xF0,
            Status::OutOfMemory => 0xFB,
            Status::BadArguments => 0xFF,
            Status::System(c) | Status::Other(c) => c,
        }
    }

    /// The status of a status byte; `None` for 0 (success).
    pub fn from_code(c: u8) -> Option<Status> {
        Some(match c {
            0x00 => return None,
            0x20 => Status::PendingI2c,
            0x40 => Status::MailboxEmpty,
            0xBD => Status::RequestFailed,
            0xBE => Status::UnknownOpcode,
            0xBF => Status::InsanePacket,
            0xC0 => Status::OutOfRange,
            0xDD => Status::BusError,
            0xDE => Status::CommBufferFull,
            0xDF => Status::ChannelInvalid,
            0xE0 => Status::ChannelBusy,
            0xEC => Status::NoActiveProgram,
            0xED => Status::IllegalSize,
            0xEE => Status::IllegalMailbox,
            0xEF => Status::InvalidField,
            0xF0 => Status::BadIo,
            0xFB => Status::OutOfMemory,
            0xFF => Status::BadArguments,
            0x81..=0x93 => Status::System(c),
            c => Status::Other(c),
        })
    }

    /// The name for messages, with the code, e.g. "value out of range (0xC0)". Named by
    /// code, so `Other(0xC0)` reads like `OutOfRange`; codes without a name read
    /// "unknown status (0x..)".
    pub fn name(self) -> &'static str {
        match self.code() {
            0x00 => "success (0x00)",
            0x20 => "pending I2C transaction (0x20)",
            0x40 => "mailbox empty (0x40)",
            0x81 => "no more handles (0x81)",
            0x82 => "no space (0x82)",
            0x83 => "no more files (0x83)",
            0x84 => "end of file expected (0x84)",
            0x85 => "end of file (0x85)",
            0x86 => "not a linear file (0x86)",
            0x87 => "file not found (0x87)",
            0x88 => "handle already closed (0x88)",
            0x89 => "no linear space (0x89)",
            0x8A => "undefined error (0x8A)",
            0x8B => "file is busy (0x8B)",
            0x8C => "no write buffers (0x8C)",
            0x8D => "append not possible (0x8D)",
            0x8E => "file is full (0x8E)",
            0x8F => "file exists (0x8F)",
            0x90 => "module not found (0x90)",
            0x91 => "out of boundary (0x91)",
            0x92 => "illegal file name (0x92)",
            0x93 => "illegal handle (0x93)",
            0xBD => "request failed (0xBD)",
            0xBE => "unknown command opcode (0xBE)",
            0xBF => "insane packet (0xBF)",
            0xC0 => "value out of range (0xC0)",
            0xDD => "communication bus error (0xDD)",
            0xDE => "communication buffer full (0xDE)",
            0xDF => "channel invalid (0xDF)",
            0xE0 => "channel busy (0xE0)",
            0xEC => "no active program (0xEC)",
            0xED => "illegal size (0xED)",
            0xEE => "illegal mailbox (0xEE)",
            0xEF => "invalid field (0xEF)",
            0xF0 => "bad input/output (0xF0)",
            0xFB => "out of memory (0xFB)",
            0xFF => "bad arguments (0xFF)",
            c => UNKNOWN_NAMES
                .get(usize::from(c))
                .and_then(|b| std::str::from_utf8(b).ok())
                .unwrap_or("unknown status"),
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// "unknown status (0xNN)" for every code, so that [`Status::name`] stays `&'static`.
static UNKNOWN_NAMES: [[u8; 21]; 256] = unknown_names();

const fn unknown_names() -> [[u8; 21]; 256] {
    const PREFIX: &[u8; 18] = b"unknown status (0x";
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    let mut out = [[0u8; 21]; 256];
    let mut c = 0;
    while c < 256 {
        let mut i = 0;
        while i < PREFIX.len() {
            out[c][i] = PREFIX[i];
            i += 1;
        }
        out[c][18] = HEX[c >> 4];
        out[c][19] = HEX[c & 0xF];
        out[c][20] = b')';
        c += 1;
    }
    out
}

/// What can be wrong with a telegram, or what the brick answered instead of success.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// The brick answered with a non-zero status.
    #[error("brick answered: {0}")]
    Status(Status),
    /// The telegram is shorter or longer than its layout.
    #[error("{what}: expected {expected} bytes, got {got}")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// The type byte is not one expected here (a reply where a request belongs, or the
    /// other way round, or garbage).
    #[error("unexpected telegram type 0x{0:02X}")]
    WrongType(u8),
    /// A reply, but to another command.
    #[error("reply to opcode 0x{got:02X} where the reply to 0x{expected:02X} was expected")]
    WrongOpcode { expected: u8, got: u8 },
    /// A request with an opcode this codec does not know.
    #[error("unknown opcode 0x{0:02X}")]
    UnknownOpcode(u8),
    /// A telegram over 64 bytes.
    #[error("telegram of {0} bytes is longer than the 64-byte maximum")]
    TooLong(usize),
    /// No bytes at all.
    #[error("empty telegram")]
    Empty,
    /// A Bluetooth length prefix of 0 or over 64: garbage on the line (the deframer has
    /// dropped its buffer).
    #[error("Bluetooth length prefix {0} is outside 1..=64 (garbage on the line?)")]
    FrameLength(u16),
}

impl CodecError {
    /// The status a brick answers to a request that failed to decode with this error:
    /// 0xBE for an unknown opcode, the status itself for `Status`, 0xBF (insane packet)
    /// for any malformed telegram.
    pub fn status(&self) -> Status {
        match self {
            CodecError::Status(s) => *s,
            CodecError::UnknownOpcode(_) => Status::UnknownOpcode,
            CodecError::Length { .. }
            | CodecError::WrongType(_)
            | CodecError::WrongOpcode { .. }
            | CodecError::TooLong(_)
            | CodecError::Empty
            | CodecError::FrameLength(_) => Status::InsanePacket,
        }
    }
}

/// Bluetooth framing: the 2-byte little-endian length prefix.
pub fn bt_frame(telegram: &[u8]) -> Vec<u8> {
    let len = u16::try_from(telegram.len()).unwrap_or(u16::MAX);
    let mut framed = Vec::with_capacity(2 + telegram.len());
    framed.extend_from_slice(&len.to_le_bytes());
    framed.extend_from_slice(telegram);
    framed
}

/// Accumulates bytes from a serial stream and yields complete telegrams (handles partial
/// reads and several telegrams in one read). A declared length of 0 or > 64 is an error
/// (garbage on the line), after which the deframer resynchronises by dropping its buffer.
#[derive(Debug, Default)]
pub struct BtDeframer {
    buf: Vec<u8>,
}

impl BtDeframer {
    /// Append bytes read from the line.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete telegram (prefix removed), `None` until one has fully arrived.
    pub fn next_telegram(&mut self) -> Result<Option<Vec<u8>>, CodecError> {
        let Some(&prefix) = self.buf.first_chunk::<2>() else {
            return Ok(None);
        };
        let len = u16::from_le_bytes(prefix);
        if len == 0 || usize::from(len) > MAX_TELEGRAM {
            self.buf.clear();
            return Err(CodecError::FrameLength(len));
        }
        let end = 2 + usize::from(len);
        if self.buf.len() < end {
            return Ok(None);
        }
        let telegram = self.buf.get(2..end).unwrap_or_default().to_vec();
        self.buf.drain(..end);
        Ok(Some(telegram))
    }

    /// How many bytes wait for the rest of their telegram.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }
}

/// Motor p's block (32 bytes) of the output module's IO map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MotorBlock {
    pub tacho_count: i32,
    pub block_tacho_count: i32,
    pub rotation_count: i32,
    pub tacho_limit: u32,
    pub flags: u8,
    pub mode: u8,
    /// Set-point power.
    pub speed: i8,
    /// The PWM duty the firmware really applies.
    pub actual_speed: i8,
    pub reg_p: u8,
    pub reg_i: u8,
    pub reg_d: u8,
    pub run_state: u8,
    pub reg_mode: u8,
    pub overloaded: bool,
    pub sync_turn: i8,
}

impl MotorBlock {
    /// Decode a block from exactly 32 bytes (e.g. a READ IO MAP of offset 32*p, count 32).
    /// MotorRPM (unused by the firmware) and the padding are ignored.
    pub fn decode(bytes: &[u8]) -> Result<MotorBlock, CodecError> {
        let mut r = Reader::exact(bytes, 0, "motor block", usize::from(iomap::BLOCK_LEN))?;
        let tacho_count = r.i32()?;
        let block_tacho_count = r.i32()?;
        let rotation_count = r.i32()?;
        let tacho_limit = r.u32()?;
        let _motor_rpm = r.chunk::<2>()?;
        Ok(MotorBlock {
            tacho_count,
            block_tacho_count,
            rotation_count,
            tacho_limit,
            flags: r.u8()?,
            mode: r.u8()?,
            speed: r.i8()?,
            actual_speed: r.i8()?,
            reg_p: r.u8()?,
            reg_i: r.u8()?,
            reg_d: r.u8()?,
            run_state: r.u8()?,
            reg_mode: r.u8()?,
            overloaded: r.u8()? != 0,
            sync_turn: r.i8()?,
        })
    }

    /// The 32 bytes of the block (MotorRPM and padding 0, Overloaded 0 or 1).
    pub fn encode(&self) -> [u8; 32] {
        let mut b = [0u8; 32];
        let fields: [(u16, &[u8]); 15] = [
            (iomap::TACHO_COUNT, &self.tacho_count.to_le_bytes()),
            (
                iomap::BLOCK_TACHO_COUNT,
                &self.block_tacho_count.to_le_bytes(),
            ),
            (iomap::ROTATION_COUNT, &self.rotation_count.to_le_bytes()),
            (iomap::TACHO_LIMIT, &self.tacho_limit.to_le_bytes()),
            (iomap::FLAGS, &[self.flags]),
            (iomap::MODE, &[self.mode]),
            (iomap::SPEED, &self.speed.to_le_bytes()),
            (iomap::ACTUAL_SPEED, &self.actual_speed.to_le_bytes()),
            (iomap::REG_P, &[self.reg_p]),
            (iomap::REG_I, &[self.reg_i]),
            (iomap::REG_D, &[self.reg_d]),
            (iomap::RUN_STATE, &[self.run_state]),
            (iomap::REG_MODE, &[self.reg_mode]),
            (iomap::OVERLOADED, &[u8::from(self.overloaded)]),
            (iomap::SYNC_TURN, &self.sync_turn.to_le_bytes()),
        ];
        for (at, bytes) in fields {
            let at = usize::from(at);
            if let Some(dst) = b.get_mut(at..at + bytes.len()) {
                dst.copy_from_slice(bytes);
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SET_A_75: Command = Command::SetOutputState {
        port: 0,
        power: 75,
        mode: 0x03,
        regulation: 0,
        turn_ratio: 0,
        run_state: 0x20,
        tacho_limit: 0,
    };

    // ---- requests, byte for byte ----

    #[test]
    fn set_output_state_bytes() {
        let bytes = vec![0x00, 0x04, 0x00, 0x4B, 0x03, 0x00, 0x00, 0x20, 0, 0, 0, 0];
        assert_eq!(SET_A_75.encode(true).unwrap(), bytes);
        assert_eq!(Command::decode(&bytes).unwrap(), (SET_A_75, true));

        let cmd = Command::SetOutputState {
            port: 2,
            power: -75,
            mode: 0x07,
            regulation: 1,
            turn_ratio: -50,
            run_state: 0x20,
            tacho_limit: 360,
        };
        let bytes = vec![
            0x80, 0x04, 0x02, 0xB5, 0x07, 0x01, 0xCE, 0x20, 0x68, 0x01, 0, 0,
        ];
        assert_eq!(cmd.encode(false).unwrap(), bytes);
        assert_eq!(Command::decode(&bytes).unwrap(), (cmd, false));
    }

    #[test]
    fn small_direct_requests_bytes() {
        let cases: Vec<(Command, Vec<u8>)> = vec![
            (Command::StopProgram, vec![0x00, 0x01]),
            (
                Command::PlayTone {
                    freq_hz: 440,
                    duration_ms: 500,
                },
                vec![0x00, 0x03, 0xB8, 0x01, 0xF4, 0x01],
            ),
            (Command::GetOutputState { port: 1 }, vec![0x00, 0x06, 0x01]),
            (
                Command::ResetMotorPosition {
                    port: 2,
                    relative: true,
                },
                vec![0x00, 0x0A, 0x02, 0x01],
            ),
            (
                Command::ResetMotorPosition {
                    port: 0,
                    relative: false,
                },
                vec![0x00, 0x0A, 0x00, 0x00],
            ),
            (Command::GetBatteryLevel, vec![0x00, 0x0B]),
            (Command::KeepAlive, vec![0x00, 0x0D]),
            (Command::GetFirmwareVersion, vec![0x01, 0x88]),
            (Command::GetDeviceInfo, vec![0x01, 0x9B]),
        ];
        for (cmd, bytes) in cases {
            assert_eq!(cmd.encode(true).unwrap(), bytes, "{}", cmd.name());
            assert_eq!(Command::decode(&bytes).unwrap(), (cmd, true));
        }
        assert_eq!(Command::KeepAlive.encode(false).unwrap(), vec![0x80, 0x0D]);
        assert_eq!(
            Command::GetDeviceInfo.encode(false).unwrap(),
            vec![0x81, 0x9B]
        );
    }

    #[test]
    fn opcode_and_system() {
        assert_eq!(SET_A_75.opcode(), 0x04);
        assert!(!SET_A_75.is_system());
        assert!(!Command::KeepAlive.is_system());
        assert!(Command::GetFirmwareVersion.is_system());
        assert!(Command::GetDeviceInfo.is_system());
        let read = Command::ReadIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 0,
            count: 1,
        };
        assert!(read.is_system());
        assert_eq!(read.opcode(), 0x94);
    }

    #[test]
    fn read_io_map_request_bytes() {
        // Offsets 32..85: motor B's block and C's up to ActualSpeed.
        let cmd = Command::ReadIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 32,
            count: 54,
        };
        let bytes = vec![0x01, 0x94, 0x01, 0x00, 0x02, 0x00, 0x20, 0x00, 0x36, 0x00];
        assert_eq!(cmd.encode(true).unwrap(), bytes);
        assert_eq!(Command::decode(&bytes).unwrap(), (cmd, true));
    }

    #[test]
    fn write_io_map_pid_values_bytes() {
        // Motor B: Flags = UPDATE_PID_VALUES, Mode, Speed, ActualSpeed, P, I, D at 50..57.
        let offset = iomap::motor_offset(1) + iomap::FLAGS;
        assert_eq!(offset, 50);
        let cmd = Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset,
            data: vec![iomap::UPDATE_PID_VALUES, 0x07, 50, 0, 96, 32, 32],
        };
        let bytes = vec![
            0x01, 0x95, 0x01, 0x00, 0x02, 0x00, 0x32, 0x00, 0x07, 0x00, 0x10, 0x07, 0x32, 0x00,
            0x60, 0x20, 0x20,
        ];
        assert_eq!(cmd.encode(true).unwrap(), bytes);
        assert_eq!(Command::decode(&bytes).unwrap(), (cmd.clone(), true));

        let reply = [0x02, 0x95, 0x00, 0x01, 0x00, 0x02, 0x00, 0x07, 0x00];
        assert_eq!(
            decode_reply(&cmd, &reply).unwrap(),
            Reply::IoMapWritten {
                module: OUTPUT_MODULE_ID,
                written: 7
            }
        );
    }

    #[test]
    fn write_io_map_too_long() {
        let cmd = |n| Command::WriteIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 0,
            data: vec![0; n],
        };
        assert_eq!(cmd(MAX_IOMAP_WRITE).encode(true).unwrap().len(), 64);
        assert_eq!(cmd(55).encode(true), Err(CodecError::TooLong(65)));
        assert_eq!(cmd(70_000).encode(false), Err(CodecError::TooLong(70_010)));
    }

    // ---- replies, byte for byte ----

    #[test]
    fn get_output_state_reply() {
        let bytes = [
            0x02, 0x06, 0x00, // reply, opcode, ok
            0x01, 0x4B, 0x07, 0x01, 0x00, 0x20, // port B, 75, MOTORON|BRAKE|REGULATED, speed
            0x00, 0x00, 0x00, 0x00, // no limit
            0x2E, 0xFB, 0xFF, 0xFF, // TachoCount -1234
            0x64, 0x00, 0x00, 0x00, // BlockTachoCount 100
            0x30, 0xFD, 0xFF, 0xFF, // RotationCount -720
        ];
        assert_eq!(bytes.len(), 25);
        let cmd = Command::GetOutputState { port: 1 };
        let expected = OutputState {
            port: 1,
            power: 75,
            mode: 0x07,
            regulation: 1,
            turn_ratio: 0,
            run_state: 0x20,
            tacho_limit: 0,
            tacho_count: -1234,
            block_tacho_count: 100,
            rotation_count: -720,
        };
        assert_eq!(
            decode_reply(&cmd, &bytes).unwrap(),
            Reply::OutputState(expected.clone())
        );
        assert_eq!(
            encode_reply(&cmd, Ok(&Reply::OutputState(expected))),
            bytes.to_vec()
        );
    }

    #[test]
    fn battery_reply() {
        let bytes = [0x02, 0x0B, 0x00, 0x58, 0x20];
        let r = decode_reply(&Command::GetBatteryLevel, &bytes).unwrap();
        assert_eq!(r, Reply::Battery { millivolts: 8280 });
        assert_eq!(encode_reply(&Command::GetBatteryLevel, Ok(&r)), bytes);
    }

    #[test]
    fn keep_alive_reply() {
        let bytes = [0x02, 0x0D, 0x00, 0xC0, 0x27, 0x09, 0x00];
        let r = decode_reply(&Command::KeepAlive, &bytes).unwrap();
        assert_eq!(r, Reply::KeepAlive { sleep_ms: 600_000 });
        assert_eq!(encode_reply(&Command::KeepAlive, Ok(&r)), bytes);
    }

    #[test]
    fn status_only_replies() {
        for (cmd, op) in [
            (Command::StopProgram, 0x01),
            (
                Command::PlayTone {
                    freq_hz: 1000,
                    duration_ms: 10,
                },
                0x03,
            ),
            (SET_A_75, 0x04),
            (
                Command::ResetMotorPosition {
                    port: 0,
                    relative: false,
                },
                0x0A,
            ),
        ] {
            assert_eq!(decode_reply(&cmd, &[0x02, op, 0x00]).unwrap(), Reply::Ok);
            assert_eq!(encode_reply(&cmd, Ok(&Reply::Ok)), vec![0x02, op, 0x00]);
        }
        assert_eq!(
            decode_reply(&Command::StopProgram, &[0x02, 0x01, 0xEC]),
            Err(CodecError::Status(Status::NoActiveProgram))
        );
    }

    #[test]
    fn read_io_map_reply_b_and_c() {
        let cmd = Command::ReadIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 32,
            count: 54,
        };
        let mut bytes = vec![0x02, 0x94, 0x00, 0x01, 0x00, 0x02, 0x00, 0x36, 0x00];
        // Motor B's block (32 bytes).
        bytes.extend_from_slice(&[0xE8, 0x03, 0x00, 0x00]); // TachoCount 1000
        bytes.extend_from_slice(&[0x0A, 0x00, 0x00, 0x00]); // BlockTachoCount 10
        bytes.extend_from_slice(&[0x18, 0xFC, 0xFF, 0xFF]); // RotationCount -1000
        bytes.extend_from_slice(&[0x00, 0x00, 0x00, 0x00]); // TachoLimit 0
        bytes.extend_from_slice(&[0x00, 0x00]); // MotorRPM
        bytes.extend_from_slice(&[0x00, 0x07, 0x32, 0x2F]); // flags, mode, speed 50, actual 47
        bytes.extend_from_slice(&[0x60, 0x20, 0x20, 0x20, 0x01, 0x01, 0xF6]); // P I D run reg ovl sync -10
        bytes.extend_from_slice(&[0x00, 0x00, 0x00]); // padding
        // Motor C up to ActualSpeed (22 bytes).
        bytes.extend_from_slice(&[0x85, 0xFF, 0xFF, 0xFF]); // TachoCount -123
        bytes.extend_from_slice(&[0; 14]);
        bytes.extend_from_slice(&[0x00, 0x01, 0x9C, 0x9C]); // flags, mode, speed -100, actual -100
        assert_eq!(bytes.len(), 9 + 54);

        let Reply::IoMapRead { module, data } = decode_reply(&cmd, &bytes).unwrap() else {
            panic!("not an IO map read");
        };
        assert_eq!(module, OUTPUT_MODULE_ID);
        assert_eq!(data.len(), 54);
        let b = MotorBlock::decode(&data[..32]).unwrap();
        assert_eq!(
            b,
            MotorBlock {
                tacho_count: 1000,
                block_tacho_count: 10,
                rotation_count: -1000,
                tacho_limit: 0,
                flags: 0,
                mode: 0x07,
                speed: 50,
                actual_speed: 47,
                reg_p: 96,
                reg_i: 32,
                reg_d: 32,
                run_state: 0x20,
                reg_mode: 1,
                overloaded: true,
                sync_turn: -10,
            }
        );
        assert_eq!(b.encode().as_slice(), &data[..32]);
        let c = usize::from(iomap::BLOCK_LEN);
        let at = |f: u16| usize::from(f);
        assert_eq!(iomap::read_i32(&data, at(iomap::TACHO_COUNT)), Ok(1000));
        assert_eq!(iomap::read_i8(&data, at(iomap::ACTUAL_SPEED)), Ok(47));
        assert_eq!(iomap::read_i32(&data, c + at(iomap::TACHO_COUNT)), Ok(-123));
        assert_eq!(iomap::read_i8(&data, c + at(iomap::ACTUAL_SPEED)), Ok(-100));
        assert_eq!(iomap::read_u8(&data, c + at(iomap::MODE)), Ok(1));
        assert_eq!(iomap::read_u32(&data, at(iomap::TACHO_LIMIT)), Ok(0));
        assert_eq!(
            iomap::read_u8(&data, c + at(iomap::REG_P)),
            Err(CodecError::Length {
                what: "IO map field",
                expected: 55,
                got: 54
            })
        );
        assert!(iomap::read_i32(&data, usize::MAX - 1).is_err());
        // A partial block is refused by MotorBlock::decode.
        assert!(matches!(
            MotorBlock::decode(&data[32..]),
            Err(CodecError::Length {
                expected: 32,
                got: 22,
                ..
            })
        ));

        let reply = Reply::IoMapRead { module, data };
        assert_eq!(encode_reply(&cmd, Ok(&reply)), bytes);
    }

    #[test]
    fn read_io_map_reply_lengths() {
        let cmd = Command::ReadIoMap {
            module: OUTPUT_MODULE_ID,
            offset: 0,
            count: 4,
        };
        // Count says 4, only 3 data bytes.
        let short = [
            0x02, 0x94, 0x00, 0x01, 0x00, 0x02, 0x00, 0x04, 0x00, 1, 2, 3,
        ];
        assert_eq!(
            decode_reply(&cmd, &short),
            Err(CodecError::Length {
                what: "READ IO MAP reply",
                expected: 13,
                got: 12
            })
        );
        // Header cut.
        assert_eq!(
            decode_reply(&cmd, &short[..6]),
            Err(CodecError::Length {
                what: "READ IO MAP reply",
                expected: 9,
                got: 6
            })
        );
        // Fewer bytes than asked for but consistent: accepted.
        let capped = [0x02, 0x94, 0x00, 0x01, 0x00, 0x02, 0x00, 0x02, 0x00, 7, 8];
        assert_eq!(
            decode_reply(&cmd, &capped).unwrap(),
            Reply::IoMapRead {
                module: OUTPUT_MODULE_ID,
                data: vec![7, 8]
            }
        );
        // The server caps what it sends at 55 bytes.
        let big = Reply::IoMapRead {
            module: OUTPUT_MODULE_ID,
            data: (0..100).collect(),
        };
        let t = encode_reply(&cmd, Ok(&big));
        assert_eq!(t.len(), MAX_TELEGRAM);
        assert_eq!(&t[7..9], &[55, 0]);
        assert_eq!(
            decode_reply(&cmd, &t).unwrap(),
            Reply::IoMapRead {
                module: OUTPUT_MODULE_ID,
                data: (0..55).collect()
            }
        );
    }

    #[test]
    fn firmware_version_reply() {
        let bytes = [0x02, 0x88, 0x00, 0x7C, 0x01, 0x1D, 0x01];
        let r = decode_reply(&Command::GetFirmwareVersion, &bytes).unwrap();
        assert_eq!(
            r,
            Reply::FirmwareVersion {
                protocol: (1, 124),
                firmware: (1, 29)
            }
        );
        assert_eq!(encode_reply(&Command::GetFirmwareVersion, Ok(&r)), bytes);
    }

    #[test]
    fn device_info_reply() {
        let mut bytes = vec![0x02, 0x9B, 0x00];
        bytes.extend_from_slice(b"NXT-7\0\0\0\0\0\0\0\0\0\0");
        bytes.extend_from_slice(&[0x00, 0x16, 0x53, 0x0A, 0x0B, 0x0C, 0x00]);
        bytes.extend_from_slice(&[0x00, 0x00, 0x00, 0x00]);
        bytes.extend_from_slice(&[0xC8, 0xAF, 0x00, 0x00]);
        assert_eq!(bytes.len(), 33);
        let r = decode_reply(&Command::GetDeviceInfo, &bytes).unwrap();
        let info = DeviceInfo {
            name: "NXT-7".into(),
            bt_address: [0x00, 0x16, 0x53, 0x0A, 0x0B, 0x0C],
            signal_strength: 0,
            free_flash: 45_000,
        };
        assert_eq!(r, Reply::DeviceInfo(info.clone()));
        assert_eq!(encode_reply(&Command::GetDeviceInfo, Ok(&r)), bytes);

        // A name filling all 15 bytes (no NUL) is read whole.
        let mut full = bytes.clone();
        full[3..18].copy_from_slice(b"ABCDEFGHIJKLMNO");
        let Reply::DeviceInfo(d) = decode_reply(&Command::GetDeviceInfo, &full).unwrap() else {
            panic!("not device info");
        };
        assert_eq!(d.name, "ABCDEFGHIJKLMNO");
        // Not UTF-8: replaced, not an error.
        full[3] = 0xFF;
        assert!(decode_reply(&Command::GetDeviceInfo, &full).is_ok());

        // Encoding cuts a long name to 14 bytes at a character boundary, NUL-padded.
        let long = DeviceInfo {
            name: "abcdefghijklm\u{e9}xyz".into(), // é straddles bytes 13..15
            ..info
        };
        let t = encode_reply(&Command::GetDeviceInfo, Ok(&Reply::DeviceInfo(long)));
        assert_eq!(t.len(), 33);
        assert_eq!(&t[3..18], b"abcdefghijklm\0\0");
    }

    // ---- errors ----

    #[test]
    fn every_status_code_named() {
        let named: [(u8, Status, &str); 17] = [
            (0x20, Status::PendingI2c, "pending I2C transaction (0x20)"),
            (0x40, Status::MailboxEmpty, "mailbox empty (0x40)"),
            (0xBD, Status::RequestFailed, "request failed (0xBD)"),
            (0xBE, Status::UnknownOpcode, "unknown command opcode (0xBE)"),
            (0xBF, Status::InsanePacket, "insane packet (0xBF)"),
            (0xC0, Status::OutOfRange, "value out of range (0xC0)"),
            (0xDD, Status::BusError, "communication bus error (0xDD)"),
            (
                0xDE,
                Status::CommBufferFull,
                "communication buffer full (0xDE)",
            ),
            (0xDF, Status::ChannelInvalid, "channel invalid (0xDF)"),
            (0xE0, Status::ChannelBusy, "channel busy (0xE0)"),
            (0xEC, Status::NoActiveProgram, "no active program (0xEC)"),
            (0xED, Status::IllegalSize, "illegal size (0xED)"),
            (0xEE, Status::IllegalMailbox, "illegal mailbox (0xEE)"),
            (0xEF, Status::InvalidField, "invalid field (0xEF)"),
            (0xF0, Status::BadIo, "bad input/output (0xF0)"),
            (0xFB, Status::OutOfMemory, "out of memory (0xFB)"),
            (0xFF, Status::BadArguments, "bad arguments (0xFF)"),
        ];
        for (code, status, name) in named {
            assert_eq!(Status::from_code(code), Some(status));
            assert_eq!(status.code(), code);
            assert_eq!(status.name(), name);
            assert_eq!(status.to_string(), name);
        }
        let system = [
            "no more handles",
            "no space",
            "no more files",
            "end of file expected",
            "end of file",
            "not a linear file",
            "file not found",
            "handle already closed",
            "no linear space",
            "undefined error",
            "file is busy",
            "no write buffers",
            "append not possible",
            "file is full",
            "file exists",
            "module not found",
            "out of boundary",
            "illegal file name",
            "illegal handle",
        ];
        for (code, name) in (0x81u8..=0x93).zip(system) {
            let s = Status::from_code(code).unwrap();
            assert_eq!(s, Status::System(code));
            assert_eq!(s.code(), code);
            assert_eq!(s.name(), format!("{name} (0x{code:02X})"));
        }
        assert_eq!(Status::from_code(0), None);
        assert_eq!(Status::from_code(0x42), Some(Status::Other(0x42)));
        assert_eq!(Status::Other(0x42).name(), "unknown status (0x42)");
        assert_eq!(Status::Other(0x0A).name(), "unknown status (0x0A)");
        // Every code round-trips and has a name carrying its hex code.
        for code in 1..=255u8 {
            let s = Status::from_code(code).unwrap();
            assert_eq!(s.code(), code);
            assert!(
                s.name().ends_with(&format!("(0x{code:02X})")),
                "{}",
                s.name()
            );
        }
    }

    #[test]
    fn reply_errors_are_typed_and_named() {
        let cmd = Command::GetBatteryLevel;
        // Truncated.
        let e = decode_reply(&cmd, &[0x02, 0x0B, 0x00, 0x58]).unwrap_err();
        assert_eq!(
            e,
            CodecError::Length {
                what: "GETBATTERYLEVEL reply",
                expected: 5,
                got: 4
            }
        );
        assert_eq!(
            e.to_string(),
            "GETBATTERYLEVEL reply: expected 5 bytes, got 4"
        );
        assert_eq!(
            decode_reply(&cmd, &[0x02, 0x0B]),
            Err(CodecError::Length {
                what: "reply",
                expected: 3,
                got: 2
            })
        );
        assert_eq!(decode_reply(&cmd, &[]), Err(CodecError::Empty));
        // Trailing bytes.
        assert!(matches!(
            decode_reply(&cmd, &[0x02, 0x0B, 0x00, 0x58, 0x20, 0x00]),
            Err(CodecError::Length {
                expected: 5,
                got: 6,
                ..
            })
        ));
        // Wrong type.
        let e = decode_reply(&cmd, &[0x00, 0x0B, 0x00, 0x58, 0x20]).unwrap_err();
        assert_eq!(e, CodecError::WrongType(0x00));
        assert_eq!(e.to_string(), "unexpected telegram type 0x00");
        // Wrong opcode.
        let e = decode_reply(&cmd, &[0x02, 0x0D, 0x00, 0, 0, 0, 0]).unwrap_err();
        assert_eq!(
            e,
            CodecError::WrongOpcode {
                expected: 0x0B,
                got: 0x0D
            }
        );
        assert!(e.to_string().contains("0x0D") && e.to_string().contains("0x0B"));
        // Status 0xC0, payload missing as the brick sends it.
        let e =
            decode_reply(&Command::GetOutputState { port: 7 }, &[0x02, 0x06, 0xC0]).unwrap_err();
        assert_eq!(e, CodecError::Status(Status::OutOfRange));
        assert_eq!(e.to_string(), "brick answered: value out of range (0xC0)");
        // A non-zero status wins over whatever payload follows.
        let mut padded = vec![0x02, 0x06, 0xC0];
        padded.extend_from_slice(&[0; 22]);
        assert_eq!(
            decode_reply(&Command::GetOutputState { port: 7 }, &padded),
            Err(CodecError::Status(Status::OutOfRange))
        );
        let e = decode_reply(&Command::GetDeviceInfo, &[0x02, 0x9B, 0x90]).unwrap_err();
        assert_eq!(e.to_string(), "brick answered: module not found (0x90)");
        // Over 64 bytes.
        assert_eq!(
            decode_reply(&cmd, &[0x02; 65]),
            Err(CodecError::TooLong(65))
        );
        assert!(CodecError::TooLong(65).to_string().contains("65"));
        assert!(
            CodecError::FrameLength(0xFFFF)
                .to_string()
                .contains("65535")
        );
    }

    #[test]
    fn request_errors_are_typed() {
        assert_eq!(Command::decode(&[]), Err(CodecError::Empty));
        assert_eq!(
            Command::decode(&[0x00]),
            Err(CodecError::Length {
                what: "request",
                expected: 2,
                got: 1
            })
        );
        assert_eq!(
            Command::decode(&[0x02, 0x0B, 0x00]),
            Err(CodecError::WrongType(0x02))
        );
        // STARTPROGRAM is not known; a direct opcode under a system type is not either.
        assert_eq!(
            Command::decode(&[0x00, 0x02]),
            Err(CodecError::UnknownOpcode(0x02))
        );
        assert_eq!(
            Command::decode(&[0x01, 0x0B]),
            Err(CodecError::UnknownOpcode(0x0B))
        );
        assert_eq!(
            Command::decode(&[0x00, 0x94, 1, 0, 2, 0, 0, 0, 1, 0]),
            Err(CodecError::UnknownOpcode(0x94))
        );
        assert_eq!(
            Command::decode(&[0x00, 0x04, 0x00, 0x4B, 0x03]),
            Err(CodecError::Length {
                what: "SETOUTPUTSTATE request",
                expected: 12,
                got: 5
            })
        );
        assert!(matches!(
            Command::decode(&[0x00, 0x0B, 0x00]),
            Err(CodecError::Length {
                expected: 2,
                got: 3,
                ..
            })
        ));
        // WRITE IO MAP: header cut, and count disagreeing with the data.
        assert!(matches!(
            Command::decode(&[0x01, 0x95, 1, 0, 2, 0]),
            Err(CodecError::Length {
                expected: 10,
                got: 6,
                ..
            })
        ));
        assert_eq!(
            Command::decode(&[0x01, 0x95, 1, 0, 2, 0, 0, 0, 3, 0, 9, 9]),
            Err(CodecError::Length {
                what: "WRITE IO MAP request",
                expected: 13,
                got: 12
            })
        );
        let mut long = vec![0x01, 0x95, 1, 0, 2, 0, 0, 0, 55, 0];
        long.extend_from_slice(&[0; 55]);
        assert_eq!(Command::decode(&long), Err(CodecError::TooLong(65)));
    }

    #[test]
    fn server_answers_to_bad_requests() {
        let e = Command::decode(&[0x00, 0x02]).unwrap_err();
        assert_eq!(e.status(), Status::UnknownOpcode);
        assert_eq!(error_reply(&[0x00, 0x02], &e), Some(vec![0x02, 0x02, 0xBE]));
        assert_eq!(error_reply(&[0x80, 0x02], &e), None);
        assert_eq!(error_reply(&[0x81, 0x02], &e), None);
        assert_eq!(error_reply(&[0x02, 0x02], &e), None);
        assert_eq!(error_reply(&[0x00], &e), None);
        let bad = [0x01, 0x94, 1, 2];
        let e = Command::decode(&bad).unwrap_err();
        assert_eq!(error_reply(&bad, &e), Some(vec![0x02, 0x94, 0xBF]));
        assert_eq!(
            encode_status(0x06, Status::OutOfRange),
            vec![0x02, 0x06, 0xC0]
        );
        assert_eq!(
            encode_reply(
                &Command::GetOutputState { port: 9 },
                Err(Status::OutOfRange)
            ),
            vec![0x02, 0x06, 0xC0]
        );
        assert_eq!(
            encode_reply(&Command::StopProgram, Err(Status::NoActiveProgram)),
            vec![0x02, 0x01, 0xEC]
        );
    }

    // ---- round trips: server and client agree ----

    fn every_command() -> Vec<Command> {
        vec![
            Command::StopProgram,
            Command::PlayTone {
                freq_hz: 65535,
                duration_ms: 1,
            },
            SET_A_75,
            Command::SetOutputState {
                port: 0xFF,
                power: -100,
                mode: 0,
                regulation: 2,
                turn_ratio: 100,
                run_state: 0x40,
                tacho_limit: u32::MAX,
            },
            Command::GetOutputState { port: 2 },
            Command::ResetMotorPosition {
                port: 1,
                relative: true,
            },
            Command::GetBatteryLevel,
            Command::KeepAlive,
            Command::ReadIoMap {
                module: OUTPUT_MODULE_ID,
                offset: 32,
                count: 54,
            },
            Command::WriteIoMap {
                module: OUTPUT_MODULE_ID,
                offset: 0,
                data: vec![],
            },
            Command::WriteIoMap {
                module: 0xDEAD_BEEF,
                offset: 65535,
                data: (0..54).collect(),
            },
            Command::GetFirmwareVersion,
            Command::GetDeviceInfo,
        ]
    }

    fn reply_for(cmd: &Command) -> Reply {
        match cmd {
            Command::StopProgram
            | Command::PlayTone { .. }
            | Command::SetOutputState { .. }
            | Command::ResetMotorPosition { .. } => Reply::Ok,
            Command::GetOutputState { port } => Reply::OutputState(OutputState {
                port: *port,
                power: -42,
                mode: 0x07,
                regulation: 1,
                turn_ratio: -3,
                run_state: 0x10,
                tacho_limit: 720,
                tacho_count: i32::MIN,
                block_tacho_count: -1,
                rotation_count: i32::MAX,
            }),
            Command::GetBatteryLevel => Reply::Battery { millivolts: 7123 },
            Command::KeepAlive => Reply::KeepAlive { sleep_ms: 0 },
            Command::ReadIoMap { module, count, .. } => Reply::IoMapRead {
                module: *module,
                data: (0..*count as u8).map(|b| b.wrapping_mul(7)).collect(),
            },
            Command::WriteIoMap { module, data, .. } => Reply::IoMapWritten {
                module: *module,
                written: data.len() as u16,
            },
            Command::GetFirmwareVersion => Reply::FirmwareVersion {
                protocol: (1, 124),
                firmware: (1, 31),
            },
            Command::GetDeviceInfo => Reply::DeviceInfo(DeviceInfo {
                name: "scope".into(),
                bt_address: [0x00, 0x16, 0x53, 0xFF, 0x00, 0x01],
                signal_strength: 0x0102_0304,
                free_flash: u32::MAX,
            }),
        }
    }

    #[test]
    fn every_command_round_trips() {
        for cmd in every_command() {
            for reply in [true, false] {
                let t = cmd.encode(reply).unwrap();
                assert!(t.len() <= MAX_TELEGRAM);
                assert_eq!(t[1], cmd.opcode());
                assert_eq!(t[0] & 0x01 == 0x01, cmd.is_system());
                assert_eq!(t[0] & 0x80 == 0, reply);
                assert_eq!(Command::decode(&t).unwrap(), (cmd.clone(), reply));
                // Every strict prefix is refused with a typed error, never a panic.
                for n in 0..t.len() {
                    assert!(Command::decode(&t[..n]).is_err(), "{} {n}", cmd.name());
                }
            }
        }
    }

    #[test]
    fn every_reply_round_trips() {
        for cmd in every_command() {
            let reply = reply_for(&cmd);
            let t = encode_reply(&cmd, Ok(&reply));
            assert!(t.len() <= MAX_TELEGRAM);
            assert_eq!(&t[..3], &[0x02, cmd.opcode(), 0x00]);
            assert_eq!(decode_reply(&cmd, &t).unwrap(), reply, "{}", cmd.name());
            for n in 0..t.len() {
                assert!(decode_reply(&cmd, &t[..n]).is_err(), "{} {n}", cmd.name());
            }
            let t = encode_reply(&cmd, Err(Status::BadArguments));
            assert_eq!(
                decode_reply(&cmd, &t),
                Err(CodecError::Status(Status::BadArguments))
            );
        }
    }

    #[test]
    fn motor_block_round_trip() {
        let b = MotorBlock {
            tacho_count: -1,
            block_tacho_count: 2,
            rotation_count: -3,
            tacho_limit: 4,
            flags: iomap::UPDATE_PID_VALUES | iomap::UPDATE_SPEED,
            mode: 7,
            speed: -100,
            actual_speed: 100,
            reg_p: 96,
            reg_i: 32,
            reg_d: 32,
            run_state: 0x20,
            reg_mode: 2,
            overloaded: false,
            sync_turn: -128,
        };
        let bytes = b.encode();
        assert_eq!(bytes[usize::from(iomap::FLAGS)], 0x12);
        assert_eq!(bytes[usize::from(iomap::SPEED)], 0x9C);
        assert_eq!(bytes[usize::from(iomap::SYNC_TURN)], 0x80);
        assert_eq!(&bytes[16..18], &[0, 0]);
        assert_eq!(MotorBlock::decode(&bytes), Ok(b));
        assert!(MotorBlock::decode(&bytes[..31]).is_err());
        assert!(MotorBlock::decode(&[0; 33]).is_err());
        assert_eq!(iomap::motor_offset(2), 64);
    }

    // ---- Bluetooth framing ----

    #[test]
    fn bt_frame_prefix() {
        assert_eq!(
            bt_frame(&[0x00, 0x06, 0x01]),
            vec![0x03, 0x00, 0x00, 0x06, 0x01]
        );
        assert_eq!(bt_frame(&[]), vec![0x00, 0x00]);
    }

    #[test]
    fn deframer_split_over_three_reads() {
        let framed = bt_frame(&[0x02, 0x0B, 0x00, 0x58, 0x20]);
        let mut d = BtDeframer::default();
        assert_eq!(d.next_telegram(), Ok(None));
        d.push(&framed[..1]);
        assert_eq!(d.next_telegram(), Ok(None));
        d.push(&framed[1..4]);
        assert_eq!(d.next_telegram(), Ok(None));
        d.push(&framed[4..]);
        assert_eq!(
            d.next_telegram(),
            Ok(Some(vec![0x02, 0x0B, 0x00, 0x58, 0x20]))
        );
        assert_eq!(d.next_telegram(), Ok(None));
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn deframer_two_telegrams_in_one_read() {
        let mut bytes = bt_frame(&[0x02, 0x04, 0x00]);
        bytes.extend(bt_frame(&[0x02, 0x0D, 0x00, 0xC0, 0x27, 0x09, 0x00]));
        bytes.extend_from_slice(&[0x03]); // the start of a third
        let mut d = BtDeframer::default();
        d.push(&bytes);
        assert_eq!(d.next_telegram(), Ok(Some(vec![0x02, 0x04, 0x00])));
        assert_eq!(
            d.next_telegram(),
            Ok(Some(vec![0x02, 0x0D, 0x00, 0xC0, 0x27, 0x09, 0x00]))
        );
        assert_eq!(d.next_telegram(), Ok(None));
        assert_eq!(d.buffered(), 1);
    }

    #[test]
    fn deframer_garbage_length_resynchronises() {
        let mut d = BtDeframer::default();
        d.push(&[0xFF, 0xFF, 0x02, 0x0B]);
        assert_eq!(d.next_telegram(), Err(CodecError::FrameLength(0xFFFF)));
        assert_eq!(d.buffered(), 0);
        assert_eq!(d.next_telegram(), Ok(None));
        d.push(&[0x00, 0x00]);
        assert_eq!(d.next_telegram(), Err(CodecError::FrameLength(0)));
        d.push(&[65, 0]);
        assert_eq!(d.next_telegram(), Err(CodecError::FrameLength(65)));
        // After the drop, the next clean frame comes through.
        d.push(&bt_frame(&[0x02, 0x01, 0xEC]));
        assert_eq!(d.next_telegram(), Ok(Some(vec![0x02, 0x01, 0xEC])));
        // The 64-byte maximum is accepted.
        d.push(&bt_frame(&[0x02; 64]));
        assert_eq!(d.next_telegram(), Ok(Some(vec![0x02; 64])));
    }
}
