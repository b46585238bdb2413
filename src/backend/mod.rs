//! What any brick offers, whatever it is made of: the [`Backend`] trait (read a motor
//! port, set an output, reset the tacho count, read the battery, stop everything), the
//! NXT's own vocabulary for outputs (ports, mode bits, regulation modes, run states, with
//! the firmware's numeric values), and the implementations: [`sim`], the simulated NXT
//! motor that is the default backend, and [`nxt`], a real NXT brick on USB or over
//! Bluetooth serial (and the virtual brick, `nxtscope emulate`, that speaks the NXT
//! protocol on a pseudo-terminal with the simulated motors behind it). Every one
//! implements the same trait, so every experiment runs on any of them unchanged; [`link`]
//! checks that a brick's link can hold the control period. A `replay:FILE` [`BackendSpec`]
//! names a saved datalog instead, which only the TUI plays (`tui::replay`).

pub mod link;
pub mod nxt;
pub mod sim;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// An output port of the NXT brick. The numeric value is the firmware's port number
/// (A = 0, B = 1, C = 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Port {
    A = 0,
    B = 1,
    C = 2,
}

impl Port {
    /// All three output ports, in order.
    pub const ALL: [Port; 3] = [Port::A, Port::B, Port::C];

    /// The firmware's port number (A = 0, B = 1, C = 2).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The port's letter, as printed on the brick.
    pub fn letter(self) -> char {
        match self {
            Port::A => 'A',
            Port::B => 'B',
            Port::C => 'C',
        }
    }
}

impl fmt::Display for Port {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.letter())
    }
}

/// The text was not the name of an output port.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is not an output port: use A, B or C")]
pub struct ParsePortError(pub String);

impl FromStr for Port {
    type Err = ParsePortError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_uppercase().as_str() {
            "A" | "0" => Ok(Port::A),
            "B" | "1" => Ok(Port::B),
            "C" | "2" => Ok(Port::C),
            _ => Err(ParsePortError(s.to_string())),
        }
    }
}

/// The output mode bits of SETOUTPUTSTATE (firmware values).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModeBits(pub u8);

impl ModeBits {
    /// Power the motor (PWM applied).
    pub const MOTORON: ModeBits = ModeBits(0x01);
    /// Short the windings between PWM pulses (electronic brake).
    pub const BRAKE: ModeBits = ModeBits(0x02);
    /// Enable the firmware regulation selected by [`RegulationMode`].
    pub const REGULATED: ModeBits = ModeBits(0x04);

    /// Whether every bit of `other` is set here.
    pub fn contains(self, other: ModeBits) -> bool {
        self.0 & other.0 == other.0
    }
}

impl std::ops::BitOr for ModeBits {
    type Output = ModeBits;
    fn bitor(self, rhs: ModeBits) -> ModeBits {
        ModeBits(self.0 | rhs.0)
    }
}

/// The stock firmware's regulation period, in ms: `d_output.c` regulates when its 1 ms
/// counter exceeds `REGULATION_TIME` (100), i.e. every 101 ms. A speed set-point of P %
/// (`MotorSpeed`) is P encoder counts per period. The one definition: the firmware model
/// ([`nxt::firmware::REGULATION_TIME`]) and the simulator's regulator
/// ([`sim::FirmwareRegulator`]) derive theirs from it.
pub const REGULATION_PERIOD_MS: u32 = 101;

/// [`REGULATION_PERIOD_MS`] in seconds (0.101 s).
pub const REGULATION_PERIOD_S: f64 = REGULATION_PERIOD_MS as f64 / 1000.0;

/// The firmware's regulation modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RegulationMode {
    /// No regulation: the power is applied as PWM directly.
    #[default]
    Idle = 0,
    /// The firmware's speed regulator ([`REGULATION_PERIOD_MS`], integer PID).
    MotorSpeed = 1,
    /// Two motors kept in step by the firmware.
    MotorSync = 2,
}

impl RegulationMode {
    /// The mode for the firmware's byte (unknown values read as idle).
    pub fn from_code(c: u8) -> RegulationMode {
        match c {
            1 => RegulationMode::MotorSpeed,
            2 => RegulationMode::MotorSync,
            _ => RegulationMode::Idle,
        }
    }
}

/// The firmware's run states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RunState {
    /// Output off.
    #[default]
    Idle = 0x00,
    RampUp = 0x10,
    Running = 0x20,
    RampDown = 0x40,
}

impl RunState {
    /// The run state for the firmware's byte (unknown values read as idle).
    pub fn from_code(c: u8) -> RunState {
        match c {
            0x10 => RunState::RampUp,
            0x20 => RunState::Running,
            0x40 => RunState::RampDown,
            _ => RunState::Idle,
        }
    }
}

/// An output setting: what SETOUTPUTSTATE carries (without turn ratio and tacho limit,
/// which nxtscope always sends as 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OutputCommand {
    /// Power set-point in whole percent, -100..=100. Unregulated it is the PWM duty;
    /// with speed regulation it is the speed set-point.
    pub power_pct: i8,
    pub mode: ModeBits,
    pub regulation: RegulationMode,
    pub run_state: RunState,
}

impl OutputCommand {
    /// "Motor off, coast": power 0, mode 0, run state idle.
    pub const COAST: OutputCommand = OutputCommand {
        power_pct: 0,
        mode: ModeBits(0),
        regulation: RegulationMode::Idle,
        run_state: RunState::Idle,
    };

    /// Unregulated PWM (what ROBOTC's `motor[port] = p` with `mtrNoReg` does):
    /// MOTORON|BRAKE, regulation idle, running. `power_pct` is clamped to ±100.
    pub fn pwm(power_pct: i32) -> OutputCommand {
        OutputCommand {
            power_pct: power_pct.clamp(-100, 100) as i8,
            mode: ModeBits::MOTORON | ModeBits::BRAKE,
            regulation: RegulationMode::Idle,
            run_state: RunState::Running,
        }
    }

    /// The firmware's speed regulation at set-point `speed_pct` (clamped to ±100).
    pub fn speed_regulated(speed_pct: i32) -> OutputCommand {
        OutputCommand {
            power_pct: speed_pct.clamp(-100, 100) as i8,
            mode: ModeBits::MOTORON | ModeBits::BRAKE | ModeBits::REGULATED,
            regulation: RegulationMode::MotorSpeed,
            run_state: RunState::Running,
        }
    }
}

/// What GETOUTPUTSTATE and the IO map tell about one port.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PortState {
    /// TachoCount: whole degrees since the last reset.
    pub tacho_deg: i32,
    /// ActualSpeed: the PWM duty the firmware really applies, -100..=100.
    pub actual_pwm_pct: i8,
    /// The output setting in force.
    pub command: OutputCommand,
    /// 1 when the firmware regulator saturated in its last period.
    pub overloaded: bool,
}

/// A short description of a backend, for headers, summaries and sidecars.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BackendInfo {
    /// "sim", "usb", "serial:/dev/rfcomm0", ...
    pub name: String,
    /// The simulator's motor profile, if any.
    pub profile: Option<String>,
    /// Whether this is the simulator, the only backend that lives in virtual time and
    /// can hold a wheel, add friction and noise, or set its battery.
    #[serde(skip)]
    pub simulated: bool,
    /// An NXT's firmware and protocol versions, read once when it was opened (`None`:
    /// not a brick, or the brick did not say).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firmware: Option<FirmwareVersion>,
}

/// What an NXT says of its firmware (GETFIRMWAREVERSION): the firmware's and the
/// protocol's versions, "major.minor" as the brick's menu shows them ("1.29", "1.124").
#[derive(Debug, Clone, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct FirmwareVersion {
    pub firmware: String,
    pub protocol: String,
}

impl FirmwareVersion {
    /// The versions of a GETFIRMWAREVERSION reply, each (major, minor), as the NXT tools
    /// print them: the minor with two digits ("1.29", "1.05").
    pub fn from_reply(firmware: (u8, u8), protocol: (u8, u8)) -> FirmwareVersion {
        let v = |(major, minor): (u8, u8)| format!("{major}.{minor:02}");
        FirmwareVersion {
            firmware: v(firmware),
            protocol: v(protocol),
        }
    }
}

/// Which brick to use: `sim`, `usb`, `serial:PATH` (Bluetooth serial, or the virtual
/// brick's pseudo-terminal), or `replay:FILE`, a saved datalog played back in the TUI
/// (no brick at all: [`open`] refuses it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BackendSpec {
    /// The simulated NXT motor.
    Sim,
    /// An NXT over a serial port (Bluetooth, or the virtual brick's pseudo-terminal).
    Serial(std::path::PathBuf),
    /// The first NXT on USB.
    Usb,
    /// A saved nxtscope datalog (CSV), played back in the scope.
    Replay(std::path::PathBuf),
}

impl FromStr for BackendSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sim" => Ok(BackendSpec::Sim),
            "usb" => Ok(BackendSpec::Usb),
            _ => match (s.strip_prefix("serial:"), s.strip_prefix("replay:")) {
                (Some(p), _) if !p.is_empty() => Ok(BackendSpec::Serial(p.into())),
                (_, Some(f)) if !f.is_empty() => Ok(BackendSpec::Replay(f.into())),
                _ => Err(format!(
                    "'{s}' is not a backend: use sim, usb, serial:PATH or replay:FILE \
                     (e.g. serial:/dev/rfcomm0, replay:logs/run.csv)"
                )),
            },
        }
    }
}

impl fmt::Display for BackendSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BackendSpec::Sim => write!(f, "sim"),
            BackendSpec::Serial(p) => write!(f, "serial:{}", p.display()),
            BackendSpec::Usb => write!(f, "usb"),
            BackendSpec::Replay(p) => write!(f, "replay:{}", p.display()),
        }
    }
}

/// Why a backend could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    #[error(transparent)]
    Brick(#[from] BackendError),
    /// The control period is shorter than the link can hold.
    #[error(transparent)]
    Period(#[from] link::PeriodTooShort),
    /// A recording is not a brick: it plays in the TUI, a run cannot drive it.
    #[error(
        "replay:{} plays a saved run in the scope (nxtscope --backend replay:{}); a run needs a brick: sim, usb or serial:PATH",
        .0.display(),
        .0.display()
    )]
    Replay(std::path::PathBuf),
}

/// Open the brick `spec` names; `sim` is built from `sim` (its settings are not used
/// for a real brick). A `replay:FILE` spec is no brick: it gives [`OpenError::Replay`]
/// (the TUI plays it without opening anything).
pub fn open(spec: &BackendSpec, sim: sim::SimConfig) -> Result<Box<dyn Backend>, OpenError> {
    match spec {
        BackendSpec::Sim => Ok(Box::new(sim::SimBrick::new(sim)?)),
        BackendSpec::Serial(path) => {
            let t = nxt::serial::SerialTransport::open(path)
                .map_err(|e| BackendError::Link(e.to_string()))?;
            Ok(Box::new(nxt::brick::NxtBackend::connect(Box::new(t))?))
        }
        BackendSpec::Usb => {
            let t = nxt::usb::UsbTransport::open_first()
                .map_err(|e| BackendError::Link(e.to_string()))?;
            Ok(Box::new(nxt::brick::NxtBackend::connect(Box::new(t))?))
        }
        BackendSpec::Replay(path) => Err(OpenError::Replay(path.clone())),
    }
}

/// A backend opened for a control loop, with the period it will run at.
pub struct Opened {
    pub backend: Box<dyn Backend>,
    /// The control period, in seconds: the one asked for, or for `auto` the one picked.
    pub period_s: f64,
    /// The same, in ms, as asked for or picked (no round trip through seconds).
    pub period_ms: f64,
    /// What the round trips measured before the run (a brick only).
    pub link: Option<link::LinkCheck>,
}

impl std::fmt::Debug for Opened {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Opened")
            .field("backend", &self.backend.info())
            .field("period_s", &self.period_s)
            .field("link", &self.link)
            .finish()
    }
}

/// Open the brick `spec` names for a loop that reads `ports` (timed as a tick reads them) at
/// `period`: on a brick, a few round trips are timed first and a period the link cannot
/// hold is refused with the one it can ([`link::PeriodTooShort`]); `auto` picks it.
pub fn open_for_loop(
    spec: &BackendSpec,
    sim: sim::SimConfig,
    period: link::PeriodChoice,
    ports: &[Port],
) -> Result<Opened, OpenError> {
    let mut backend = open(spec, sim)?;
    let Some(kind) = link::LinkKind::of(spec) else {
        let ms = match period {
            link::PeriodChoice::Ms(ms) => ms,
            link::PeriodChoice::Auto => crate::backend::link::DEFAULT_PERIOD_S * 1e3,
        };
        return Ok(Opened {
            backend,
            period_s: ms / 1e3,
            period_ms: ms,
            link: None,
        });
    };
    let check = link::measure(backend.as_mut(), kind, ports)?;
    let ms = link::choose(period, &check)?;
    Ok(Opened {
        backend,
        period_s: ms / 1e3,
        period_ms: ms,
        link: Some(check),
    })
}

/// Errors a brick can give.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The backend cannot do this (e.g. hold a wheel on a real brick: use your hand).
    #[error("{0}")]
    Unsupported(String),
    /// A value outside what the brick accepts.
    #[error("{what} is out of range: {detail}")]
    OutOfRange { what: &'static str, detail: String },
    /// The link to the brick failed.
    #[error("link to the brick failed: {0}")]
    Link(String),
    /// The brick's dead-man stopped a motor the loop drives: it ran its tacho limit
    /// without a new command, so the loop was late (the process was stopped or starved);
    /// what the loop does after it would not be the experiment.
    #[error(
        "the brick's dead-man stopped motor {port} after {limit_deg}° without a new command: \
         the loop stalled (the process was stopped or starved); the run after it would not \
         be the experiment"
    )]
    DeadMan { port: Port, limit_deg: u32 },
}

/// A brick with motors: the one interface the engine and the experiments see.
///
/// Implementations: [`sim::SimBrick`] (default). Time on a real brick passes by itself;
/// a simulated brick is moved forward by [`Backend::advance_to`], which the engine calls
/// at each tick with the tick's time (virtual or wall clock).
pub trait Backend: Send {
    /// Name and profile, for headers and sidecars.
    fn info(&self) -> BackendInfo;

    /// Bring the brick's physics up to time `t_s` (seconds since the run started).
    /// Real bricks ignore this; the simulator integrates to `t_s`.
    fn advance_to(&mut self, _t_s: f64) -> Result<(), BackendError> {
        Ok(())
    }

    /// Read one port: tacho count, applied PWM, output setting.
    fn read_port(&mut self, port: Port) -> Result<PortState, BackendError>;

    /// Read the `ports` a tick needs, in that order, into `out` (cleared first). A brick
    /// reads two neighbouring ports (B and C: the cross-coupled pair) in one round trip,
    /// taken at one instant; others read port by port.
    fn read_ports(&mut self, ports: &[Port], out: &mut Vec<PortState>) -> Result<(), BackendError> {
        out.clear();
        for &p in ports {
            out.push(self.read_port(p)?);
        }
        Ok(())
    }

    /// Set one output (SETOUTPUTSTATE).
    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError>;

    /// Reset the tacho count of a port to 0 (RESETMOTORPOSITION).
    fn reset_tacho(&mut self, port: Port) -> Result<(), BackendError>;

    /// The battery voltage, in volts.
    fn battery_v(&mut self) -> Result<f64, BackendError>;

    /// Hold the wheel of `port` (a load on the motor) or let it go. Only the simulator can
    /// do this; on a brick, hold the wheel by hand.
    fn set_hold(&mut self, _port: Port, _held: bool) -> Result<(), BackendError> {
        Err(BackendError::Unsupported(
            "this backend cannot hold the wheel: hold it by hand".to_string(),
        ))
    }

    /// Set the firmware speed regulator's RegP/RegI/RegD of `port` (defaults 96/32/32;
    /// the firmware divides each by 32). On a brick this is a WRITE IO MAP with
    /// UPDATE_PID_VALUES, and takes effect while it runs.
    fn set_regulator_pid(&mut self, _port: Port, _pid: [u8; 3]) -> Result<(), BackendError> {
        Err(BackendError::Unsupported(
            "this backend has no firmware speed regulator".to_string(),
        ))
    }

    /// The latest round trip to the brick, in ms, if there is a link.
    fn last_rtt_ms(&self) -> Option<f64> {
        None
    }

    /// Round-trip times of the link to the brick, if there is one.
    fn link_stats(&self) -> Option<nxt::brick::RttStats> {
        None
    }

    /// Whether the wheel of `port` is held now (only the simulator knows).
    fn is_held(&self, _port: Port) -> bool {
        false
    }

    /// Tell the brick the control period its commands come at (the engine calls this
    /// before the first tick). A brick sizes its dead-man stop by it.
    fn set_command_period(&mut self, _period_s: f64) {}

    /// The end of a tick: every output set in it has been set. A brick re-arms the
    /// dead-man stop of each motor it drives that was not commanded in this tick, so
    /// that a host that goes silent leaves motors that stop by themselves
    /// (`nxt::deadman`). The simulator has nothing to do.
    fn end_tick(&mut self) -> Result<(), BackendError> {
        Ok(())
    }

    /// Stop every motor: power 0, coast, run state idle. Called on every way out of a run.
    fn stop_all(&mut self) -> Result<(), BackendError> {
        let mut first_err = None;
        for port in Port::ALL {
            if let Err(e) = self.set_output(port, &OutputCommand::COAST) {
                first_err.get_or_insert(e);
            }
        }
        match first_err {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_specs_parse_and_print_back() {
        for (text, spec) in [
            ("sim", BackendSpec::Sim),
            ("usb", BackendSpec::Usb),
            (
                "serial:/dev/rfcomm0",
                BackendSpec::Serial("/dev/rfcomm0".into()),
            ),
            (
                "replay:logs/x.csv",
                BackendSpec::Replay("logs/x.csv".into()),
            ),
        ] {
            assert_eq!(text.parse::<BackendSpec>(), Ok(spec.clone()));
            assert_eq!(spec.to_string(), text);
        }
        for bad in ["replay:", "serial:", "tcp:1", ""] {
            let e = bad.parse::<BackendSpec>().unwrap_err();
            assert!(
                e.contains("sim, usb, serial:PATH or replay:FILE"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn a_replay_is_no_brick_to_run_on() {
        let spec = BackendSpec::Replay("logs/x.csv".into());
        let Err(e) = open(&spec, sim::SimConfig::default()) else {
            panic!("a recording opened as a brick");
        };
        assert!(matches!(e, OpenError::Replay(_)));
        assert_eq!(
            e.to_string(),
            "replay:logs/x.csv plays a saved run in the scope (nxtscope --backend \
             replay:logs/x.csv); a run needs a brick: sim, usb or serial:PATH"
        );
    }
}
