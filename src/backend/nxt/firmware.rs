//! The stock NXT firmware's output module (v1.29), as a pure state machine: the IO map
//! of module `0x00020001` (the `OUTPUT` blocks of `c_output.iom`) and the per-motor
//! `MOTORDATA` of `d_output.c`, advanced one 1 ms firmware cycle at a time by
//! [`OutputModule::ms`]: `cOutputCtrl` applies the IO map's update flags, `dOutputCtrl`
//! runs each motor's run state and the regulation, `cOutputUpdateIomap` publishes the
//! counters. What comes out each millisecond is what `INSERTSpeed`/`INSERTMode` hand the
//! output stage: a PWM duty and the brake bit ([`Drive`]). No clock, no I/O.
//!
//! # Which firmware
//! LEGO's 1.29 sources as imported in `dlech/nxt-firmware` (commit `495cc1d`, whose
//! `c_loader.iom` says `FIRMWAREVERSION 0x011D`): `c_output.c` (14-11-07), `d_output.c`
//! (3-02-09), `c_cmd.c` (24-06-09). That repository's later community changes are **not**
//! modelled: `REGSTATE_POSITION` (absolute position regulation), `MotorTachoCountTarget`,
//! the `Options`/`MaxSpeed`/`MaxAcceleration` fields and the run-time `RegulationTime`.
//! In 1.29 the regulation period is the constant `REGULATION_TIME` (100: the regulation
//! runs when its counter exceeds 100, every 101 ms), and `cOutputCtrl` applies
//! `UPDATE_TACHO_LIMIT` *before* `UPDATE_MODE` (later versions swapped them; in 1.29 the
//! order makes no difference, as neither reads what the other writes).
//!
//! # Every rule, and where it comes from
//! Each function below names its firmware function. Integer widths are the firmware's
//! (`SBYTE` speeds wrap, `SWORD` ramp increments, `UWORD` ramp counters, `SLONG` counts);
//! an integer division by zero (possible in the ramp functions) gives 0, as the ARM
//! run-time library's `__aeabi_idiv0` does, instead of a panic.
//!
//! # Not modelled
//! - The AVR co-processor's side of the output stage: the PWM frequency (`PwnFreq` is a
//!   plain byte here) and what the brake bit does to the PWM off-phase. LEGO's AVR source
//!   (`Ioctrl/Firmware/Source/d_output.c`, `dOutputUpdate`) writes the duty and the brake
//!   mask separately, so a non-zero duty drives the motor in float mode too; [`Drive`]
//!   reports both, and the physics behind the virtual brick applies the duty as a voltage
//!   either way (it does not tell braking from floating).
//! - The VM (`c_cmd.c`'s bytecode interpreter, `cCmdResetDevices` at program end): no
//!   program ever runs on the virtual brick.
//! - A motor whose encoder never reaches its tacho limit (a blocked wheel) is driven for
//!   ever: the stock firmware has no stall time-out, and neither has this model.

use super::codec::{MotorBlock, iomap};
use crate::backend::sim::FirmwareRegulator;
use crate::backend::{Port, REGULATION_PERIOD_MS};

/// Size of the output module's IO map (`sizeof(IOMAPOUTPUT)` on the ARM: three 32-byte
/// `OUTPUT` blocks, the `PwnFreq` byte, padding to a multiple of 4).
pub const IOMAP_SIZE: usize = 100;

/// Offset of `PwnFreq` in the IO map.
pub const PWN_FREQ: usize = 96;

/// `PENDING_UPDATES` (`c_output.iom`): while set in a block's Flags, `cOutputUpdateIomap`
/// leaves its RunState alone. The firmware never clears it.
pub const PENDING_UPDATES: u8 = 0x80;

/// Mode bits (`c_output.iom`): the backend's own [`ModeBits`](crate::backend::ModeBits),
/// as the IO map's bytes.
pub mod mode {
    use crate::backend::ModeBits;
    pub const MOTORON: u8 = ModeBits::MOTORON.0;
    pub const BRAKE: u8 = ModeBits::BRAKE.0;
    pub const REGULATED: u8 = ModeBits::REGULATED.0;
}

/// Internal regulation states (`d_output.h`); the IO map's RegMode codes map onto them
/// (MOTOR_SPEED 1 = REGULATED, MOTOR_SYNC 2 = SYNCHRONE).
pub mod regstate {
    pub const IDLE: u8 = 0x00;
    pub const REGULATED: u8 = 0x01;
    pub const SYNCHRONE: u8 = 0x02;
}

/// Run states (`d_output.h`). HOLD exists only inside `MOTORDATA`, for the rest of one
/// millisecond: `dOutputCtrl` turns it into RUNNING the cycle it is set in.
pub mod run_state {
    use crate::backend::RunState;
    pub const IDLE: u8 = RunState::Idle as u8;
    pub const RAMPUP: u8 = RunState::RampUp as u8;
    pub const RUNNING: u8 = RunState::Running as u8;
    pub const RAMPDOWN: u8 = RunState::RampDown as u8;
    /// Not a state a host sees (the backend's [`RunState`] has no HOLD).
    pub const HOLD: u8 = 0x60;
}

/// `MIN_MOVEMENT_POWER` (`d_output.h`, NEW_MOTOR).
const MIN_MOVEMENT_POWER: i32 = 10;
/// `MAX_CAPTURE_COUNT` (`d_output.h`): counts per regulation period at speed 100.
const MAX_CAPTURE_COUNT: i32 = 100;
/// `INPUT_SCALE_FACTOR` (`d_output.c`).
const INPUT_SCALE_FACTOR: i32 = 100;
/// `MAX_COUNT_TO_RUN` (`d_output.c`): a run-forever TachoCount past this restarts at 0.
const MAX_COUNT_TO_RUN: i32 = 10_000_000;
/// `REGULATION_TIME` (`d_output.c`, 1.29, 100): the regulation runs when its 1 ms counter
/// exceeds this (so it runs every [`REGULATION_PERIOD_MS`] ms).
pub const REGULATION_TIME: u8 = (REGULATION_PERIOD_MS - 1) as u8;
/// `REG_CONST_DIV` (`d_output.h`): the IO map's P/I/D parameters are divided by this.
const REG_CONST_DIV: i32 = 32;

/// What the output stage is told in one millisecond (`INSERTSpeed`, `INSERTMode`,
/// `d_output.r`): the PWM duty (the motor's `MotorActualSpeed`) and the brake bit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drive {
    /// PWM duty, percent (an `SBYTE`: the firmware does not clamp an unregulated set-point
    /// written straight into the IO map).
    pub pwm: i8,
    /// Brake (short the windings between pulses) rather than float.
    pub brake: bool,
}

/// Why an IO map access was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IoMapError {
    /// `OUTOFBOUNDERY` in `c_loader.c`: offset + count past the IO map's size.
    #[error("IO map access at offset {offset}, {count} bytes, is outside its {size} bytes")]
    OutOfBounds {
        offset: usize,
        count: usize,
        size: usize,
    },
}

/// One motor's `MOTORDATA` (`d_output.c`).
#[derive(Debug, Clone, PartialEq)]
pub struct MotorData {
    pub set_speed: i8,
    pub target_speed: i8,
    pub actual_speed: i8,
    pub turn_parameter: i8,
    /// RegP/RegI/RegD parameters in use, and `OldPositionError`/`AccError`, with the
    /// arithmetic of `dOutputCalculateMotorPosition`.
    pub regulator: FirmwareRegulator,
    pub regulation_time_count: u8,
    pub run_state: u8,
    pub regulation_mode: u8,
    pub overloaded: u8,
    pub run_forever: u8,
    pub ramp_down_count: u16,
    pub ramp_down_increment: i16,
    pub ramp_up_count: u16,
    pub ramp_up_increment: i16,
    pub delta_capture_count: i32,
    pub current_capture_count: i32,
    pub tacho_count_to_run: i32,
    pub block_tacho_count: i32,
    pub ramp_tacho_count_old: i32,
    pub ramp_tacho_count_start: i32,
    pub rotation_capture_count: i32,
    /// `IoToAvr.OutputMode`'s bit for this motor (`INSERTMode`).
    pub brake: bool,
    /// `TACHOCountReset` ran this cycle: the encoder counts not yet read are gone.
    tacho_reset: bool,
}

impl MotorData {
    /// `dOutputInit`.
    fn new() -> MotorData {
        MotorData {
            set_speed: 0,
            target_speed: 0,
            actual_speed: 0,
            turn_parameter: 0,
            regulator: FirmwareRegulator::default(),
            regulation_time_count: 0,
            run_state: run_state::IDLE,
            regulation_mode: regstate::IDLE,
            overloaded: 0,
            run_forever: 1,
            ramp_down_count: 0,
            ramp_down_increment: 0,
            ramp_up_count: 0,
            ramp_up_increment: 0,
            delta_capture_count: 0,
            current_capture_count: 0,
            tacho_count_to_run: 0,
            block_tacho_count: 0,
            ramp_tacho_count_old: 0,
            ramp_tacho_count_start: 0,
            rotation_capture_count: 0,
            brake: false,
            tacho_reset: false,
        }
    }

    /// `AccError = 0; OldPositionError = 0;`
    fn reset_regulation_errors(&mut self) {
        self.regulator.restart(0);
    }

    fn regulated(&self) -> bool {
        self.regulation_mode & regstate::REGULATED != 0
    }

    fn synchronised(&self) -> bool {
        self.regulation_mode & regstate::SYNCHRONE != 0
    }

    /// The "stop both" assignments of `dOutputMotorReachedTachoLimit`'s sync branch.
    fn stop(&mut self) {
        self.set_speed = 0;
        self.target_speed = 0;
        self.actual_speed = 0;
        self.run_state = run_state::IDLE;
        self.regulation_mode = regstate::IDLE;
    }
}

/// `SYNCMOTORDATA` (`d_output.c`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SyncData {
    pub tacho_dif: i32,
    pub turn_parameter: i32,
    pub old_error: i16,
    pub acc_error: i16,
}

/// The output module: its IO map and the driver's motor data.
#[derive(Debug, Clone)]
pub struct OutputModule {
    iomap: [u8; IOMAP_SIZE],
    motors: [MotorData; 3],
    sync: SyncData,
}

impl Default for OutputModule {
    fn default() -> Self {
        OutputModule::new()
    }
}

/// Integer division as the ARM run-time library does it: truncating, 0 for a zero
/// divisor, wrapping for `MIN / -1`.
fn c_div(a: i32, b: i32) -> i32 {
    if b == 0 { 0 } else { a.wrapping_div(b) }
}

/// `x` bounded to `[-limit, limit]`.
fn bound(x: i32, limit: i32) -> i32 {
    x.clamp(-limit, limit)
}

/// The byte offset of field `field` in motor `m`'s block.
fn at(m: usize, field: u16) -> usize {
    m * usize::from(iomap::BLOCK_LEN) + usize::from(field)
}

impl OutputModule {
    /// The module after power-on: `cOutputInit` (IO map: everything 0 but the default
    /// P/I/D parameters 96/32/32) and `dOutputInit` (motors idle, run forever, coast).
    pub fn new() -> OutputModule {
        let mut m = OutputModule {
            iomap: [0; IOMAP_SIZE],
            motors: [MotorData::new(), MotorData::new(), MotorData::new()],
            sync: SyncData::default(),
        };
        for p in 0..3 {
            let r = FirmwareRegulator::default();
            m.iomap[at(p, iomap::REG_P)] = r.reg_p;
            m.iomap[at(p, iomap::REG_I)] = r.reg_i;
            m.iomap[at(p, iomap::REG_D)] = r.reg_d;
        }
        m
    }

    // ---- IO map access -------------------------------------------------------------

    /// The whole IO map.
    pub fn iomap(&self) -> &[u8; IOMAP_SIZE] {
        &self.iomap
    }

    /// `count` bytes from `offset` (`IOMAPREAD`, `c_loader.c`: refused past the end).
    pub fn read_iomap(&self, offset: usize, count: usize) -> Result<&[u8], IoMapError> {
        let end = offset.checked_add(count);
        match end.and_then(|end| self.iomap.get(offset..end)) {
            Some(bytes) => Ok(bytes),
            None => Err(IoMapError::OutOfBounds {
                offset,
                count,
                size: IOMAP_SIZE,
            }),
        }
    }

    /// Write `data` at `offset` (`IOMAPWRITE`, `c_loader.c`): any byte range, refused past
    /// the end. Flags written are applied at the next [`OutputModule::ms`]; counters and
    /// ActualSpeed written are overwritten by it, as on the brick.
    pub fn write_iomap(&mut self, offset: usize, data: &[u8]) -> Result<(), IoMapError> {
        let bad = IoMapError::OutOfBounds {
            offset,
            count: data.len(),
            size: IOMAP_SIZE,
        };
        let end = offset.checked_add(data.len()).ok_or(bad.clone())?;
        let dst = self.iomap.get_mut(offset..end).ok_or(bad)?;
        dst.copy_from_slice(data);
        Ok(())
    }

    /// Motor `port`'s 32-byte block, decoded.
    pub fn block(&self, port: Port) -> MotorBlock {
        let m = port.index();
        MotorBlock {
            tacho_count: self.i32_at(m, iomap::TACHO_COUNT),
            block_tacho_count: self.i32_at(m, iomap::BLOCK_TACHO_COUNT),
            rotation_count: self.i32_at(m, iomap::ROTATION_COUNT),
            tacho_limit: self.u32_at(m, iomap::TACHO_LIMIT),
            flags: self.u8_at(m, iomap::FLAGS),
            mode: self.u8_at(m, iomap::MODE),
            speed: self.i8_at(m, iomap::SPEED),
            actual_speed: self.i8_at(m, iomap::ACTUAL_SPEED),
            reg_p: self.u8_at(m, iomap::REG_P),
            reg_i: self.u8_at(m, iomap::REG_I),
            reg_d: self.u8_at(m, iomap::REG_D),
            run_state: self.u8_at(m, iomap::RUN_STATE),
            reg_mode: self.u8_at(m, iomap::REG_MODE),
            overloaded: self.u8_at(m, iomap::OVERLOADED) != 0,
            sync_turn: self.i8_at(m, iomap::SYNC_TURN),
        }
    }

    /// Motor `port`'s driver data (`MOTORDATA`).
    pub fn motor(&self, port: Port) -> &MotorData {
        &self.motors[port.index()]
    }

    /// The two-motor synchronisation data (`SYNCMOTORDATA`).
    pub fn sync_data(&self) -> &SyncData {
        &self.sync
    }

    /// What the output stage applies to `port` now (`INSERTSpeed`/`INSERTMode` of the
    /// last cycle).
    pub fn drive(&self, port: Port) -> Drive {
        let m = &self.motors[port.index()];
        Drive {
            pwm: m.actual_speed,
            brake: m.brake,
        }
    }

    /// Whether some block has update flags the next cycle will apply.
    pub fn flags_pending(&self) -> bool {
        (0..3).any(|m| self.iomap[at(m, iomap::FLAGS)] & !PENDING_UPDATES != 0)
    }

    fn u8_at(&self, m: usize, field: u16) -> u8 {
        self.iomap[at(m, field)]
    }

    fn i8_at(&self, m: usize, field: u16) -> i8 {
        self.iomap[at(m, field)] as i8
    }

    fn set_u8(&mut self, m: usize, field: u16, v: u8) {
        self.iomap[at(m, field)] = v;
    }

    fn u32_at(&self, m: usize, field: u16) -> u32 {
        let i = at(m, field);
        u32::from_le_bytes([
            self.iomap[i],
            self.iomap[i + 1],
            self.iomap[i + 2],
            self.iomap[i + 3],
        ])
    }

    fn i32_at(&self, m: usize, field: u16) -> i32 {
        self.u32_at(m, field) as i32
    }

    fn set_i32(&mut self, m: usize, field: u16, v: i32) {
        let i = at(m, field);
        self.iomap[i..i + 4].copy_from_slice(&v.to_le_bytes());
    }

    // ---- What direct commands do to the IO map (c_cmd.c) ---------------------------

    /// `RC_SET_OUT_STATE` (`cCmdHandleRemoteCommands`, `c_cmd.c`) for one port: copies
    /// power, mode, regulation mode, turn ratio, run state and tacho limit into the block
    /// and sets `UPDATE_MODE | UPDATE_SPEED | UPDATE_TACHO_LIMIT`. No reset flag.
    #[allow(clippy::too_many_arguments)]
    pub fn set_output_state(
        &mut self,
        port: Port,
        power: i8,
        mode: u8,
        reg_mode: u8,
        turn_ratio: i8,
        run_state: u8,
        tacho_limit: u32,
    ) {
        let m = port.index();
        self.set_u8(m, iomap::SPEED, power as u8);
        self.set_u8(m, iomap::MODE, mode);
        self.set_u8(m, iomap::REG_MODE, reg_mode);
        self.set_u8(m, iomap::SYNC_TURN, turn_ratio as u8);
        self.set_u8(m, iomap::RUN_STATE, run_state);
        let i = at(m, iomap::TACHO_LIMIT);
        self.iomap[i..i + 4].copy_from_slice(&tacho_limit.to_le_bytes());
        let f = self.u8_at(m, iomap::FLAGS);
        self.set_u8(
            m,
            iomap::FLAGS,
            f | iomap::UPDATE_MODE | iomap::UPDATE_SPEED | iomap::UPDATE_TACHO_LIMIT,
        );
    }

    /// `RC_RESET_POSITION` (`c_cmd.c`): relative (TRUE) sets `UPDATE_RESET_BLOCK_COUNT`,
    /// absolute (FALSE) `UPDATE_RESET_ROTATION_COUNT`. TachoCount is not touched.
    pub fn reset_position(&mut self, port: Port, relative: bool) {
        let m = port.index();
        let flag = if relative {
            iomap::UPDATE_RESET_BLOCK_COUNT
        } else {
            iomap::UPDATE_RESET_ROTATION_COUNT
        };
        let f = self.u8_at(m, iomap::FLAGS);
        self.set_u8(m, iomap::FLAGS, f | flag);
    }

    /// `RC_UPDATE_RESET_COUNT` (direct command 0x21, `c_cmd.c` 1.29): sets
    /// `UPDATE_RESET_COUNT`, the only reset of TachoCount a direct command reaches.
    pub fn update_reset_count(&mut self, port: Port) {
        let m = port.index();
        let f = self.u8_at(m, iomap::FLAGS);
        self.set_u8(m, iomap::FLAGS, f | iomap::UPDATE_RESET_COUNT);
    }

    // ---- One cycle --------------------------------------------------------------------

    /// One 1 ms cycle: the update flags ([`OutputModule::apply_flags`]), then the motor
    /// control and the IO map update ([`OutputModule::control`]). `counts` are the
    /// encoder counts each motor made since the last cycle. Returns what the output stage
    /// applies until the next cycle.
    pub fn ms(&mut self, counts: [i32; 3]) -> [Drive; 3] {
        self.apply_flags();
        self.control(counts)
    }

    /// The first half of `cOutputCtrl` (`c_output.c`): for each port with Flags set, in
    /// this order: `UPDATE_RESET_ROTATION_COUNT` (`dOutputResetRotationCaptureCount`),
    /// `UPDATE_RESET_COUNT` (`dOutputResetTachoLimit`), `UPDATE_RESET_BLOCK_COUNT`
    /// (`dOutputResetBlockTachoLimit`), `UPDATE_SPEED` (`dOutputSetSpeed`, only when Mode
    /// has MOTORON), `UPDATE_TACHO_LIMIT` (`dOutputSetTachoLimit`), `UPDATE_MODE` (brake
    /// or float; MOTORON: `dOutputEnableRegulation(RegMode)` if REGULATED, else
    /// `dOutputDisableRegulation`; no MOTORON: `dOutputSetSpeed(IDLE, 0, 0)` and
    /// `dOutputDisableRegulation`), `UPDATE_PID_VALUES` (`dOutputSetPIDParameters`). Each
    /// flag is cleared as it is applied; `PENDING_UPDATES` stays.
    pub fn apply_flags(&mut self) {
        for m in 0..3 {
            let flags = self.u8_at(m, iomap::FLAGS);
            if flags == 0 {
                continue;
            }
            let take = |this: &mut Self, bit: u8| -> bool {
                let f = this.u8_at(m, iomap::FLAGS);
                if f & bit != 0 {
                    this.set_u8(m, iomap::FLAGS, f & !bit);
                    true
                } else {
                    false
                }
            };
            if take(self, iomap::UPDATE_RESET_ROTATION_COUNT) {
                self.reset_rotation_capture_count(m);
            }
            if take(self, iomap::UPDATE_RESET_COUNT) {
                self.reset_tacho_limit(m);
            }
            if take(self, iomap::UPDATE_RESET_BLOCK_COUNT) {
                self.reset_block_tacho_limit(m);
            }
            let out_mode = self.u8_at(m, iomap::MODE);
            if take(self, iomap::UPDATE_SPEED) && out_mode & mode::MOTORON != 0 {
                let rs = self.u8_at(m, iomap::RUN_STATE);
                let speed = self.i8_at(m, iomap::SPEED);
                let turn = self.i8_at(m, iomap::SYNC_TURN);
                self.set_speed(m, rs, speed, turn);
            }
            if take(self, iomap::UPDATE_TACHO_LIMIT) {
                let limit = self.u32_at(m, iomap::TACHO_LIMIT);
                self.set_tacho_limit(m, limit);
            }
            if take(self, iomap::UPDATE_MODE) {
                let out_mode = self.u8_at(m, iomap::MODE);
                self.set_mode(m, out_mode & mode::BRAKE);
                if out_mode & mode::MOTORON != 0 {
                    if out_mode & mode::REGULATED != 0 {
                        let reg = self.u8_at(m, iomap::REG_MODE);
                        self.enable_regulation(m, reg);
                    } else {
                        self.disable_regulation(m);
                    }
                } else {
                    self.set_speed(m, run_state::IDLE, 0, 0);
                    self.disable_regulation(m);
                }
            }
            if take(self, iomap::UPDATE_PID_VALUES) {
                let (p, i, d) = (
                    self.u8_at(m, iomap::REG_P),
                    self.u8_at(m, iomap::REG_I),
                    self.u8_at(m, iomap::REG_D),
                );
                self.set_pid_parameters(m, p, i, d);
            }
        }
    }

    /// The second half of `cOutputCtrl`: `dOutputCtrl` (`d_output.c`) and then
    /// `cOutputUpdateIomap` (`c_output.c`). Returns the drives (`INSERTSpeed` of each
    /// motor's `MotorActualSpeed`, after all three motors ran).
    pub fn control(&mut self, counts: [i32; 3]) -> [Drive; 3] {
        self.output_ctrl(counts);
        self.update_iomap();
        [
            self.drive(Port::A),
            self.drive(Port::B),
            self.drive(Port::C),
        ]
    }

    /// `dOutputCtrl` (`d_output.c`): for each motor in turn, add the new encoder counts to
    /// DeltaCaptureCount, CurrentCaptureCount, MotorBlockTachoCount and
    /// RotationCaptureCount (none if `TACHOCountReset` ran this cycle), count the
    /// regulation time, then run the state functions *in sequence* (a state entered by an
    /// earlier one runs in the same cycle): RAMPUP `dOutputRampUpFunction`, RAMPDOWN
    /// `dOutputRampDownFunction`, RUNNING `dOutputTachoLimitControl`, IDLE
    /// `dOutputMotorIdleControl`, HOLD (speeds, regulation counter and delta to 0, then
    /// RUNNING); and `dOutputRegulateMotor` once the counter exceeds `REGULATION_TIME`,
    /// after which DeltaCaptureCount restarts. TachoCount resets do not touch
    /// DeltaCaptureCount, so they do not disturb the speed regulation.
    fn output_ctrl(&mut self, counts: [i32; 3]) {
        for (m, &count) in counts.iter().enumerate() {
            let md = &mut self.motors[m];
            let new = if md.tacho_reset { 0 } else { count };
            md.tacho_reset = false;
            md.delta_capture_count = md.delta_capture_count.wrapping_add(new);
            md.current_capture_count = md.current_capture_count.wrapping_add(new);
            md.block_tacho_count = md.block_tacho_count.wrapping_add(new);
            md.rotation_capture_count = md.rotation_capture_count.wrapping_add(new);
            md.regulation_time_count = md.regulation_time_count.wrapping_add(1);

            if self.motors[m].run_state == run_state::RAMPUP {
                self.ramp_up_function(m);
            }
            if self.motors[m].run_state == run_state::RAMPDOWN {
                self.ramp_down_function(m);
            }
            if self.motors[m].run_state == run_state::RUNNING {
                self.tacho_limit_control(m);
            }
            if self.motors[m].run_state == run_state::IDLE {
                self.motor_idle_control(m);
            }
            let md = &mut self.motors[m];
            if md.run_state == run_state::HOLD {
                md.set_speed = 0;
                md.actual_speed = 0;
                md.target_speed = 0;
                md.regulation_time_count = 0;
                md.delta_capture_count = 0;
                md.run_state = run_state::RUNNING;
            }
            if self.motors[m].regulation_time_count > REGULATION_TIME {
                self.motors[m].regulation_time_count = 0;
                self.regulate_motor(m);
                self.motors[m].delta_capture_count = 0;
            }
        }
    }

    /// `cOutputUpdateIomap` (`c_output.c`) with `dOutputGetMotorParameters`: ActualSpeed,
    /// TachoCount (CurrentCaptureCount), BlockTachoCount, RotationCount and Overloaded
    /// every cycle; RunState only while the block's Flags lack `PENDING_UPDATES`.
    fn update_iomap(&mut self) {
        for m in 0..3 {
            let md = &self.motors[m];
            let (speed, tacho, block, rotation, overloaded, state) = (
                md.actual_speed,
                md.current_capture_count,
                md.block_tacho_count,
                md.rotation_capture_count,
                md.overloaded,
                md.run_state,
            );
            self.set_u8(m, iomap::ACTUAL_SPEED, speed as u8);
            self.set_i32(m, iomap::TACHO_COUNT, tacho);
            self.set_i32(m, iomap::BLOCK_TACHO_COUNT, block);
            self.set_i32(m, iomap::ROTATION_COUNT, rotation);
            self.set_u8(m, iomap::OVERLOADED, overloaded);
            if self.u8_at(m, iomap::FLAGS) & PENDING_UPDATES == 0 {
                self.set_u8(m, iomap::RUN_STATE, state);
            }
        }
    }

    // ---- d_output.c: what the flags call -------------------------------------------

    /// `dOutputSetMode`: the brake bit handed to the output stage (`INSERTMode`).
    fn set_mode(&mut self, m: usize, brake_bit: u8) {
        self.motors[m].brake = brake_bit & mode::BRAKE != 0;
    }

    /// `dOutputEnableRegulation`: RegulationMode = RegMode; a speed-regulated motor whose
    /// SetSpeed is 0 (and not ramping down) restarts its PID errors; a synchronised one
    /// (not ramping down) restarts the sync data.
    fn enable_regulation(&mut self, m: usize, reg_mode: u8) {
        let md = &mut self.motors[m];
        md.regulation_mode = reg_mode;
        if md.regulated() && md.set_speed == 0 && md.run_state != run_state::RAMPDOWN {
            md.reset_regulation_errors();
        }
        // The firmware's condition `(ActualSpeed == 0 || Turn != 0 || Turn == 0)` is
        // always true; only the ramp-down test matters.
        if md.synchronised() && md.run_state != run_state::RAMPDOWN {
            self.sync = SyncData::default();
        }
    }

    /// `dOutputDisableRegulation`: RegulationMode = IDLE.
    fn disable_regulation(&mut self, m: usize) {
        self.motors[m].regulation_mode = regstate::IDLE;
    }

    /// `dOutputResetTachoLimit`: CurrentCaptureCount (TachoCount) and MotorTachoCountToRun
    /// to 0 (both motors' when synchronised, `dOutputResetSyncMotors`), and run-forever
    /// off.
    fn reset_tacho_limit(&mut self, m: usize) {
        let md = &mut self.motors[m];
        md.current_capture_count = 0;
        md.tacho_count_to_run = 0;
        if md.synchronised() {
            self.reset_sync_motors(m);
        }
        let md = &mut self.motors[m];
        if md.run_forever == 1 {
            md.run_forever = 0;
        }
    }

    /// `dOutputResetBlockTachoLimit`: MotorBlockTachoCount to 0.
    fn reset_block_tacho_limit(&mut self, m: usize) {
        self.motors[m].block_tacho_count = 0;
    }

    /// `dOutputResetRotationCaptureCount`: RotationCaptureCount to 0.
    fn reset_rotation_capture_count(&mut self, m: usize) {
        self.motors[m].rotation_capture_count = 0;
    }

    /// `dOutputSetPIDParameters`.
    fn set_pid_parameters(&mut self, m: usize, p: u8, i: u8, d: u8) {
        let r = &mut self.motors[m].regulator;
        r.reg_p = p;
        r.reg_i = i;
        r.reg_d = d;
    }

    /// `dOutputSetTachoLimit`: 0 runs for ever; otherwise run-forever off and the limit is
    /// *added* to MotorTachoCountToRun with the sign of SetSpeed (of TargetSpeed when
    /// SetSpeed is 0; `-` when that is 0 too), so repeated limits accumulate.
    fn set_tacho_limit(&mut self, m: usize, limit: u32) {
        let md = &mut self.motors[m];
        if limit == 0 {
            md.run_forever = 1;
            return;
        }
        md.run_forever = 0;
        let forward = if md.set_speed == 0 {
            md.target_speed > 0
        } else {
            md.set_speed > 0
        };
        // SLONG += ULONG: unsigned arithmetic, wrapped back.
        md.tacho_count_to_run = if forward {
            md.tacho_count_to_run.wrapping_add(limit as i32)
        } else {
            md.tacho_count_to_run.wrapping_sub(limit as i32)
        };
    }

    /// `dOutputSetSpeed`: acts only when the speed, the run state or the turn ratio
    /// changed, or the new state is IDLE. From standstill (TargetSpeed 0) it restarts the
    /// PID errors, the regulation counter, DeltaCaptureCount and the encoder capture
    /// (`TACHOCountReset`: counts since the last read are lost). IDLE: regulation off.
    /// RAMPUP/RAMPDOWN: a new ramp unless the speed is already there (then RUNNING).
    /// RUNNING: SetSpeed = TargetSpeed = speed, and speed 0 means HOLD. Any other state
    /// byte is stored as it is. Overloaded is cleared.
    fn set_speed(&mut self, m: usize, new_state: u8, speed: i8, turn: i8) {
        let md = &mut self.motors[m];
        if !(md.set_speed != speed
            || md.run_state != new_state
            || new_state == run_state::IDLE
            || md.turn_parameter != turn)
        {
            return;
        }
        if md.target_speed == 0 {
            md.reset_regulation_errors();
            md.regulation_time_count = 0;
            md.delta_capture_count = 0;
            md.tacho_reset = true;
        }
        let mut new_state = new_state;
        let start_ramp_up = |md: &mut MotorData| {
            md.set_speed = speed;
            md.turn_parameter = turn;
            md.ramp_up_increment = 0;
            md.ramp_tacho_count_start = md.current_capture_count;
            md.ramp_up_count = 0;
        };
        let start_ramp_down = |md: &mut MotorData| {
            md.set_speed = speed;
            md.turn_parameter = turn;
            md.ramp_down_increment = 0;
            md.ramp_tacho_count_start = md.current_capture_count;
            md.ramp_down_count = 0;
        };
        match new_state {
            run_state::IDLE => {
                md.regulation_mode = regstate::IDLE;
            }
            run_state::RAMPUP => {
                if md.set_speed == 0 {
                    start_ramp_up(md);
                } else if speed > 0 {
                    if md.set_speed >= speed {
                        new_state = run_state::RUNNING;
                    } else {
                        start_ramp_up(md);
                    }
                } else if md.set_speed <= speed {
                    new_state = run_state::RUNNING;
                } else {
                    start_ramp_up(md);
                }
            }
            run_state::RUNNING => {
                md.set_speed = speed;
                md.target_speed = speed;
                md.turn_parameter = turn;
                if md.set_speed == 0 {
                    new_state = run_state::HOLD;
                }
            }
            run_state::RAMPDOWN => {
                if md.target_speed >= 0 {
                    if md.set_speed <= speed {
                        new_state = run_state::RUNNING;
                    } else {
                        start_ramp_down(md);
                    }
                } else if md.set_speed >= speed {
                    new_state = run_state::RUNNING;
                } else {
                    start_ramp_down(md);
                }
            }
            _ => {}
        }
        md.run_state = new_state;
        md.overloaded = 0;
    }

    // ---- d_output.c: the run states --------------------------------------------------

    /// `dOutputRampUpFunction`: TargetSpeed starts at ±MIN_MOVEMENT_POWER and climbs by 1
    /// every `MotorRampUpIncrement` counts (computed once from the counts to run), or every
    /// 101 ms without progress when unregulated; at the count to run, TargetSpeed =
    /// SetSpeed and the state is IDLE. Unregulated, ActualSpeed = TargetSpeed.
    fn ramp_up_function(&mut self, m: usize) {
        let md = &mut self.motors[m];
        if md.target_speed == 0 {
            md.target_speed = if md.set_speed > 0 {
                MIN_MOVEMENT_POWER as i8
            } else {
                -MIN_MOVEMENT_POWER as i8
            };
        } else {
            if md.ramp_up_increment == 0 {
                let span = md
                    .tacho_count_to_run
                    .wrapping_sub(md.ramp_tacho_count_start);
                let steps = i32::from(md.set_speed) - i32::from(md.target_speed);
                let q = c_div(span, steps);
                md.ramp_up_increment = if md.set_speed > 0 {
                    q as i16
                } else {
                    q.wrapping_neg() as i16
                };
                md.ramp_tacho_count_old = md.current_capture_count;
            }
            let next = md
                .ramp_tacho_count_old
                .wrapping_add(i32::from(md.ramp_up_increment));
            let regulated = md.regulated();
            if md.set_speed > 0 {
                if md.current_capture_count > next {
                    md.target_speed = md.target_speed.wrapping_add(1);
                    md.ramp_tacho_count_old = md.current_capture_count;
                    md.ramp_up_count = 0;
                } else if !regulated {
                    md.ramp_up_count = md.ramp_up_count.wrapping_add(1);
                    if md.ramp_up_count > 100 {
                        md.ramp_up_count = 0;
                        md.target_speed = md.target_speed.wrapping_add(1);
                    }
                }
            } else if md.current_capture_count < next {
                md.target_speed = md.target_speed.wrapping_sub(1);
                md.ramp_tacho_count_old = md.current_capture_count;
                md.ramp_up_count = 0;
            } else if !regulated {
                md.ramp_up_count = md.ramp_up_count.wrapping_add(1);
                if md.ramp_up_count > 100 {
                    md.ramp_up_count = 0;
                    md.target_speed = md.target_speed.wrapping_sub(1);
                }
            }
        }
        let start = md.ramp_tacho_count_start;
        if md.set_speed > 0 {
            if md.current_capture_count.wrapping_sub(start)
                >= md.tacho_count_to_run.wrapping_sub(start)
            {
                md.target_speed = md.set_speed;
                md.run_state = run_state::IDLE;
            }
        } else if md.current_capture_count.wrapping_add(start)
            <= md.tacho_count_to_run.wrapping_add(start)
        {
            md.target_speed = md.set_speed;
            md.run_state = run_state::IDLE;
        }
        if md.set_speed > 0 {
            if md.target_speed > md.set_speed {
                md.target_speed = md.set_speed;
            }
        } else if md.target_speed < md.set_speed {
            md.target_speed = md.set_speed;
        }
        if md.regulation_mode == regstate::IDLE {
            md.actual_speed = md.target_speed;
        }
    }

    /// `dOutputRampDownFunction`: TargetSpeed falls by 1 every `MotorRampDownIncrement`
    /// counts (not below ±MIN_MOVEMENT_POWER), with `dOutputRampDownSynch` for a turning
    /// synchronised pair; unregulated and stuck, it creeps back up; at the count to run
    /// `dOutputMotorReachedTachoLimit` (or the sync limit control when turning).
    fn ramp_down_function(&mut self, m: usize) {
        let md = &mut self.motors[m];
        if md.ramp_down_increment == 0 {
            let left = md.tacho_count_to_run.wrapping_sub(md.current_capture_count);
            let diff = i32::from(md.target_speed) - i32::from(md.set_speed);
            md.ramp_down_increment = if md.target_speed > 0 {
                if i32::from(md.target_speed) > MIN_MOVEMENT_POWER && md.set_speed == 0 {
                    c_div(left, diff - MIN_MOVEMENT_POWER) as i16
                } else {
                    c_div(left, diff) as i16
                }
            } else if i32::from(md.target_speed) < -MIN_MOVEMENT_POWER && md.set_speed == 0 {
                c_div(left, diff + MIN_MOVEMENT_POWER).wrapping_neg() as i16
            } else {
                c_div(left, diff).wrapping_neg() as i16
            };
            md.ramp_tacho_count_old = md.current_capture_count;
        }
        let next = md
            .ramp_tacho_count_old
            .wrapping_add(i32::from(md.ramp_down_increment));
        let regulated = md.regulated();
        let inc = i32::from(md.ramp_down_increment);
        let mut synch = false;
        if md.target_speed > 0 {
            if md.current_capture_count > next {
                md.target_speed = md.target_speed.wrapping_sub(1);
                if i32::from(md.target_speed) < MIN_MOVEMENT_POWER {
                    md.target_speed = MIN_MOVEMENT_POWER as i8;
                }
                md.ramp_tacho_count_old = md.current_capture_count;
                md.ramp_down_count = 0;
                synch = true;
            } else if !regulated {
                md.ramp_down_count = md.ramp_down_count.wrapping_add(1);
                if md.ramp_down_count > (30 * inc) as u16 {
                    md.ramp_down_count = (20 * inc) as u16;
                    md.target_speed = md.target_speed.wrapping_add(1);
                }
            }
        } else if md.current_capture_count < next {
            md.target_speed = md.target_speed.wrapping_add(1);
            if i32::from(md.target_speed) > -MIN_MOVEMENT_POWER {
                md.target_speed = -MIN_MOVEMENT_POWER as i8;
            }
            md.ramp_tacho_count_old = md.current_capture_count;
            md.ramp_down_count = 0;
            synch = true;
        } else if !regulated {
            md.ramp_down_count = md.ramp_down_count.wrapping_add(1);
            if md.ramp_down_count > (30 * -inc) as u16 {
                md.ramp_down_count = (20 * -inc) as u16;
                md.target_speed = md.target_speed.wrapping_sub(1);
            }
        }
        if synch {
            self.ramp_down_synch(m);
        }
        let md = &self.motors[m];
        if md.synchronised() && md.turn_parameter != 0 {
            self.sync_tacho_limit_control(m);
            if self.motors[m].run_state == run_state::IDLE {
                self.motor_reached_tacho_limit(m);
            }
        } else if md.target_speed > 0 {
            if md.current_capture_count >= md.tacho_count_to_run {
                self.motor_reached_tacho_limit(m);
            }
        } else if md.current_capture_count <= md.tacho_count_to_run {
            self.motor_reached_tacho_limit(m);
        }
        let md = &mut self.motors[m];
        if md.regulation_mode == regstate::IDLE {
            md.actual_speed = md.target_speed;
        }
    }

    /// `dOutputTachoLimitControl` (RUNNING): with a limit, unsynchronised, SetSpeed > 0 and
    /// CurrentCaptureCount >= MotorTachoCountToRun (or SetSpeed < 0 and <=) sets RunState
    /// and RegulationMode to IDLE (synchronised: `dOutputSyncTachoLimitControl`). Running
    /// for ever, the count to run follows CurrentCaptureCount while TargetSpeed is not 0,
    /// and TachoCount restarts at 0 past `MAX_COUNT_TO_RUN`. Unregulated, ActualSpeed =
    /// TargetSpeed.
    fn tacho_limit_control(&mut self, m: usize) {
        if self.motors[m].run_forever == 0 {
            if self.motors[m].synchronised() {
                self.sync_tacho_limit_control(m);
            } else {
                let md = &mut self.motors[m];
                let reached = if md.set_speed > 0 {
                    md.current_capture_count >= md.tacho_count_to_run
                } else {
                    md.set_speed < 0 && md.current_capture_count <= md.tacho_count_to_run
                };
                if reached {
                    md.run_state = run_state::IDLE;
                    md.regulation_mode = regstate::IDLE;
                }
            }
        } else {
            let md = &mut self.motors[m];
            if md.current_capture_count > MAX_COUNT_TO_RUN {
                md.current_capture_count = 0;
            }
            if md.target_speed != 0 {
                md.tacho_count_to_run = md.current_capture_count;
            }
        }
        let md = &mut self.motors[m];
        if md.regulation_mode == regstate::IDLE {
            md.actual_speed = md.target_speed;
        }
    }

    /// `dOutputMotorIdleControl` (IDLE): coast (`INSERTMode(COAST)`), and ActualSpeed,
    /// TargetSpeed and SetSpeed each step toward 0 by 1 per millisecond. The PWM the output
    /// stage gets is that ActualSpeed: a motor stopped at speed 100 is driven with a duty
    /// falling from 100 to 0 over 100 ms.
    fn motor_idle_control(&mut self, m: usize) {
        let md = &mut self.motors[m];
        md.brake = false;
        let toward_zero = |v: i8| v - v.signum();
        md.actual_speed = toward_zero(md.actual_speed);
        md.target_speed = toward_zero(md.target_speed);
        md.set_speed = toward_zero(md.set_speed);
    }

    /// `dOutputMotorReachedTachoLimit`: the motor (and its synchronised partner or
    /// partners) stop: speeds 0, RunState and RegulationMode IDLE; unsynchronised, the
    /// speeds are zeroed only when SetSpeed already is 0.
    fn motor_reached_tacho_limit(&mut self, m: usize) {
        if self.motors[m].synchronised() {
            let sync = |s: &Self, i: usize| s.motors[i].synchronised();
            match m {
                0 => {
                    if sync(self, 1) {
                        self.motors[0].stop();
                        self.motors[1].stop();
                    } else if sync(self, 2) {
                        self.motors[0].stop();
                        self.motors[2].stop();
                    } else {
                        self.motors[0].stop();
                    }
                }
                1 => {
                    if sync(self, 0) {
                        self.motors[1].stop();
                        self.motors[0].stop();
                    }
                    if sync(self, 2) {
                        self.motors[1].stop();
                        self.motors[2].stop();
                    } else {
                        self.motors[1].stop();
                    }
                }
                _ => {
                    if sync(self, 0) {
                        self.motors[2].stop();
                        self.motors[0].stop();
                    }
                    if sync(self, 1) {
                        self.motors[2].stop();
                        self.motors[1].stop();
                    } else {
                        self.motors[2].stop();
                    }
                }
            }
        } else {
            let md = &mut self.motors[m];
            if md.set_speed == 0 {
                md.target_speed = 0;
                md.actual_speed = 0;
            }
            md.run_state = run_state::IDLE;
            md.regulation_mode = regstate::IDLE;
        }
    }

    // ---- d_output.c: regulation ------------------------------------------------------

    /// `dOutputRegulateMotor`: speed regulation (`dOutputCalculateMotorPosition`) when
    /// REGULATED, else for SYNCHRONE the pair `dOutputMotorSyncStatus` names
    /// (`dOutputSyncMotorPosition`).
    fn regulate_motor(&mut self, m: usize) {
        if self.motors[m].regulated() {
            self.calculate_motor_position(m);
        } else if self.motors[m].synchronised()
            && let Some((one, two)) = self.motor_sync_status(m)
        {
            self.sync_motor_position(one, two);
        }
    }

    /// `dOutputCalculateMotorPosition`: the speed PID on DeltaCaptureCount against
    /// `TargetSpeed·MAX_CAPTURE_COUNT/INPUT_SCALE_FACTOR` counts per period
    /// ([`FirmwareRegulator::regulate`]); Overloaded is set when the output saturates
    /// (and only `dOutputSetSpeed` clears it).
    fn calculate_motor_position(&mut self, m: usize) {
        let md = &mut self.motors[m];
        let target = (i32::from(md.target_speed) * MAX_CAPTURE_COUNT / INPUT_SCALE_FACTOR) as i16;
        // `(SWORD)(OldPositionError - DeltaCaptureCount)`: the firmware keeps 16 bits of
        // the period's counts (more than 32767 in 101 ms cannot happen on a motor).
        let delta = i32::from(md.delta_capture_count as i16);
        let (out, overloaded) = md.regulator.regulate(delta, i32::from(target));
        if overloaded {
            md.overloaded = 1;
        }
        md.actual_speed = out;
    }

    /// `dOutputMotorSyncStatus`: which pair motor `m` regulates (A: A&B, else A&C; B: B&C;
    /// C: none), or `None`.
    fn motor_sync_status(&self, m: usize) -> Option<(usize, usize)> {
        let sync = |i: usize| self.motors[i].synchronised();
        match m {
            0 if sync(1) => Some((0, 1)),
            0 if sync(2) => Some((0, 2)),
            // B pairs with C whether or not A is synchronised too (the firmware's test of
            // A changes nothing).
            1 if sync(2) => Some((1, 2)),
            _ => None,
        }
    }

    /// The partner lookup `dOutputSyncTachoLimitControl`, `dOutputResetSyncMotors` and
    /// `dOutputRampDownSynch` share (A: B then C; B: A then C; C: A then B).
    fn sync_partner(&self, m: usize) -> Option<usize> {
        let sync = |i: usize| self.motors[i].synchronised();
        let order: [usize; 2] = match m {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        };
        order.into_iter().find(|&i| sync(i))
    }

    /// `dOutputSyncMotorPosition` (1.29, `SWORD` arithmetic): the block-count difference
    /// plus the accumulated turn offset, bounded to ±500, through P, I (accumulator bounded
    /// to ±900) and D; a quarter of the sum is taken from motor one's TargetSpeed and added
    /// to motor two's, each bounded to ±100 (and to its own |TargetSpeed| when turning).
    fn sync_motor_position(&mut self, one: usize, two: usize) {
        let (o, t) = (&self.motors[one], &self.motors[two]);
        let mut dif = o.block_tacho_count.wrapping_sub(t.block_tacho_count);
        let (o_turn, o_target) = (i32::from(o.turn_parameter), i32::from(o.target_speed));
        let (t_turn, t_target) = (i32::from(t.turn_parameter), i32::from(t.target_speed));
        let temp_turn = if o_turn != 0 {
            if o.block_tacho_count != 0 || t.block_tacho_count != 0 {
                if o_target >= 0 {
                    if o_turn > 0 {
                        t_turn * t_target / 100
                    } else {
                        o_turn * o_target / 100
                    }
                } else if o_turn > 0 {
                    o_turn * -o_target / 100
                } else {
                    t_turn * -t_target / 100
                }
            } else {
                o_turn
            }
        } else {
            0
        };
        let gains = (
            i32::from(o.regulator.reg_p) / REG_CONST_DIV,
            i32::from(o.regulator.reg_i) / REG_CONST_DIV,
            i32::from(o.regulator.reg_d) / REG_CONST_DIV,
        );
        let s = &mut self.sync;
        s.turn_parameter = s
            .turn_parameter
            .wrapping_add((temp_turn * MAX_CAPTURE_COUNT / INPUT_SCALE_FACTOR) * 2);
        dif = dif.wrapping_add(s.turn_parameter);
        dif = bound(dif, 500);
        s.tacho_dif = dif;
        let dif16 = i32::from(dif as i16);
        let p_value = i32::from((dif16 * gains.0) as i16);
        let d_value = i32::from(((dif16 - i32::from(s.old_error)) * gains.2) as i16);
        s.old_error = dif as i16;
        let mut acc = i32::from((i32::from(s.acc_error) + dif16) as i16);
        acc = bound(acc, 900);
        s.acc_error = acc as i16;
        let i_value = i32::from((acc * gains.1) as i16);
        let correction = i32::from(((p_value + i_value + d_value) / 4) as i16);

        let limit_to_target = |speed: i32, target: i32| -> i32 {
            if target > 0 {
                if speed > target {
                    target
                } else if speed < -target {
                    -target
                } else {
                    speed
                }
            } else if speed < target {
                target
            } else if speed > -target {
                -target
            } else {
                speed
            }
        };
        let mut speed_one = bound(i32::from((o_target - correction) as i16), 100);
        if o_turn != 0 {
            speed_one = limit_to_target(speed_one, o_target);
        }
        let mut speed_two = bound(i32::from((t_target + correction) as i16), 100);
        if o_turn != 0 {
            speed_two = limit_to_target(speed_two, t_target);
        }
        self.motors[one].actual_speed = speed_one as i8;
        self.motors[two].actual_speed = speed_two as i8;
    }

    /// `dOutputSyncTachoLimitControl`: a synchronised pair stops together (both RunStates
    /// IDLE) when the leading motor (turning) or either motor (straight) reaches its count
    /// to run; when turning, the other motor's counts are copied from the leader. A
    /// synchronised motor without a partner never stops at its limit.
    fn sync_tacho_limit_control(&mut self, m: usize) {
        let Some(other) = self.sync_partner(m) else {
            return;
        };
        let (one, two) = (m, other);
        let o = self.motors[one].clone();
        let t = self.motors[two].clone();
        let mut stop = false;
        let mut copy: Option<(usize, usize)> = None; // (from, to)
        if o.turn_parameter != 0 {
            if o.turn_parameter > 0 {
                if t.target_speed >= 0 {
                    if t.current_capture_count >= t.tacho_count_to_run {
                        stop = true;
                        copy = Some((two, one));
                    }
                } else if o.current_capture_count <= o.tacho_count_to_run {
                    stop = true;
                    copy = Some((one, two));
                }
            } else if o.target_speed >= 0 {
                if o.current_capture_count >= o.tacho_count_to_run {
                    stop = true;
                    copy = Some((one, two));
                }
            } else if t.current_capture_count <= t.tacho_count_to_run {
                stop = true;
                copy = Some((two, one));
            }
        } else if o.set_speed > 0 {
            stop = o.current_capture_count >= o.tacho_count_to_run
                || t.current_capture_count >= t.tacho_count_to_run;
        } else if o.set_speed < 0 {
            stop = o.current_capture_count <= o.tacho_count_to_run
                || t.current_capture_count <= t.tacho_count_to_run;
        }
        if stop {
            self.motors[one].run_state = run_state::IDLE;
            self.motors[two].run_state = run_state::IDLE;
        }
        if let Some((from, to)) = copy {
            let (c, r) = (
                self.motors[from].current_capture_count,
                self.motors[from].tacho_count_to_run,
            );
            self.motors[to].current_capture_count = c;
            self.motors[to].tacho_count_to_run = r;
        }
    }

    /// `dOutputResetSyncMotors`: with a partner, both motors' CurrentCaptureCount and
    /// count to run to 0; otherwise this motor's.
    fn reset_sync_motors(&mut self, m: usize) {
        let targets: Vec<usize> = match self.sync_partner(m) {
            Some(other) => vec![m, other],
            None => vec![m],
        };
        for i in targets {
            self.motors[i].current_capture_count = 0;
            self.motors[i].tacho_count_to_run = 0;
        }
    }

    /// `dOutputRampDownSynch`: while a turning pair ramps down, the partner's TargetSpeed
    /// follows toward 0 when its ActualSpeed has the wrong sign.
    fn ramp_down_synch(&mut self, m: usize) {
        let Some(two) = self.sync_partner(m) else {
            return;
        };
        let o = &self.motors[m];
        if o.turn_parameter == 0 {
            return;
        }
        let forward = o.target_speed >= 0;
        let t = &mut self.motors[two];
        if forward {
            if t.actual_speed < 0 {
                t.target_speed = t.target_speed.wrapping_sub(1);
            }
        } else if t.actual_speed > 0 {
            t.target_speed = t.target_speed.wrapping_add(1);
        }
    }
}
