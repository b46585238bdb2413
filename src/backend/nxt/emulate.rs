//! The virtual brick (`nxtscope emulate`): the simulated motors behind the real NXT
//! protocol on a pseudo-terminal, with Bluetooth framing, so that the serial backend and
//! everything on it run end to end without a brick. It answers every command the client
//! uses with the firmware's replies and status codes, can add a Bluetooth-like latency,
//! and has fault switches (drop the link, answer garbage). It stays up across clients:
//! it keeps the terminal's other side open, so a second program can connect after the
//! first one exits.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::codec::{
    self, BtDeframer, Command, DeviceInfo, MotorBlock, OUTPUT_MODULE_ID, OutputState, Reply,
    Status, bt_frame, iomap,
};
use super::serial::{set_raw, wait_readable};
use crate::backend::sim::{SimBrick, SimConfig, SimError};
use crate::backend::{Backend, ModeBits, OutputCommand, Port, RegulationMode, RunState};

/// How the virtual brick behaves.
#[derive(Debug, Clone, Default)]
pub struct EmulatorConfig {
    pub sim: SimConfig,
    /// Extra delay before each reply, as a Bluetooth link adds (about 30 ms).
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

/// The virtual brick itself, without a link: telegram in, reply out, with the simulated
/// motors behind it living in wall-clock time. The pseudo-terminal server ([`Emulator`])
/// and the fake USB device both serve one.
pub struct VirtualBrick {
    sim: SimBrick,
    config: EmulatorConfig,
    started: Instant,
    telegrams: u64,
}

/// A virtual brick on a pseudo-terminal.
pub struct Emulator {
    master: File,
    _slave: OwnedFd,
    path: PathBuf,
    brick: VirtualBrick,
}

impl Emulator {
    /// Open the pseudo-terminal and build the simulated motors.
    pub fn open(config: EmulatorConfig) -> Result<Emulator, EmulateError> {
        let pty = nix::pty::openpty(None, None).map_err(EmulateError::Pty)?;
        // Raw on the brick's side too, so no line discipline touches a byte even before a
        // client sets its own mode; and kept open, so that the link outlives clients.
        set_raw(&pty.slave).map_err(EmulateError::Pty)?;
        let path = std::fs::read_link(format!("/proc/self/fd/{}", pty.slave.as_raw_fd()))
            .map_err(EmulateError::Name)?;
        let brick = VirtualBrick::new(config)?;
        Ok(Emulator {
            master: File::from(pty.master),
            _slave: pty.slave,
            path,
            brick,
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

    /// The simulated brick (for tests that look at the motors).
    pub fn sim(&self) -> &SimBrick {
        self.brick.sim()
    }

    /// The simulated brick, to read its outputs.
    pub fn sim_mut(&mut self) -> &mut SimBrick {
        self.brick.sim_mut()
    }

    /// One request: its reply telegram, or `None` when none is wanted.
    pub fn handle(&mut self, telegram: &[u8]) -> Option<Vec<u8>> {
        self.brick.handle(telegram)
    }

    /// Serve telegrams until `stop` is set.
    pub fn serve(&mut self, stop: &AtomicBool) -> Result<(), EmulateError> {
        let mut deframer = BtDeframer::default();
        let mut buf = [0u8; 512];
        let mut last_byte = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            if !wait_readable(&self.master, Instant::now() + Duration::from_millis(50))? {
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
                if self
                    .brick
                    .config
                    .drop_after
                    .is_some_and(|n| self.brick.telegrams > n)
                {
                    continue;
                }
                let reply = self.brick.handle(&telegram);
                let Some(reply) = reply else { continue };
                if !self.brick.config.latency.is_zero() {
                    std::thread::sleep(self.brick.config.latency);
                }
                let out = if self
                    .brick
                    .config
                    .garbage_after
                    .is_some_and(|n| self.brick.telegrams > n)
                {
                    bt_frame(&[0x55, 0xAA, 0x13])
                } else if self
                    .brick
                    .config
                    .truncate_after
                    .is_some_and(|n| self.brick.telegrams > n)
                {
                    bt_frame(&reply[..reply.len().div_ceil(2)])
                } else {
                    bt_frame(&reply)
                };
                self.master.write_all(&out)?;
            }
        }
        Ok(())
    }
}

impl VirtualBrick {
    /// Build the simulated motors; the brick's clock starts now.
    pub fn new(config: EmulatorConfig) -> Result<VirtualBrick, EmulateError> {
        let sim = SimBrick::new(config.sim.clone())?;
        Ok(VirtualBrick {
            sim,
            config,
            started: Instant::now(),
            telegrams: 0,
        })
    }

    /// The simulated brick (for tests that look at the motors).
    pub fn sim(&self) -> &SimBrick {
        &self.sim
    }

    /// The simulated brick, to read its outputs.
    pub fn sim_mut(&mut self) -> &mut SimBrick {
        &mut self.sim
    }

    /// How the brick behaves.
    pub fn config(&self) -> &EmulatorConfig {
        &self.config
    }

    /// One request: its reply telegram, or `None` when none is wanted.
    pub fn handle(&mut self, telegram: &[u8]) -> Option<Vec<u8>> {
        let t = self.started.elapsed().as_secs_f64();
        // The simulated motors live in wall-clock time, as real ones do.
        if self.sim.advance_to(t).is_err() {
            return None;
        }
        let (cmd, wanted) = match Command::decode(telegram) {
            Ok(x) => x,
            // The firmware's answer to what it cannot parse: 0xBE for an unknown opcode,
            // 0xBF for an insane packet; nothing when no reply was asked for.
            Err(e) => return codec::error_reply(telegram, &e),
        };
        let result = self.execute(&cmd);
        wanted.then(|| codec::encode_reply(&cmd, result.as_ref().map_err(|s| *s)))
    }

    fn port(p: u8) -> Result<Port, Status> {
        match p {
            0 => Ok(Port::A),
            1 => Ok(Port::B),
            2 => Ok(Port::C),
            _ => Err(Status::OutOfRange),
        }
    }

    fn blocks(&mut self) -> Vec<u8> {
        let mut out = Vec::with_capacity(96);
        for port in Port::ALL {
            let st = self.sim.read_port(port).unwrap_or_default();
            let reg = *self.sim.regulator_mut(port);
            let b = MotorBlock {
                tacho_count: st.tacho_deg,
                block_tacho_count: st.tacho_deg,
                rotation_count: st.tacho_deg,
                tacho_limit: 0,
                flags: 0,
                mode: st.command.mode.0,
                speed: st.command.power_pct,
                actual_speed: st.actual_pwm_pct,
                reg_p: reg.reg_p,
                reg_i: reg.reg_i,
                reg_d: reg.reg_d,
                run_state: st.command.run_state as u8,
                reg_mode: st.command.regulation as u8,
                overloaded: st.overloaded,
                sync_turn: 0,
            };
            out.extend_from_slice(&b.encode());
        }
        out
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
                run_state,
                ..
            } => {
                if !(-100..=100).contains(power) {
                    return Err(Status::OutOfRange);
                }
                let c = OutputCommand {
                    power_pct: *power,
                    mode: ModeBits(*mode),
                    regulation: RegulationMode::from_code(*regulation),
                    run_state: RunState::from_code(*run_state),
                };
                let ports: Vec<Port> = if *port == 0xFF {
                    Port::ALL.to_vec()
                } else {
                    vec![Self::port(*port)?]
                };
                for p in ports {
                    self.sim.set_output(p, &c).map_err(|_| Status::OutOfRange)?;
                }
                Ok(Reply::Ok)
            }
            Command::GetOutputState { port } => {
                let p = Self::port(*port)?;
                let st = self.sim.read_port(p).map_err(|_| Status::RequestFailed)?;
                Ok(Reply::OutputState(OutputState {
                    port: *port,
                    power: st.command.power_pct,
                    mode: st.command.mode.0,
                    regulation: st.command.regulation as u8,
                    turn_ratio: 0,
                    run_state: st.command.run_state as u8,
                    tacho_limit: 0,
                    tacho_count: st.tacho_deg,
                    block_tacho_count: st.tacho_deg,
                    rotation_count: st.tacho_deg,
                }))
            }
            Command::ResetMotorPosition { port, .. } => {
                let p = Self::port(*port)?;
                self.sim.reset_tacho(p).map_err(|_| Status::RequestFailed)?;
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
            } => {
                if *module != OUTPUT_MODULE_ID {
                    return Err(Status::System(0x90));
                }
                let all = self.blocks();
                let (o, n) = (usize::from(*offset), usize::from(*count));
                if n > 119 || o + n > all.len() {
                    return Err(Status::System(0x91));
                }
                Ok(Reply::IoMapRead {
                    module: *module,
                    data: all[o..o + n].to_vec(),
                })
            }
            Command::WriteIoMap {
                module,
                offset,
                data,
            } => {
                if *module != OUTPUT_MODULE_ID {
                    return Err(Status::System(0x90));
                }
                // New regulator gains, taken when UPDATE_PID_VALUES is set in the block.
                let o = usize::from(*offset);
                if o % 32 == 0 && data.len() >= 32 {
                    let p = Self::port(u8::try_from(o / 32).map_err(|_| Status::OutOfRange)?)?;
                    let b = MotorBlock::decode(&data[..32]).map_err(|_| Status::IllegalSize)?;
                    if b.flags & iomap::UPDATE_PID_VALUES != 0 {
                        let r = self.sim.regulator_mut(p);
                        r.reg_p = b.reg_p;
                        r.reg_i = b.reg_i;
                        r.reg_d = b.reg_d;
                    }
                }
                Ok(Reply::IoMapWritten {
                    module: *module,
                    written: data.len() as u16,
                })
            }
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
}
