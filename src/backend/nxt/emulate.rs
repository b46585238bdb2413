//! The virtual brick (`nxtscope emulate`): the stock NXT firmware's output module
//! ([`firmware`](super::firmware), v1.29 as its source defines it) driving the simulated
//! motors ([`SimBrick`], used as the physics only), behind the real NXT protocol on a
//! pseudo-terminal with Bluetooth framing, so that the serial backend and everything on it
//! run end to end without a brick.
//!
//! Every millisecond the firmware reads the encoder counts the physics made, runs its
//! cycle (update flags, run states, regulation) and hands the output stage a PWM duty,
//! which drives the physics for the next millisecond. Telegrams act on the output
//! module's IO map as `c_cmd.c` does (SETOUTPUTSTATE and RESETMOTORPOSITION set fields and
//! update flags; WRITE IO MAP writes any byte range), and the replies read the firmware's
//! own counters: TachoCount, BlockTachoCount and RotationCount each have their own reset.
//! Time passes whether or not a telegram arrives, so a motor whose host went silent still
//! reaches its tacho limit. A [`LinkProfile`] adds the reply delay of a USB or Bluetooth
//! link; fault switches drop the link, answer garbage or cut replies short. The brick
//! stays up across clients: it keeps the terminal's other side open, so a second program
//! can connect after the first one exits.

use std::fmt;
use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::codec::{
    self, BtDeframer, Command, DeviceInfo, MotorBlock, OUTPUT_MODULE_ID, OutputState, Reply,
    Status, bt_frame, telegram,
};
use super::firmware::{Drive, OutputModule};
use super::serial::{set_raw, wait_readable};
use crate::backend::sim::{SIM_STEP_S, SimBrick, SimConfig, SimError};
use crate::backend::{Backend, ModeBits, OutputCommand, Port, RegulationMode, RunState};

/// Opcode of RC_UPDATE_RESET_COUNT, a direct command of the 1.29 firmware (`c_cmd.iom`'s
/// 34th RC opcode) that sets `UPDATE_RESET_COUNT` for one port. The codec does not know
/// it; the virtual brick answers it as the firmware does.
pub const UPDATE_RESET_COUNT_OPCODE: u8 = 0x21;

/// The most IO map bytes one READ IO MAP returns over Bluetooth: `c_comm.c` caps the
/// count at the BT buffer (128) less 9 before the loader checks the bounds.
const IOMAP_READ_CAP_BT: usize = 128 - 9;

/// How long the server waits for a byte before it lets the brick's time catch up.
const IDLE_TICK: Duration = Duration::from_millis(10);

/// The link the virtual brick behaves like: the delay it adds before each reply. A
/// telegram that asks for no reply gets none and pays nothing.
///
/// # Where the figures come from
/// - **Bluetooth, 30 ms.** The NXT's BlueCore chip costs about 30 ms each time it switches
///   from receiving to sending, which is why LEGO's Bluetooth Developer Kit advises "no
///   reply" telegrams where possible. The RWTH Mindstorms NXT Toolbox's troubleshooting
///   notes quote it ("this lag can be expected to not exceed 30ms at most, as stated in
///   the official Mindstorms protocol documentation",
///   <https://www.mindstorms.rwth-aachen.de/documents/downloads/doc/troubleshooting.html>,
///   which also reports rare stalls of seconds on Windows). Measured in practice: dropping
///   one of three direct commands of a digital-sensor query over Bluetooth saves
///   "roughly 30ms" (nxt-python issue #11,
///   <https://github.com/schodet/nxt-python/issues/11>).
/// - **USB, 3 ms.** No brick-side switching cost; a reply waits for the firmware's 1 ms
///   cycle and the next 1 ms USB frame. The one published measurement is coarser:
///   nxt-python issue #10 (<https://github.com/schodet/nxt-python/issues/10>) reports a
///   sensor query (several round trips) taking ~10–20 ms over USB against ~100–150 ms
///   over Bluetooth, about a tenth of Bluetooth's ~30 ms per reply. Treat it as an
///   estimate and measure the real link (`nxtscope probe`, the RTT statistics).
/// - **Ideal, 0 ms**: the pseudo-terminal as it is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LinkProfile {
    #[default]
    Ideal,
    Usb,
    Bluetooth,
}

impl LinkProfile {
    /// The names [`LinkProfile::from_str`] accepts.
    pub const NAMES: [&'static str; 3] = ["ideal", "usb", "bluetooth"];

    /// The delay the brick adds before a reply (see the type's documentation).
    pub fn reply_delay(self) -> Duration {
        match self {
            LinkProfile::Ideal => Duration::ZERO,
            LinkProfile::Usb => Duration::from_millis(3),
            LinkProfile::Bluetooth => Duration::from_millis(30),
        }
    }
}

impl fmt::Display for LinkProfile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LinkProfile::Ideal => "ideal",
            LinkProfile::Usb => "usb",
            LinkProfile::Bluetooth => "bluetooth",
        })
    }
}

/// A link profile name that is none of [`LinkProfile::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown link profile '{0}': known profiles are ideal, usb, bluetooth")]
pub struct UnknownLinkProfile(pub String);

impl FromStr for LinkProfile {
    type Err = UnknownLinkProfile;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ideal" => Ok(LinkProfile::Ideal),
            "usb" => Ok(LinkProfile::Usb),
            "bluetooth" | "bt" => Ok(LinkProfile::Bluetooth),
            _ => Err(UnknownLinkProfile(s.to_string())),
        }
    }
}

/// How the virtual brick behaves.
#[derive(Debug, Clone, Default)]
pub struct EmulatorConfig {
    pub sim: SimConfig,
    /// The link's reply delay ([`LinkProfile::reply_delay`]).
    pub link_profile: LinkProfile,
    /// Extra delay before each reply, on top of the link profile's (changeable while
    /// serving through [`Emulator::latency_handle`]).
    pub latency: Duration,
    /// Stop answering after this many telegrams (the link drops).
    pub drop_after: Option<u64>,
    /// Answer garbage after this many telegrams.
    pub garbage_after: Option<u64>,
    /// Cut replies short (to half) after this many telegrams.
    pub truncate_after: Option<u64>,
}

/// Why the virtual brick could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum EmulateError {
    #[error("cannot open a pseudo-terminal: {0}")]
    Pty(nix::Error),
    #[error("cannot find the pseudo-terminal's name: {0}")]
    Name(std::io::Error),
    #[error("cannot make the link {}: {source}", .path.display())]
    Link {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("pseudo-terminal I/O: {0}")]
    Io(#[from] std::io::Error),
}

/// Where the brick's time comes from.
#[derive(Debug, Clone, Copy)]
enum Clock {
    /// Wall-clock time since the brick was built, as a real brick lives.
    Wall(Instant),
    /// Only [`VirtualBrick::advance_ms`] moves time (for tests).
    Manual,
}

/// The virtual brick itself, without a link: telegram in, reply out, with the firmware's
/// output module and the simulated motors behind it. The pseudo-terminal server
/// ([`Emulator`]) and the fake USB device both serve one.
pub struct VirtualBrick {
    sim: SimBrick,
    firmware: OutputModule,
    config: EmulatorConfig,
    clock: Clock,
    /// Firmware cycles run so far (the brick's time in ms).
    now_ms: u64,
    /// The encoder count each motor had at the last cycle.
    encoder: [i32; 3],
    telegrams: u64,
}

/// A virtual brick on a pseudo-terminal.
pub struct Emulator {
    master: File,
    _slave: OwnedFd,
    path: PathBuf,
    brick: VirtualBrick,
    /// The extra reply delay, in microseconds, read before each reply.
    latency_us: Arc<AtomicU64>,
}

impl Emulator {
    /// Open the pseudo-terminal and build the brick; its clock starts now.
    pub fn open(config: EmulatorConfig) -> Result<Emulator, EmulateError> {
        let pty = nix::pty::openpty(None, None).map_err(EmulateError::Pty)?;
        // Raw on the brick's side too, so no line discipline touches a byte even before a
        // client sets its own mode; and kept open, so that the link outlives clients.
        set_raw(&pty.slave).map_err(EmulateError::Pty)?;
        let path = std::fs::read_link(format!("/proc/self/fd/{}", pty.slave.as_raw_fd()))
            .map_err(EmulateError::Name)?;
        let latency_us = Arc::new(AtomicU64::new(
            u64::try_from(config.latency.as_micros()).unwrap_or(u64::MAX),
        ));
        let brick = VirtualBrick::new(config)?;
        Ok(Emulator {
            master: File::from(pty.master),
            _slave: pty.slave,
            path,
            brick,
            latency_us,
        })
    }

    /// The pseudo-terminal a client opens, e.g. `/dev/pts/3`.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The virtual brick behind the link.
    pub fn brick(&self) -> &VirtualBrick {
        &self.brick
    }

    /// The virtual brick behind the link, to look at or change.
    pub fn brick_mut(&mut self) -> &mut VirtualBrick {
        &mut self.brick
    }

    /// The simulated motors (the physics; the firmware's view is [`VirtualBrick::output`]).
    pub fn sim(&self) -> &SimBrick {
        self.brick.sim()
    }

    /// The simulated motors, to look at or change (e.g. hold a wheel).
    pub fn sim_mut(&mut self) -> &mut SimBrick {
        self.brick.sim_mut()
    }

    /// The extra reply delay in microseconds (initially [`EmulatorConfig::latency`]),
    /// shared with the serve loop, which reads it before each reply: store into it to
    /// change the latency while serving.
    pub fn latency_handle(&self) -> Arc<AtomicU64> {
        Arc::clone(&self.latency_us)
    }

    /// One request: its reply telegram, or `None` when none is wanted.
    pub fn handle(&mut self, telegram: &[u8]) -> Option<Vec<u8>> {
        self.brick.handle(telegram)
    }

    /// The delay before a reply: the link profile's plus the extra latency.
    fn reply_delay(&self) -> Duration {
        self.brick.config.link_profile.reply_delay()
            + Duration::from_micros(self.latency_us.load(Ordering::Relaxed))
    }

    /// Serve telegrams until `stop` is set. The brick's time follows the wall clock while
    /// waiting, so the firmware keeps running when no telegram comes; when serving stops,
    /// the brick is brought up to now and any update flags still pending are applied.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), EmulateError> {
        let mut deframer = BtDeframer::default();
        let mut buf = [0u8; 512];
        let mut last_byte = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            self.brick.advance_to_wall_time();
            if !wait_readable(&self.master, Instant::now() + IDLE_TICK)? {
                // A client that left mid-telegram must not confuse the next one.
                if last_byte.elapsed() > Duration::from_secs(1) {
                    deframer = BtDeframer::default();
                }
                continue;
            }
            let n = match self.master.read(&mut buf) {
                Ok(n) => n,
                Err(e) if e.raw_os_error() == Some(nix::libc::EIO) => {
                    std::thread::sleep(Duration::from_millis(20));
                    continue;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            };
            last_byte = Instant::now();
            deframer.push(&buf[..n]);
            loop {
                let telegram = match deframer.next_telegram() {
                    Ok(Some(t)) => t,
                    Ok(None) => break,
                    // Garbage framing: dropped, as the brick would.
                    Err(_) => continue,
                };
                self.brick.telegrams += 1;
                let count = self.brick.telegrams;
                let after = |n: Option<u64>| n.is_some_and(|n| count > n);
                if after(self.brick.config.drop_after) {
                    continue;
                }
                let reply = self.brick.handle(&telegram);
                let Some(reply) = reply else { continue };
                let delay = self.reply_delay();
                if !delay.is_zero() {
                    std::thread::sleep(delay);
                }
                let out = if after(self.brick.config.garbage_after) {
                    bt_frame(&[0x55, 0xAA, 0x13])
                } else if after(self.brick.config.truncate_after) {
                    bt_frame(&reply[..reply.len().div_ceil(2)])
                } else {
                    bt_frame(&reply)
                };
                self.master.write_all(&out)?;
            }
        }
        // Handed back up to date: the cycles up to now, and what the last telegrams
        // wrote applied (a real brick applies it within its next millisecond).
        self.brick.advance_to_wall_time();
        if self.brick.firmware.flags_pending() {
            self.brick.step_ms();
        }
        Ok(())
    }
}

impl VirtualBrick {
    /// Build the brick (firmware just powered on, motors at rest); its clock is the wall
    /// clock from now on.
    pub fn new(config: EmulatorConfig) -> Result<VirtualBrick, EmulateError> {
        VirtualBrick::with_clock(config, Clock::Wall(Instant::now()))
    }

    /// Build the brick with a manual clock: time passes only by
    /// [`VirtualBrick::advance_ms`], whatever the wall clock does (for tests).
    pub fn with_manual_clock(config: EmulatorConfig) -> Result<VirtualBrick, EmulateError> {
        VirtualBrick::with_clock(config, Clock::Manual)
    }

    fn with_clock(config: EmulatorConfig, clock: Clock) -> Result<VirtualBrick, EmulateError> {
        let sim = SimBrick::new(config.sim.clone())?;
        let mut brick = VirtualBrick {
            sim,
            firmware: OutputModule::new(),
            config,
            clock,
            now_ms: 0,
            encoder: [0; 3],
            telegrams: 0,
        };
        for port in Port::ALL {
            brick.encoder[port.index()] = brick.encoder_count(port);
        }
        Ok(brick)
    }

    /// The simulated motors (the physics: the firmware's PWM in, the true angle out).
    pub fn sim(&self) -> &SimBrick {
        &self.sim
    }

    /// The simulated motors, to look at or change (e.g. hold a wheel).
    pub fn sim_mut(&mut self) -> &mut SimBrick {
        &mut self.sim
    }

    /// How the brick behaves.
    pub fn config(&self) -> &EmulatorConfig {
        &self.config
    }

    /// The firmware's output module (IO map and motor data).
    pub fn firmware(&self) -> &OutputModule {
        &self.firmware
    }

    /// The firmware's view of `port`: its block of the output module's IO map, as READ IO
    /// MAP returns it.
    pub fn output(&self, port: Port) -> MotorBlock {
        self.firmware.block(port)
    }

    /// What the output stage applies to `port` now: PWM duty and brake bit.
    pub fn drive(&self, port: Port) -> Drive {
        self.firmware.drive(port)
    }

    /// The brick's time: firmware cycles run so far, in ms.
    pub fn now_ms(&self) -> u64 {
        self.now_ms
    }

    /// Run `ms` firmware cycles (and the physics with them), whatever the clock.
    pub fn advance_ms(&mut self, ms: u64) {
        for _ in 0..ms {
            self.step_ms();
        }
    }

    /// With the wall clock, run the cycles up to now (nothing with a manual clock).
    pub fn advance_to_wall_time(&mut self) {
        if let Clock::Wall(start) = self.clock {
            let due = u64::try_from(start.elapsed().as_millis()).unwrap_or(u64::MAX);
            while self.now_ms < due {
                self.step_ms();
            }
        }
    }

    /// The encoder's count: the true angle in whole degrees (the quadrature encoder
    /// counts every degree, 360 a turn).
    fn encoder_count(&self, port: Port) -> i32 {
        // Saturating cast: a finite angle of any size gives a count, never a panic.
        self.sim.true_angle_deg(port).floor() as i32
    }

    /// One millisecond: the firmware's cycle on the counts the motors made in the last
    /// one, then the physics under the PWM it applies.
    fn step_ms(&mut self) {
        let mut counts = [0i32; 3];
        for port in Port::ALL {
            let i = port.index();
            let c = self.encoder_count(port);
            counts[i] = c.wrapping_sub(self.encoder[i]);
            self.encoder[i] = c;
        }
        let drives = self.firmware.ms(counts);
        for port in Port::ALL {
            let d = drives[port.index()];
            let command = if d.pwm == 0 && !d.brake {
                OutputCommand::COAST
            } else {
                OutputCommand {
                    // The AVR takes a duty of at most 100 %.
                    power_pct: d.pwm.clamp(-100, 100),
                    mode: if d.brake {
                        ModeBits::MOTORON | ModeBits::BRAKE
                    } else {
                        ModeBits::MOTORON
                    },
                    regulation: RegulationMode::Idle,
                    run_state: RunState::Running,
                }
            };
            // In range by construction: the simulator cannot refuse it.
            let _ = self.sim.set_output(port, &command);
            // The simulator's own regulator is not used (the firmware regulates); its
            // gains mirror the firmware's, so that `sim()` shows the gains in effect.
            let fw = self.firmware.motor(port).regulator;
            let r = self.sim.regulator_mut(port);
            (r.reg_p, r.reg_i, r.reg_d) = (fw.reg_p, fw.reg_i, fw.reg_d);
        }
        let next = self.now_ms + 1;
        let _ = self.sim.advance_to(next as f64 * SIM_STEP_S);
        self.now_ms = next;
    }

    /// One request: its reply telegram, or `None` when none is wanted. The brick first
    /// catches up with the wall clock; what the telegram writes to the output module is
    /// applied at the next firmware cycle.
    pub fn handle(&mut self, telegram: &[u8]) -> Option<Vec<u8>> {
        self.advance_to_wall_time();
        if let [
            ty @ (telegram::DIRECT | telegram::DIRECT_NO_REPLY),
            UPDATE_RESET_COUNT_OPCODE,
            rest @ ..,
        ] = telegram
        {
            return self.update_reset_count(*ty == telegram::DIRECT, rest);
        }
        let (cmd, wanted) = match Command::decode(telegram) {
            Ok(x) => x,
            // The firmware's answer to what it cannot parse: 0xBE for an unknown opcode,
            // 0xBF for an insane packet; nothing when no reply was asked for.
            Err(e) => return codec::error_reply(telegram, &e),
        };
        // The brick takes one telegram per 1 ms cycle: flags a previous telegram set are
        // applied before this one writes the output module.
        if writes_outputs(&cmd) && self.firmware.flags_pending() {
            self.step_ms();
        }
        let result = self.execute(&cmd);
        wanted.then(|| codec::encode_reply(&cmd, result.as_ref().map_err(|s| *s)))
    }

    /// RC_UPDATE_RESET_COUNT (`c_cmd.c`, 1.29): `[type, 0x21, port]` sets
    /// `UPDATE_RESET_COUNT`; a port past C is status 0xC0.
    fn update_reset_count(&mut self, wanted: bool, args: &[u8]) -> Option<Vec<u8>> {
        let status = match args {
            [port] => match Self::port(*port) {
                Ok(p) => {
                    if self.firmware.flags_pending() {
                        self.step_ms();
                    }
                    self.firmware.update_reset_count(p);
                    None
                }
                Err(s) => Some(s),
            },
            _ => Some(Status::InsanePacket),
        };
        wanted.then(|| match status {
            None => vec![telegram::REPLY, UPDATE_RESET_COUNT_OPCODE, 0],
            Some(s) => codec::encode_status(UPDATE_RESET_COUNT_OPCODE, s),
        })
    }

    fn port(p: u8) -> Result<Port, Status> {
        match p {
            0 => Ok(Port::A),
            1 => Ok(Port::B),
            2 => Ok(Port::C),
            _ => Err(Status::OutOfRange),
        }
    }

    fn execute(&mut self, cmd: &Command) -> Result<Reply, Status> {
        match cmd {
            Command::StopProgram => Err(Status::NoActiveProgram),
            Command::PlayTone { .. } => Ok(Reply::Ok),
            Command::SetOutputState {
                port,
                power,
                mode,
                regulation,
                turn_ratio,
                run_state,
                tacho_limit,
            } => {
                // The firmware copies any power byte; the virtual brick refuses one past
                // ±100 (0xC0), to catch a client bug.
                if !(-100..=100).contains(power) {
                    return Err(Status::OutOfRange);
                }
                let ports: Vec<Port> = if *port == 0xFF {
                    Port::ALL.to_vec()
                } else {
                    vec![Self::port(*port)?]
                };
                for p in ports {
                    self.firmware.set_output_state(
                        p,
                        *power,
                        *mode,
                        *regulation,
                        *turn_ratio,
                        *run_state,
                        *tacho_limit,
                    );
                }
                Ok(Reply::Ok)
            }
            Command::GetOutputState { port } => self.output_state(*port),
            Command::ResetMotorPosition { port, relative } => {
                self.firmware.reset_position(Self::port(*port)?, *relative);
                Ok(Reply::Ok)
            }
            Command::GetBatteryLevel => {
                let v = self.sim.battery_v().map_err(|_| Status::RequestFailed)?;
                Ok(Reply::Battery {
                    millivolts: (v * 1000.0).round() as u16,
                })
            }
            Command::KeepAlive => Ok(Reply::KeepAlive { sleep_ms: 600_000 }),
            Command::ReadIoMap {
                module,
                offset,
                count,
            } => self.read_iomap(*module, *offset, *count),
            Command::WriteIoMap {
                module,
                offset,
                data,
            } => self.write_iomap(*module, *offset, data),
            Command::GetFirmwareVersion => Ok(Reply::FirmwareVersion {
                protocol: (1, 124),
                firmware: (1, 29),
            }),
            Command::GetDeviceInfo => Ok(Reply::DeviceInfo(DeviceInfo {
                name: "nxtscope-sim".to_string(),
                bt_address: [0x00, 0x16, 0x53, 0x00, 0x00, 0x01],
                signal_strength: 0,
                free_flash: 64_000,
            })),
        }
    }

    /// GETOUTPUTSTATE: RC_GET_OUT_STATE (`c_cmd.c`), the IO map's fields as they are.
    fn output_state(&self, port: u8) -> Result<Reply, Status> {
        let b = self.firmware.block(Self::port(port)?);
        Ok(Reply::OutputState(OutputState {
            port,
            power: b.speed,
            mode: b.mode,
            regulation: b.reg_mode,
            turn_ratio: b.sync_turn,
            run_state: b.run_state,
            tacho_limit: b.tacho_limit,
            tacho_count: b.tacho_count,
            block_tacho_count: b.block_tacho_count,
            rotation_count: b.rotation_count,
        }))
    }

    /// READ IO MAP of the output module (another module: 0x90; out of the map: 0x91), at
    /// most what one Bluetooth reply carries.
    fn read_iomap(&self, module: u32, offset: u16, count: u16) -> Result<Reply, Status> {
        if module != OUTPUT_MODULE_ID {
            return Err(Status::System(0x90));
        }
        let n = usize::from(count).min(IOMAP_READ_CAP_BT);
        let data = self
            .firmware
            .read_iomap(usize::from(offset), n)
            .map_err(|_| Status::System(0x91))?;
        Ok(Reply::IoMapRead {
            module,
            data: data.to_vec(),
        })
    }

    /// WRITE IO MAP of the output module (another module: 0x90; out of the map: 0x91).
    fn write_iomap(&mut self, module: u32, offset: u16, data: &[u8]) -> Result<Reply, Status> {
        if module != OUTPUT_MODULE_ID {
            return Err(Status::System(0x90));
        }
        self.firmware
            .write_iomap(usize::from(offset), data)
            .map_err(|_| Status::System(0x91))?;
        Ok(Reply::IoMapWritten {
            module,
            written: u16::try_from(data.len()).unwrap_or(u16::MAX),
        })
    }
}

/// Whether `cmd` writes the output module's IO map.
fn writes_outputs(cmd: &Command) -> bool {
    match cmd {
        Command::SetOutputState { .. } | Command::ResetMotorPosition { .. } => true,
        Command::WriteIoMap { module, .. } => *module == OUTPUT_MODULE_ID,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_profiles_parse_and_print() {
        for name in LinkProfile::NAMES {
            let p: LinkProfile = name.parse().unwrap();
            assert_eq!(p.to_string(), name);
        }
        assert_eq!("BT".parse::<LinkProfile>(), Ok(LinkProfile::Bluetooth));
        let e = "wifi".parse::<LinkProfile>().unwrap_err();
        assert!(e.to_string().contains("ideal, usb, bluetooth"), "{e}");
        assert_eq!(LinkProfile::default(), LinkProfile::Ideal);
        assert_eq!(
            LinkProfile::Bluetooth.reply_delay(),
            Duration::from_millis(30)
        );
    }

    #[test]
    fn no_telegram_makes_the_brick_panic() {
        // Every short telegram of every type and opcode, and a few long ones.
        let mut brick = VirtualBrick::with_manual_clock(EmulatorConfig::default()).unwrap();
        for ty in [0x00u8, 0x01, 0x02, 0x80, 0x81, 0xFF] {
            for op in 0..=255u8 {
                for tail in [&[][..], &[0xFF], &[0xFF; 3], &[0x01; 11], &[0xFF; 62]] {
                    let mut t = vec![ty, op];
                    t.extend_from_slice(tail);
                    let _ = brick.handle(&t);
                }
            }
        }
        let _ = brick.handle(&[]);
        // Every byte of the output module's IO map 0xFF: all flags, every mode bit, run
        // state 0xFF, RegMode regulated and synchronised, a limit of 2^32 - 1.
        for offset in [0u16, 32, 46] {
            let write = Command::WriteIoMap {
                module: OUTPUT_MODULE_ID,
                offset,
                data: vec![0xFF; 54],
            };
            let _ = brick.handle(&write.encode(true).unwrap());
            brick.advance_ms(300);
        }
    }
}
