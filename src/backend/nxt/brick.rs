//! A real NXT brick over any [`Transport`]: the client that sends a command and decodes
//! its reply (timing every round trip), and [`NxtBackend`], the [`Backend`] the engine
//! drives, so that every experiment runs on a brick unchanged.

use std::time::{Duration, Instant};

use super::codec::{self, Command, OUTPUT_MODULE_ID, Reply, iomap};
use super::serial::{LinkError, Transport};
use crate::backend::{
    Backend, BackendError, BackendInfo, ModeBits, OutputCommand, Port, PortState, RegulationMode,
    RunState,
};

/// Time-out of a reply: the RWTH toolbox's default (Bluetooth can take 30 ms and more).
pub const REPLY_TIMEOUT: Duration = Duration::from_millis(1000);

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
        }
    }
}

/// An NXT brick as a [`Backend`]. Per tick a port costs one round trip (GETOUTPUTSTATE,
/// or a READ IO MAP of the motor's block when the firmware regulates its speed, for the
/// PWM it applies) plus one no-reply SETOUTPUTSTATE when the output changes.
pub struct NxtBackend {
    client: NxtClient,
    commands: [OutputCommand; 3],
    last_keepalive: Instant,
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
        Ok(NxtBackend {
            client,
            commands: [OutputCommand::COAST; 3],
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

    /// The client, for commands the trait does not cover.
    pub fn client_mut(&mut self) -> &mut NxtClient {
        &mut self.client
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
        let cmd = self.commands[port.index()];
        if cmd.mode.contains(ModeBits::REGULATED) {
            // Under firmware regulation only the IO map tells the PWM it applies, and the
            // motor's block has everything else too: one round trip.
            let b = self.read_block(port)?;
            return Ok(PortState {
                tacho_deg: b.rotation_count,
                actual_pwm_pct: b.actual_speed,
                command: OutputCommand {
                    power_pct: b.speed,
                    mode: ModeBits(b.mode),
                    regulation: RegulationMode::from_code(b.reg_mode),
                    run_state: RunState::from_code(b.run_state),
                },
                overloaded: b.overloaded,
            });
        }
        let reply = self
            .client
            .call(&Command::GetOutputState {
                port: port.index() as u8,
            })
            .map_err(link_err)?;
        let Reply::OutputState(st) = reply else {
            return Err(BackendError::Link(format!(
                "GETOUTPUTSTATE: unexpected reply {reply:?}"
            )));
        };
        Ok(PortState {
            tacho_deg: st.rotation_count,
            actual_pwm_pct: st.power,
            command: OutputCommand {
                power_pct: st.power,
                mode: ModeBits(st.mode),
                regulation: RegulationMode::from_code(st.regulation),
                run_state: RunState::from_code(st.run_state),
            },
            overloaded: false,
        })
    }

    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        self.client
            .send(&set_output_cmd(port.index() as u8, command))
            .map_err(link_err)?;
        self.commands[port.index()] = *command;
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
            Reply::Ok => Ok(()),
            other => Err(BackendError::Link(format!(
                "RESETMOTORPOSITION: unexpected reply {other:?}"
            ))),
        }
    }

    fn battery_v(&mut self) -> Result<f64, BackendError> {
        match self
            .client
            .call(&Command::GetBatteryLevel)
            .map_err(link_err)?
        {
            Reply::Battery { millivolts } => Ok(f64::from(millivolts) / 1000.0),
            other => Err(BackendError::Link(format!(
                "GETBATTERYLEVEL: unexpected reply {other:?}"
            ))),
        }
    }

    fn set_regulator_pid(&mut self, port: Port, pid: [u8; 3]) -> Result<(), BackendError> {
        // Read the motor's block, set the gains and UPDATE_PID_VALUES, write it back.
        let offset = iomap::BLOCK_LEN * port.index() as u16;
        let mut block = self.read_block(port)?;
        block.reg_p = pid[0];
        block.reg_i = pid[1];
        block.reg_d = pid[2];
        block.flags |= iomap::UPDATE_PID_VALUES;
        match self
            .client
            .call(&Command::WriteIoMap {
                module: OUTPUT_MODULE_ID,
                offset,
                data: block.encode().to_vec(),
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
        Some(self.client.rtt())
    }

    fn last_rtt_ms(&self) -> Option<f64> {
        self.client.last_rtt_ms()
    }

    fn stop_all(&mut self) -> Result<(), BackendError> {
        // One telegram for all ports (0xFF), with a reply: the stop is confirmed.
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
