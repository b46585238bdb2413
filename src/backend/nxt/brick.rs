//! A real NXT brick over any [`Transport`]: the client that sends a command and decodes
//! its reply (timing every round trip), and [`NxtBackend`], the [`Backend`] the engine
//! drives, so that every experiment runs on a brick unchanged.

use std::time::{Duration, Instant};

use super::codec::{self, Command, OUTPUT_MODULE_ID, Reply, iomap};
use super::serial::{LinkError, Transport};
use crate::backend::{
    Backend, BackendError, BackendInfo, FirmwareVersion, ModeBits, OutputCommand, Port, PortState,
    RegulationMode, RunState,
};

/// Time-out of a reply: the RWTH toolbox's default (Bluetooth can take 30 ms and more).
pub const REPLY_TIMEOUT: Duration = Duration::from_millis(1000);

/// How many reads wait for a reset of the RotationCount to be applied (1 ms apart).
const RESET_POLLS: usize = 50;

/// How often the brick is told to stay awake.
const KEEPALIVE_EVERY: Duration = Duration::from_secs(30);

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub enum NxtError {
    #[error("{command}: {source}")]
    Link {
        command: &'static str,
        #[source]
        source: LinkError,
    },
    #[error("{command}: {source}")]
    Codec {
        command: &'static str,
        #[source]
        source: codec::CodecError,
    },
    #[error("{command}: unexpected reply {reply:?}")]
    Unexpected {
        command: &'static str,
        reply: String,
    },
}

/// Round-trip times, in milliseconds: median and 99th percentile.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RttStats {
    pub rtt_ms_p50: f64,
    pub rtt_ms_p99: f64,
    pub count: usize,
    /// Dead-man limits a motor reached although its commands kept coming (re-armed at
    /// once; each is a brief coast in the record). Always 0 from the client alone.
    pub deadman_trips: u64,
}

/// The brick's commands, written once on top of any transport.
pub struct NxtClient {
    transport: Box<dyn Transport>,
    timeout: Duration,
    rtt_ms: Vec<f64>,
}

impl NxtClient {
    pub fn new(transport: Box<dyn Transport>) -> NxtClient {
        NxtClient {
            transport,
            timeout: REPLY_TIMEOUT,
            rtt_ms: Vec::new(),
        }
    }

    /// The transport's name.
    pub fn name(&self) -> String {
        self.transport.name()
    }

    /// Set the reply time-out.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// Send `cmd` and wait for its reply.
    pub fn call(&mut self, cmd: &Command) -> Result<Reply, NxtError> {
        let command = cmd.name();
        let telegram = cmd
            .encode(true)
            .map_err(|source| NxtError::Codec { command, source })?;
        // A reply that came after its time-out must not be taken for this one's.
        self.transport.discard_input();
        let start = Instant::now();
        self.transport
            .send(&telegram)
            .map_err(|source| NxtError::Link { command, source })?;
        loop {
            let left = self.timeout.saturating_sub(start.elapsed());
            let timeout_ms = self.timeout.as_millis() as u64;
            let bytes = self.transport.recv(left).map_err(|source| NxtError::Link {
                command,
                // The time-out the caller set, not what was left of it.
                source: match source {
                    LinkError::Timeout { path, .. } => LinkError::Timeout { path, timeout_ms },
                    other => other,
                },
            })?;
            match codec::decode_reply(cmd, &bytes) {
                // Still a late reply to an earlier command: skip it.
                Err(codec::CodecError::WrongOpcode { .. }) if !left.is_zero() => continue,
                r => {
                    let rtt = start.elapsed().as_secs_f64() * 1e3;
                    if self.rtt_ms.len() >= 1 << 16 {
                        self.rtt_ms.drain(..1 << 15);
                    }
                    self.rtt_ms.push(rtt);
                    return r.map_err(|source| NxtError::Codec { command, source });
                }
            }
        }
    }

    /// Send `cmd` without asking for a reply (LEGO's advice for a Bluetooth link).
    pub fn send(&mut self, cmd: &Command) -> Result<(), NxtError> {
        let command = cmd.name();
        let telegram = cmd
            .encode(false)
            .map_err(|source| NxtError::Codec { command, source })?;
        self.transport
            .send(&telegram)
            .map_err(|source| NxtError::Link { command, source })
    }

    /// The latest round trip, in ms.
    pub fn last_rtt_ms(&self) -> Option<f64> {
        self.rtt_ms.last().copied()
    }

    /// Round-trip statistics of every command so far.
    pub fn rtt(&self) -> RttStats {
        let mut v = self.rtt_ms.clone();
        let (p50, p99) = crate::stats::p50_p99(&mut v);
        RttStats {
            rtt_ms_p50: p50,
            rtt_ms_p99: p99,
            count: v.len(),
            deadman_trips: 0,
        }
    }
}

/// An NXT brick as a [`Backend`]. Per tick a port costs one round trip (a READ IO MAP of
/// the motor's block: its angle and the PWM the firmware applies) plus, for a motor
/// that runs, one no-reply WRITE IO MAP that sets its
/// output and re-arms its dead-man tacho limit ([`deadman`](super::deadman)); a motor
/// told to coast gets a plain no-reply SETOUTPUTSTATE.
pub struct NxtBackend {
    client: NxtClient,
    commands: [OutputCommand; 3],
    /// Whether each port got its command in the tick under way.
    commanded: [bool; 3],
    /// The firmware regulator's RegP/RegI/RegD of each port, as last set.
    reg_pid: [[u8; 3]; 3],
    /// The last RotationCount read of each port and when, for its speed.
    last_read: [Option<(i32, Instant)>; 3],
    /// The speed of each port between its last two reads, in deg/s.
    speed_dps: [f64; 3],
    /// The dead-man tacho limit each running motor was last sent, in degrees, and when
    /// (`None`: not running, no limit armed).
    armed_deg: [Option<u32>; 3],
    armed_at: [Option<Instant>; 3],
    /// Limits reached while the commands kept coming (see [`RttStats::deadman_trips`]).
    deadman_trips: u64,
    /// The ActualSpeed last read of each port, written back with each command (the
    /// firmware overwrites it within a ms; a read before that sees this, not a 0).
    actual_pwm: [i8; 3],
    /// The control period the commands come at, in s (sizes the dead-man).
    period_s: f64,
    /// The last battery reading, in V (the dead-man's full speed).
    battery_v: f64,
    last_keepalive: Instant,
    /// The firmware's and protocol's versions, read when connecting (`None`: unknown).
    firmware: Option<FirmwareVersion>,
}

fn link_err(e: NxtError) -> BackendError {
    BackendError::Link(e.to_string())
}

impl NxtBackend {
    /// A backend on `transport`; checks that a brick answers.
    pub fn connect(transport: Box<dyn Transport>) -> Result<NxtBackend, BackendError> {
        let mut client = NxtClient::new(transport);
        match client.call(&Command::KeepAlive).map_err(link_err)? {
            Reply::KeepAlive { .. } => {}
            other => {
                return Err(BackendError::Link(format!(
                    "KEEPALIVE: unexpected reply {other:?}"
                )));
            }
        }
        let firmware = read_firmware(&mut client);
        Ok(NxtBackend {
            firmware,
            client,
            commands: [OutputCommand::COAST; 3],
            commanded: [false; 3],
            reg_pid: [[96, 32, 32]; 3],
            last_read: [None; 3],
            speed_dps: [0.0; 3],
            actual_pwm: [0; 3],
            armed_deg: [None; 3],
            armed_at: [None; 3],
            deadman_trips: 0,
            period_s: crate::backend::link::DEFAULT_PERIOD_S,
            // Until it is read: a fresh set of six AA cells, the fastest a motor runs.
            battery_v: 9.6,
            last_keepalive: Instant::now(),
        })
    }

    /// Round-trip statistics.
    pub fn rtt(&self) -> RttStats {
        self.client.rtt()
    }

    /// Motor `port`'s 32-byte block of the output module's IO map.
    fn read_block(&mut self, port: Port) -> Result<codec::MotorBlock, BackendError> {
        let reply = self
            .client
            .call(&Command::ReadIoMap {
                module: OUTPUT_MODULE_ID,
                offset: iomap::BLOCK_LEN * port.index() as u16,
                count: iomap::BLOCK_LEN,
            })
            .map_err(link_err)?;
        let Reply::IoMapRead { data, .. } = reply else {
            return Err(BackendError::Link(format!(
                "READ IO MAP: unexpected reply {reply:?}"
            )));
        };
        codec::MotorBlock::decode(&data)
            .map_err(|e| BackendError::Link(format!("READ IO MAP: {e}")))
    }

    /// Two neighbouring ports (A and B, or B and C) in one READ IO MAP: from the first
    /// block's RotationCount (offset 8) to the second's Overloaded (offset 27), 52 bytes,
    /// within the 55 the firmware gives over USB. Both are taken at the same instant.
    fn read_pair(&mut self, first: Port) -> Result<[codec::MotorBlock; 2], BackendError> {
        const FROM: u16 = iomap::ROTATION_COUNT;
        const TO: u16 = iomap::OVERLOADED + 1;
        let count = iomap::BLOCK_LEN + TO - FROM;
        let reply = self
            .client
            .call(&Command::ReadIoMap {
                module: OUTPUT_MODULE_ID,
                offset: iomap::BLOCK_LEN * first.index() as u16 + FROM,
                count,
            })
            .map_err(link_err)?;
        let Reply::IoMapRead { data, .. } = reply else {
            return Err(BackendError::Link(format!(
                "READ IO MAP: unexpected reply {reply:?}"
            )));
        };
        if data.len() != usize::from(count) {
            return Err(BackendError::Link(format!(
                "READ IO MAP: {} bytes of the two motors' blocks, not {count}",
                data.len()
            )));
        }
        // Each block's bytes 8..28, in a whole block (the counts before it read as 0).
        let block = |at: usize| {
            let mut whole = [0u8; iomap::BLOCK_LEN as usize];
            let (from, to) = (usize::from(FROM), usize::from(TO));
            whole[from..to].copy_from_slice(&data[at..at + to - from]);
            codec::MotorBlock::decode(&whole)
                .map_err(|e| BackendError::Link(format!("READ IO MAP: {e}")))
        };
        Ok([block(0)?, block(usize::from(iomap::BLOCK_LEN))?])
    }

    /// What a port's block says, noted for its speed and its dead-man.
    fn state_of(&mut self, port: Port, b: &codec::MotorBlock) -> PortState {
        self.note_read(port, b.rotation_count);
        self.actual_pwm[port.index()] = b.actual_speed;
        PortState {
            tacho_deg: b.rotation_count,
            actual_pwm_pct: b.actual_speed,
            command: OutputCommand {
                power_pct: b.speed,
                mode: ModeBits(b.mode),
                regulation: RegulationMode::from_code(b.reg_mode),
                run_state: RunState::from_code(b.run_state),
            },
            overloaded: b.overloaded,
        }
    }

    /// Note a port's RotationCount as just read, for its speed.
    fn note_read(&mut self, port: Port, count: i32) {
        let i = port.index();
        let now = Instant::now();
        if let Some((prev, at)) = self.last_read[i] {
            let dt = (now - at).as_secs_f64();
            if dt > 0.0 {
                self.speed_dps[i] = f64::from(count.wrapping_sub(prev)) / dt;
            }
        }
        self.last_read[i] = Some((count, now));
    }

    /// Whether the host has been silent to the motor on port index `i` for half its
    /// dead-man window since it last armed it: long enough that the loop stalled, and
    /// that a motor driven at the speed its power leads to may have run its limit.
    fn silent_half_window(&self, i: usize) -> bool {
        let stalled_s = super::deadman::window_s(self.period_s) / 2.0;
        self.armed_at[i].is_some_and(|at| at.elapsed().as_secs_f64() >= stalled_s)
    }

    /// Before re-arming a motor the host was silent to for half its dead-man window, ask
    /// the firmware what it did meanwhile: a motor it put into IDLE ran its limit while
    /// the loop stalled (`dOutputTachoLimitControl`), and the run is over. The check on
    /// the read side (`read_ports`) does not see a stall that ends between a tick's read
    /// and its command (a process stopped there): that command restarts the motor, since
    /// its run state differs from IDLE (`dOutputSetSpeed`), and the next read finds it
    /// running. One extra round trip, only after a stall.
    fn check_stall_before_arming(&mut self, port: Port) -> Result<(), BackendError> {
        let i = port.index();
        let Some(limit_deg) = self.armed_deg[i] else {
            return Ok(());
        };
        if !self.silent_half_window(i) {
            return Ok(());
        }
        let b = self.read_block(port)?;
        self.state_of(port, &b);
        if RunState::from_code(b.run_state) == RunState::Idle {
            return Err(BackendError::DeadMan { port, limit_deg });
        }
        Ok(())
    }

    /// Send `command` to `port` with its dead-man: one no-reply WRITE IO MAP of the
    /// block's TachoLimit..RegMode (offsets 12..=26) with `UPDATE_RESET_COUNT |
    /// UPDATE_MODE | UPDATE_SPEED | UPDATE_TACHO_LIMIT`, the tacho limit from
    /// [`deadman::travel_deg`](super::deadman::travel_deg). A coast needs no dead-man:
    /// it is a plain SETOUTPUTSTATE.
    fn send_armed(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        use super::deadman::{Drive, travel_deg};
        let runs = command.mode.contains(ModeBits::MOTORON) && command.run_state != RunState::Idle;
        let i = port.index();
        if !runs {
            self.armed_deg[i] = None;
            return self
                .client
                .send(&set_output_cmd(port.index() as u8, command))
                .map_err(link_err);
        }
        self.check_stall_before_arming(port)?;
        let drive = if command.mode.contains(ModeBits::REGULATED)
            && command.regulation == RegulationMode::MotorSpeed
        {
            Drive::Regulated {
                speed_pct: f64::from(command.power_pct),
            }
        } else {
            Drive::Pwm {
                power_pct: f64::from(command.power_pct),
                battery_v: self.battery_v,
            }
        };
        let limit_deg = travel_deg(drive, self.speed_dps[i], self.period_s);
        self.armed_deg[i] = Some(limit_deg);
        self.armed_at[i] = Some(Instant::now());
        let block = codec::MotorBlock {
            tacho_count: 0,
            block_tacho_count: 0,
            rotation_count: 0,
            tacho_limit: limit_deg,
            flags: iomap::UPDATE_RESET_COUNT
                | iomap::UPDATE_MODE
                | iomap::UPDATE_SPEED
                | iomap::UPDATE_TACHO_LIMIT,
            mode: command.mode.0,
            speed: command.power_pct,
            // Written by the firmware every ms (`cOutputUpdateIomap`): what is sent here is
            // overwritten, and until then it is the value last read.
            actual_speed: self.actual_pwm[i],
            reg_p: self.reg_pid[i][0],
            reg_i: self.reg_pid[i][1],
            reg_d: self.reg_pid[i][2],
            run_state: command.run_state as u8,
            reg_mode: command.regulation as u8,
            overloaded: false,
            sync_turn: 0,
        };
        let bytes = block.encode();
        let from = usize::from(iomap::TACHO_LIMIT);
        let to = usize::from(iomap::REG_MODE) + 1;
        self.client
            .send(&Command::WriteIoMap {
                module: OUTPUT_MODULE_ID,
                offset: iomap::BLOCK_LEN * port.index() as u16 + iomap::TACHO_LIMIT,
                data: bytes[from..to].to_vec(),
            })
            .map_err(link_err)
    }

    /// The client, for commands the trait does not cover.
    pub fn client_mut(&mut self) -> &mut NxtClient {
        &mut self.client
    }
}

/// The brick's firmware and protocol versions, or `None` when it does not answer
/// GETFIRMWAREVERSION as it should (not fatal: the sidecar then says unknown).
fn read_firmware(client: &mut NxtClient) -> Option<FirmwareVersion> {
    match client.call(&Command::GetFirmwareVersion) {
        Ok(Reply::FirmwareVersion { protocol, firmware }) => {
            Some(FirmwareVersion::from_reply(firmware, protocol))
        }
        _ => None,
    }
}

impl Drop for NxtBackend {
    /// The last way out (a panic that unwound past the engine, a program that forgot):
    /// tell the brick to coast all motors, without waiting for an answer.
    fn drop(&mut self) {
        let _ = self
            .client
            .send(&set_output_cmd(0xFF, &OutputCommand::COAST));
    }
}

fn set_output_cmd(port: u8, c: &OutputCommand) -> Command {
    Command::SetOutputState {
        port,
        power: c.power_pct,
        mode: c.mode.0,
        regulation: c.regulation as u8,
        turn_ratio: 0,
        run_state: c.run_state as u8,
        tacho_limit: 0,
    }
}

impl Backend for NxtBackend {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            name: self.client.name(),
            profile: None,
            simulated: false,
            firmware: self.firmware.clone(),
        }
    }

    fn advance_to(&mut self, _t_s: f64) -> Result<(), BackendError> {
        // Time passes by itself on a brick; keep it from falling asleep.
        if self.last_keepalive.elapsed() >= KEEPALIVE_EVERY {
            self.client.send(&Command::KeepAlive).map_err(link_err)?;
            self.last_keepalive = Instant::now();
        }
        Ok(())
    }

    fn read_port(&mut self, port: Port) -> Result<PortState, BackendError> {
        // The motor's IO-map block, in one round trip: RotationCount (the angle; the
        // dead-man resets TachoCount), and ActualSpeed, the PWM the firmware really
        // applies. GETOUTPUTSTATE would give the set-point power instead, which is not
        // what is applied under speed regulation, while the idle control ramps a stopped
        // motor down, in HOLD, or after a tacho limit (`dOutputMotorIdleControl`).
        let b = self.read_block(port)?;
        Ok(self.state_of(port, &b))
    }

    fn read_ports(&mut self, ports: &[Port], out: &mut Vec<PortState>) -> Result<(), BackendError> {
        out.clear();
        // Neighbours (B and C, the cross-coupled pair) in one round trip.
        if let [a, b] = *ports
            && b.index() == a.index() + 1
        {
            let [ba, bb] = self.read_pair(a)?;
            out.push(self.state_of(a, &ba));
            out.push(self.state_of(b, &bb));
        } else {
            for &p in ports {
                out.push(self.read_port(p)?);
            }
        }
        // A motor the loop runs that the firmware put into IDLE ran its dead-man limit
        // (`dOutputTachoLimitControl`). If the host was silent for half the dead-man's
        // window, the loop stalled: the run is over. If not, the limit was too short for
        // the motion (a motor sped up by hand, say): counted, and re-armed by this tick's
        // command (the firmware restarts a motor whose run state changes).
        for (&p, st) in ports.iter().zip(out.iter()) {
            let i = p.index();
            if let Some(limit_deg) = self.armed_deg[i]
                && st.command.run_state == RunState::Idle
            {
                if self.silent_half_window(i) {
                    return Err(BackendError::DeadMan { port: p, limit_deg });
                }
                // This tick's command or `end_tick` re-arms it.
                self.deadman_trips += 1;
            }
        }
        Ok(())
    }

    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        self.send_armed(port, command)?;
        self.commands[port.index()] = *command;
        self.commanded[port.index()] = true;
        Ok(())
    }

    fn set_command_period(&mut self, period_s: f64) {
        if period_s.is_finite() && period_s > 0.0 {
            self.period_s = period_s;
        }
    }

    fn end_tick(&mut self) -> Result<(), BackendError> {
        // Re-arm the dead-man of every motor that runs and got no command this tick.
        for port in Port::ALL {
            let i = port.index();
            let c = self.commands[i];
            let runs = c.mode.contains(ModeBits::MOTORON) && c.run_state != RunState::Idle;
            if runs && !self.commanded[i] {
                self.send_armed(port, &c)?;
            }
        }
        self.commanded = [false; 3];
        Ok(())
    }

    fn reset_tacho(&mut self, port: Port) -> Result<(), BackendError> {
        // RotationCount is the angle nxtscope reads (NXC's MotorRotationCount).
        match self
            .client
            .call(&Command::ResetMotorPosition {
                port: port.index() as u8,
                relative: false,
            })
            .map_err(link_err)?
        {
            Reply::Ok => {}
            other => {
                return Err(BackendError::Link(format!(
                    "RESETMOTORPOSITION: unexpected reply {other:?}"
                )));
            }
        }
        // The command only sets UPDATE_RESET_ROTATION_COUNT (`c_cmd.c`); the output
        // module applies and clears it at its next 1 ms cycle (`cOutputCtrl`). A read
        // that comes sooner (a fast link) would still see the old count: wait until the
        // flag is cleared.
        for _ in 0..RESET_POLLS {
            let b = self.read_block(port)?;
            if b.flags & iomap::UPDATE_RESET_ROTATION_COUNT == 0 {
                self.last_read[port.index()] = None;
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Err(BackendError::Link(format!(
            "RESETMOTORPOSITION: port {port}'s RotationCount was not reset within {RESET_POLLS} reads"
        )))
    }

    fn battery_v(&mut self) -> Result<f64, BackendError> {
        match self
            .client
            .call(&Command::GetBatteryLevel)
            .map_err(link_err)?
        {
            Reply::Battery { millivolts } => {
                let v = f64::from(millivolts) / 1000.0;
                if v > 0.0 {
                    self.battery_v = v;
                }
                Ok(v)
            }
            other => Err(BackendError::Link(format!(
                "GETBATTERYLEVEL: unexpected reply {other:?}"
            ))),
        }
    }

    fn set_regulator_pid(&mut self, port: Port, pid: [u8; 3]) -> Result<(), BackendError> {
        // Read the motor's block, set the gains and UPDATE_PID_VALUES, and write back
        // Flags..RegD only (offsets 18..=24): writing the whole block would write the
        // TachoLimit again, and a limit still pending (its flag read back with it) would
        // be added twice (`dOutputSetTachoLimit` accumulates).
        let mut block = self.read_block(port)?;
        block.reg_p = pid[0];
        block.reg_i = pid[1];
        block.reg_d = pid[2];
        self.reg_pid[port.index()] = pid;
        block.flags |= iomap::UPDATE_PID_VALUES;
        let (from, to) = (usize::from(iomap::FLAGS), usize::from(iomap::REG_D) + 1);
        match self
            .client
            .call(&Command::WriteIoMap {
                module: OUTPUT_MODULE_ID,
                offset: iomap::BLOCK_LEN * port.index() as u16 + iomap::FLAGS,
                data: block.encode()[from..to].to_vec(),
            })
            .map_err(link_err)?
        {
            Reply::IoMapWritten { .. } => Ok(()),
            other => Err(BackendError::Link(format!(
                "WRITE IO MAP: unexpected reply {other:?}"
            ))),
        }
    }

    fn link_stats(&self) -> Option<RttStats> {
        Some(RttStats {
            deadman_trips: self.deadman_trips,
            ..self.client.rtt()
        })
    }

    fn last_rtt_ms(&self) -> Option<f64> {
        self.client.last_rtt_ms()
    }

    fn stop_all(&mut self) -> Result<(), BackendError> {
        // A coast alone lets the firmware's idle control ramp the PWM down by 1 % a ms
        // (`dOutputMotorIdleControl`: up to 0.1 s of drive from 100 %). Power 0 RUNNING
        // first (`dOutputSetSpeed` → HOLD: the duty is 0 at the next ms, braked), then
        // the coast, one telegram each for all ports (0xFF), the coast with a reply: the
        // stop is confirmed. The brake's own failure shows in the coast's.
        let _ = self.client.send(&set_output_cmd(
            0xFF,
            &OutputCommand {
                power_pct: 0,
                mode: ModeBits::MOTORON | ModeBits::BRAKE,
                regulation: RegulationMode::Idle,
                run_state: RunState::Running,
            },
        ));
        self.armed_deg = [None; 3];
        let reply = self
            .client
            .call(&set_output_cmd(0xFF, &OutputCommand::COAST))
            .map_err(link_err)?;
        self.commands = [OutputCommand::COAST; 3];
        match reply {
            Reply::Ok => Ok(()),
            other => Err(BackendError::Link(format!(
                "SETOUTPUTSTATE: unexpected reply {other:?}"
            ))),
        }
    }
}
