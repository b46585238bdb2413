//! The simulated NXT brick, the default backend: three motors (ports A, B, C) whose
//! linear core is a motor profile integrated every 1 ms with an exact (zero-order-hold,
//! matrix-exponential) discretisation, plus what a real NXT motor does around it: PWM in
//! whole percent clipped to ±100, an encoder in whole degrees, the battery voltage,
//! optional Coulomb friction and seeded measurement noise, a "hold the wheel" load, and
//! the stock firmware's speed regulation emulated as the firmware computes it.
//!
//! # The model
//! A profile gives the speed response to the motor voltage as a chain of first-order
//! lags, `ω/V = K · Π pᵢ/(s + pᵢ)` (one or two lags), and the angle is its integral. The
//! default profile `paper000` is paper 000's model (6), `θ/V = 3920/(s (s² + 90 s + 2025))`
//! (K = 3920/2025 rad/s/V, two lags at 45 rad/s); `paper001` is paper 001's speed model
//! (8), one lag with τ = 0.084 s, scaled so that a 90 % step at 8.28 V settles at
//! 133 rpm. The voltage is `PWM/100 × battery`. Loads enter as a deceleration on the
//! speed state: Coulomb friction (a constant deceleration against the motion, with
//! sticking at rest) and the hand holding the wheel (a viscous drag, `-c·ω`).
//!
//! # What is exact
//! The linear core, inputs held constant over each 1 ms step, is advanced with
//! `expm(h·[[A, B], [0, 0]])`, so there is no Euler drift whatever the control period.
//! Friction and the firmware act between 1 ms steps, as the firmware does (it runs a 1 ms
//! cycle). Coast and brake are not distinguished: an idle output applies 0 V.

use std::str::FromStr;

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{
    Backend, BackendError, BackendInfo, ModeBits, OutputCommand, Port, PortState,
    REGULATION_PERIOD_MS, RegulationMode, RunState,
};

/// The simulator's integration step, in seconds (1 ms, the firmware's cycle).
pub const SIM_STEP_S: f64 = 0.001;

/// Battery voltage of paper 000's experiments, in volts.
pub const PAPER_BATTERY_V: f64 = 8.28;

/// A motor's linear core: `ω/V = K · Π pᵢ/(s + pᵢ)` and `θ = ∫ω`.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorProfile {
    /// The profile's name, as given to `--profile`.
    pub name: &'static str,
    /// One line saying where the numbers come from.
    pub description: &'static str,
    /// Steady-state speed per volt, in rad/s/V.
    pub k_rad_per_s_per_v: f64,
    /// The lag poles, in rad/s (one or two).
    pub lag_poles_rad_per_s: Vec<f64>,
    /// The hand holding the wheel: viscous drag coefficient, in 1/s.
    pub hold_drag_per_s: f64,
    /// Per-port differences (gain scale, Coulomb friction), indexed by port.
    pub ports: [PortVariation; 3],
}

/// How one port's motor differs from the profile's nominal motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortVariation {
    /// Multiplies the profile gain K.
    pub gain_scale: f64,
    /// Coulomb friction as a deceleration, in rad/s² (applied when friction is enabled).
    pub friction_rad_per_s2: f64,
}

/// B and C differ slightly (gain and friction), so that cross-coupled control has a
/// mismatch to correct; A is the nominal motor.
const PORT_VARIATIONS: [PortVariation; 3] = [
    PortVariation {
        gain_scale: 1.0,
        friction_rad_per_s2: 25.0,
    },
    PortVariation {
        gain_scale: 1.0,
        friction_rad_per_s2: 20.0,
    },
    PortVariation {
        gain_scale: 0.96,
        friction_rad_per_s2: 30.0,
    },
];

impl MotorProfile {
    /// The names `--profile` accepts.
    pub const NAMES: [&'static str; 2] = ["paper000", "paper001"];

    /// Paper 000's model (6): `θ/V = 3920 / (s (s² + 90 s + 2025))`, i.e. K = 3920/2025
    /// = 1.9358 rad/s/V (the paper's fitted 1.9356, rounded by its eq. 6), ωn = 45 rad/s,
    /// ζ = 1.
    pub fn paper000() -> MotorProfile {
        MotorProfile {
            name: "paper000",
            description: "paper 000, model (6): 3920/(s(s^2+90s+2025)) rad/V",
            k_rad_per_s_per_v: 3920.0 / 2025.0,
            lag_poles_rad_per_s: vec![45.0, 45.0],
            // Holding the wheel brings the speed at a given PWM down to 60 % of free speed:
            // p/(p + c) = 0.6 with p = 45 rad/s.
            hold_drag_per_s: 30.0,
            ports: PORT_VARIATIONS,
        }
    }

    /// Paper 001's speed model (8): one lag, τ = 0.084 s; a 90 % step at 8.28 V settles at
    /// 133 rpm (the paper's figure), so K = (133 · 2π/60) / (0.9 · 8.28) rad/s/V.
    pub fn paper001() -> MotorProfile {
        let tau_s = 0.084;
        let steady_rad_per_s = 133.0 * 2.0 * std::f64::consts::PI / 60.0;
        MotorProfile {
            name: "paper001",
            description: "paper 001, model (8): 90 % step -> 133 rpm, tau 0.084 s",
            k_rad_per_s_per_v: steady_rad_per_s / (0.9 * PAPER_BATTERY_V),
            lag_poles_rad_per_s: vec![1.0 / tau_s],
            // Same 60 % of free speed when held: p/(p + c) = 0.6.
            hold_drag_per_s: (1.0 / tau_s) * (1.0 / 0.6 - 1.0),
            ports: PORT_VARIATIONS,
        }
    }
}

/// A time interval during which the wheel is held, in seconds from the run's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldInterval {
    pub start_s: f64,
    pub end_s: f64,
}

impl HoldInterval {
    /// Whether `t_s` lies in `[start_s, end_s)`.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }
}

impl FromStr for HoldInterval {
    type Err = SimError;

    /// Parses `START..END` in seconds, e.g. `3..3.5` or `3.0..3.5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |why: &str| SimError::BadHold {
            text: s.to_string(),
            why: why.to_string(),
        };
        let (a, b) = s
            .split_once("..")
            .ok_or_else(|| bad("expected START..END in seconds, e.g. 3..3.5"))?;
        let start_s: f64 = a.trim().parse().map_err(|_| bad("START is not a number"))?;
        let end_s: f64 = b.trim().parse().map_err(|_| bad("END is not a number"))?;
        if !start_s.is_finite() || !end_s.is_finite() || start_s < 0.0 {
            return Err(bad("times must be finite and not negative"));
        }
        if end_s <= start_s {
            return Err(bad("END must be later than START"));
        }
        Ok(HoldInterval { start_s, end_s })
    }
}

/// Errors in the simulator's configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("bad hold interval '{text}': {why}")]
    BadHold { text: String, why: String },
    #[error("battery voltage {0} V is outside 0 V < battery <= 12 V")]
    BadBattery(f64),
    #[error("noise {0} deg must be finite and not negative")]
    BadNoise(f64),
}

/// How to build a simulated brick.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    pub profile: MotorProfile,
    /// Battery voltage, in volts (8.28 V as in paper 000).
    pub battery_v: f64,
    /// Apply each port's Coulomb friction.
    pub friction: bool,
    /// Standard deviation of Gaussian noise added to the angle before it is read as whole
    /// degrees, in degrees (0 = none).
    pub noise_deg: f64,
    /// Seed of the noise generator: the same seed gives the same run.
    pub seed: u64,
    /// Scheduled holds of the wheel, per port.
    pub holds: Vec<(Port, HoldInterval)>,
    /// The time from a command to its taking effect on the motor, in whole ms (0 =
    /// at once): what a link to a real brick adds. Over Bluetooth a reading's reply comes
    /// about 30 ms after the brick sampled it, so the output computed from it reaches the
    /// motor that much later; `--link-delay-ms 30` shows what that does to a loop.
    pub actuation_delay_ms: u32,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            profile: MotorProfile::paper000(),
            battery_v: PAPER_BATTERY_V,
            friction: false,
            noise_deg: 0.0,
            seed: 0,
            holds: Vec::new(),
            actuation_delay_ms: 0,
        }
    }
}

/// Number of states (drive lag, speed, angle) and inputs (voltage, load deceleration).
const NX: usize = 3;
const NU: usize = 2;
type StateVec = SVector<f64, NX>;
type MatA = SMatrix<f64, NX, NX>;
type MatB = SMatrix<f64, NX, NU>;

/// Index of the speed state (rad/s) and the angle state (rad).
const W: usize = 1;
const TH: usize = 2;

/// A discretised linear core: `x[k+1] = Ad x[k] + Bd u[k]`.
#[derive(Debug, Clone, Copy)]
struct Discrete {
    ad: MatA,
    bd: MatB,
}

/// Continuous (A, B) of one motor: states (drive lag, ω, θ), inputs (V, load decel).
fn continuous_core(k: f64, poles: &[f64], drag_per_s: f64) -> (MatA, MatB) {
    let mut a = MatA::zeros();
    let mut b = MatB::zeros();
    match poles {
        [p1, p2] => {
            a[(0, 0)] = -p1;
            b[(0, 0)] = p1 * k;
            a[(W, 0)] = *p2;
            a[(W, W)] = -p2 - drag_per_s;
        }
        [p] => {
            // One lag: the drive state is unused and stays 0.
            a[(W, W)] = -p - drag_per_s;
            b[(W, 0)] = p * k;
        }
        _ => unreachable!("profiles have one or two lag poles"),
    }
    b[(W, 1)] = -1.0;
    a[(TH, W)] = 1.0;
    (a, b)
}

/// Zero-order-hold discretisation by the matrix exponential of the augmented matrix
/// `[[A, B], [0, 0]]·h` (what MATLAB `c2d` and scipy `cont2discrete` do).
fn zoh(a: &MatA, b: &MatB, h_s: f64) -> Discrete {
    let mut m = SMatrix::<f64, { NX + NU }, { NX + NU }>::zeros();
    m.fixed_view_mut::<NX, NX>(0, 0).copy_from(&(a * h_s));
    m.fixed_view_mut::<NX, NU>(0, NX).copy_from(&(b * h_s));
    let e = m.exp();
    Discrete {
        ad: e.fixed_view::<NX, NX>(0, 0).into_owned(),
        bd: e.fixed_view::<NX, NU>(0, NX).into_owned(),
    }
}

/// The stock firmware's speed regulator (`d_output.c`, v1.29), integer arithmetic
/// throughout as on the brick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FirmwareRegulator {
    /// RegP/RegI/RegD parameters as stored in the IO map (defaults 96/32/32).
    pub reg_p: u8,
    pub reg_i: u8,
    pub reg_d: u8,
    /// Milliseconds since the last regulation period.
    counter: u32,
    /// Encoder count at the last regulation period.
    last_count: i32,
    old_err: i32,
    acc: i32,
}

impl Default for FirmwareRegulator {
    fn default() -> Self {
        FirmwareRegulator {
            reg_p: 96,
            reg_i: 32,
            reg_d: 32,
            counter: 0,
            last_count: 0,
            old_err: 0,
            acc: 0,
        }
    }
}

impl FirmwareRegulator {
    /// Restart from rest at encoder count `count` (keeps the gains).
    pub fn restart(&mut self, count: i32) {
        self.counter = 0;
        self.last_count = count;
        self.old_err = 0;
        self.acc = 0;
    }

    /// One 1 ms firmware cycle. Returns `Some((ActualSpeed, overloaded))` when a
    /// regulation period ran in this cycle.
    pub fn tick_1ms(&mut self, count: i32, target_pct: i8) -> Option<(i8, bool)> {
        self.counter += 1;
        if self.counter < REGULATION_PERIOD_MS {
            return None;
        }
        self.counter = 0;
        let delta = count.wrapping_sub(self.last_count);
        self.last_count = count;
        Some(self.regulate(delta, i32::from(target_pct)))
    }

    /// One regulation period, as `dOutputCalculateMotorPosition`: `delta` is the encoder
    /// counts of the period, `target` the set-point power (counts per period).
    pub fn regulate(&mut self, delta: i32, target: i32) -> (i8, bool) {
        let p = i32::from(self.reg_p) / 32;
        let i = i32::from(self.reg_i) / 32;
        let d = i32::from(self.reg_d) / 32;
        let mut err = self.old_err - delta + target;
        // Overflow control: the firmware divides 32000 by the raw RegP parameter.
        let lim = if self.reg_p != 0 {
            32000 / i32::from(self.reg_p)
        } else {
            32000
        };
        err = err.clamp(-lim, lim);
        let pv = (err * p).clamp(-100, 100);
        let dv = (err - self.old_err) * d;
        self.old_err = err;
        self.acc = ((self.acc * 3 + err) / 4).clamp(-800, 800);
        let iv = (self.acc * i).clamp(-100, 100);
        let total = (pv + iv + dv) / 2;
        let overloaded = !(-100..=100).contains(&total);
        (total.clamp(-100, 100) as i8, overloaded)
    }
}

/// One simulated motor and its output driver.
#[derive(Debug, Clone)]
struct SimMotor {
    free: Discrete,
    held: Discrete,
    friction_rad_per_s2: f64,
    /// Continuous speed-row coefficients, for the sticking test: ω' = c_drive·x + c_v·V.
    a_speed_row: [f64; NX],
    b_speed_v: f64,
    x: StateVec,
    command: OutputCommand,
    actual_pwm_pct: i8,
    overloaded: bool,
    regulator: FirmwareRegulator,
    tacho_offset: i32,
    live_hold: bool,
    rng: ChaCha8Rng,
}

impl SimMotor {
    /// The true encoder count (whole degrees, as the encoder's edges give them).
    fn count(&self) -> i32 {
        self.x[TH].to_degrees().floor() as i32
    }
}

/// The simulated brick: three motors, a battery, and the firmware's output logic.
#[derive(Debug, Clone)]
pub struct SimBrick {
    config: SimConfig,
    motors: Vec<SimMotor>,
    noise: Option<Normal<f64>>,
    now_ms: u64,
    /// Commands on their way to the motors (with an actuation delay): when each takes
    /// effect (ms), in the order they were given.
    pending: std::collections::VecDeque<(u64, Port, OutputCommand)>,
}

impl SimBrick {
    /// Build a brick from a configuration; errors name the bad setting.
    pub fn new(config: SimConfig) -> Result<SimBrick, SimError> {
        if !(config.battery_v > 0.0 && config.battery_v <= 12.0) {
            return Err(SimError::BadBattery(config.battery_v));
        }
        if !(config.noise_deg.is_finite() && config.noise_deg >= 0.0) {
            return Err(SimError::BadNoise(config.noise_deg));
        }
        let noise = if config.noise_deg > 0.0 {
            Some(
                Normal::new(0.0, config.noise_deg)
                    .map_err(|_| SimError::BadNoise(config.noise_deg))?,
            )
        } else {
            None
        };
        let profile = &config.profile;
        let motors = Port::ALL
            .iter()
            .map(|&port| {
                let var = profile.ports[port.index()];
                let k = profile.k_rad_per_s_per_v * var.gain_scale;
                let poles = &profile.lag_poles_rad_per_s;
                let (a, b) = continuous_core(k, poles, 0.0);
                let (ah, bh) = continuous_core(k, poles, profile.hold_drag_per_s);
                let mut a_speed_row = [0.0; NX];
                for (j, v) in a_speed_row.iter_mut().enumerate() {
                    *v = a[(W, j)];
                }
                SimMotor {
                    free: zoh(&a, &b, SIM_STEP_S),
                    held: zoh(&ah, &bh, SIM_STEP_S),
                    friction_rad_per_s2: if config.friction {
                        var.friction_rad_per_s2
                    } else {
                        0.0
                    },
                    a_speed_row,
                    b_speed_v: b[(W, 0)],
                    x: StateVec::zeros(),
                    command: OutputCommand::COAST,
                    actual_pwm_pct: 0,
                    overloaded: false,
                    regulator: FirmwareRegulator::default(),
                    tacho_offset: 0,
                    live_hold: false,
                    // Each port has its own stream, derived from the seed.
                    rng: ChaCha8Rng::seed_from_u64(
                        config.seed
                            ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(port.index() as u64 + 1)),
                    ),
                }
            })
            .collect();
        Ok(SimBrick {
            config,
            motors,
            noise,
            now_ms: 0,
            pending: std::collections::VecDeque::new(),
        })
    }

    /// Simulated time, in seconds.
    pub fn now_s(&self) -> f64 {
        self.now_ms as f64 * SIM_STEP_S
    }

    /// The true angle of a port's motor, in degrees (not quantised, no noise).
    pub fn true_angle_deg(&self, port: Port) -> f64 {
        self.motors[port.index()].x[TH].to_degrees()
    }

    /// The true speed of a port's motor, in deg/s.
    pub fn true_speed_dps(&self, port: Port) -> f64 {
        self.motors[port.index()].x[W].to_degrees()
    }

    /// The firmware regulator's gains of a port (RegP/RegI/RegD).
    pub fn regulator_mut(&mut self, port: Port) -> &mut FirmwareRegulator {
        &mut self.motors[port.index()].regulator
    }

    fn held_at(&self, port: Port, t_s: f64) -> bool {
        self.motors[port.index()].live_hold
            || self
                .config
                .holds
                .iter()
                .any(|(p, h)| *p == port && h.contains(t_s))
    }

    /// A command takes effect on `port`'s output stage (the speed regulator restarts
    /// when it is switched on).
    fn apply(&mut self, port: Port, command: &OutputCommand) {
        let m = &mut self.motors[port.index()];
        let was_regulated = m.command.mode.contains(ModeBits::REGULATED)
            && m.command.regulation == RegulationMode::MotorSpeed;
        let regulated = command.mode.contains(ModeBits::REGULATED)
            && command.regulation == RegulationMode::MotorSpeed;
        if regulated && !was_regulated {
            let count = m.count();
            m.regulator.restart(count);
        }
        m.command = *command;
    }

    /// One 1 ms cycle: the commands due, the firmware's output logic, then the physics.
    fn step_1ms(&mut self) {
        while let Some(&(due, port, command)) = self.pending.front() {
            if due > self.now_ms {
                break;
            }
            self.pending.pop_front();
            self.apply(port, &command);
        }
        let t_s = self.now_s();
        let battery_v = self.config.battery_v;
        for port in Port::ALL {
            let held = self.held_at(port, t_s);
            let m = &mut self.motors[port.index()];
            // Firmware: what PWM does the output stage apply in this millisecond?
            let cmd = m.command;
            let on = cmd.mode.contains(ModeBits::MOTORON) && cmd.run_state != RunState::Idle;
            let applied_pct: i8 = if !on {
                // Idle: coast, and ActualSpeed steps toward 0 by 1 per ms.
                m.actual_pwm_pct -= m.actual_pwm_pct.signum();
                0
            } else if cmd.mode.contains(ModeBits::REGULATED)
                && cmd.regulation == RegulationMode::MotorSpeed
            {
                let count = m.count();
                if let Some((out, overloaded)) = m.regulator.tick_1ms(count, cmd.power_pct) {
                    m.actual_pwm_pct = out;
                    m.overloaded = overloaded;
                }
                m.actual_pwm_pct
            } else {
                m.actual_pwm_pct = cmd.power_pct;
                m.overloaded = false;
                cmd.power_pct
            };
            let volts = f64::from(applied_pct) / 100.0 * battery_v;
            let core = if held { m.held } else { m.free };
            let fc = m.friction_rad_per_s2;
            if fc == 0.0 {
                m.x = core.ad * m.x + core.bd * nalgebra::Vector2::new(volts, 0.0);
                continue;
            }
            // Coulomb friction: a constant deceleration against the motion; at rest the
            // motor sticks until the drive exceeds it.
            let w = m.x[W];
            let drive: f64 =
                (0..NX).map(|j| m.a_speed_row[j] * m.x[j]).sum::<f64>() + m.b_speed_v * volts;
            let stuck = w == 0.0 && drive.abs() <= fc;
            let dir = if w != 0.0 { w.signum() } else { drive.signum() };
            let before = m.x;
            m.x = core.ad * m.x + core.bd * nalgebra::Vector2::new(volts, dir * fc);
            if stuck {
                m.x[W] = 0.0;
                m.x[TH] = before[TH];
            } else if m.x[W].signum() != dir && m.x[W] != 0.0 {
                // Friction cannot reverse the motion: the motor stops within the step.
                m.x[W] = 0.0;
            }
        }
        self.now_ms += 1;
    }
}

impl Backend for SimBrick {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            name: "sim".to_string(),
            profile: Some(self.config.profile.name.to_string()),
            simulated: true,
            firmware: None,
        }
    }

    fn advance_to(&mut self, t_s: f64) -> Result<(), BackendError> {
        if !t_s.is_finite() || t_s < 0.0 {
            return Err(BackendError::OutOfRange {
                what: "simulation time",
                detail: format!("{t_s} s"),
            });
        }
        let target_ms = (t_s / SIM_STEP_S).round() as u64;
        while self.now_ms < target_ms {
            self.step_1ms();
        }
        Ok(())
    }

    fn read_port(&mut self, port: Port) -> Result<PortState, BackendError> {
        let noise = self.noise;
        let m = &mut self.motors[port.index()];
        let mut angle_deg = m.x[TH].to_degrees();
        if let Some(n) = noise {
            angle_deg += n.sample(&mut m.rng);
        }
        Ok(PortState {
            tacho_deg: angle_deg.floor() as i32 - m.tacho_offset,
            actual_pwm_pct: m.actual_pwm_pct,
            command: m.command,
            overloaded: m.overloaded,
        })
    }

    fn set_output(&mut self, port: Port, command: &OutputCommand) -> Result<(), BackendError> {
        if !(-100..=100).contains(&command.power_pct) {
            return Err(BackendError::OutOfRange {
                what: "power",
                detail: format!("{} % on port {port} (allowed -100..100)", command.power_pct),
            });
        }
        if self.config.actuation_delay_ms > 0 {
            let due = self.now_ms + u64::from(self.config.actuation_delay_ms);
            self.pending.push_back((due, port, *command));
        } else {
            self.apply(port, command);
        }
        Ok(())
    }

    fn reset_tacho(&mut self, port: Port) -> Result<(), BackendError> {
        let m = &mut self.motors[port.index()];
        m.tacho_offset = m.count();
        Ok(())
    }

    fn battery_v(&mut self) -> Result<f64, BackendError> {
        Ok(self.config.battery_v)
    }

    fn stop_all(&mut self) -> Result<(), BackendError> {
        // A stop is not a command on its way: it takes effect at once, and nothing still
        // on its way may start a motor again.
        self.pending.clear();
        for port in Port::ALL {
            self.apply(port, &OutputCommand::COAST);
        }
        Ok(())
    }

    fn set_regulator_pid(&mut self, port: Port, pid: [u8; 3]) -> Result<(), BackendError> {
        let r = self.regulator_mut(port);
        r.reg_p = pid[0];
        r.reg_i = pid[1];
        r.reg_d = pid[2];
        Ok(())
    }

    fn set_hold(&mut self, port: Port, held: bool) -> Result<(), BackendError> {
        self.motors[port.index()].live_hold = held;
        Ok(())
    }

    fn is_held(&self, port: Port) -> bool {
        self.held_at(port, self.now_s())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paper 000's model (6) step response for a voltage step `v`, in radians:
    /// `K ωn²/(s(s+ωn)²)` gives `y = K v (t − 2/ωn + (t + 2/ωn) e^{−ωn t})`.
    fn model6_rad(t: f64, v: f64) -> f64 {
        let k = 3920.0 / 2025.0;
        let wn = 45.0;
        k * v * (t - 2.0 / wn + (t + 2.0 / wn) * (-wn * t).exp())
    }

    #[test]
    fn paper000_profile_is_the_paper_model() {
        // K·p₁·p₂ / (s (s + p₁)(s + p₂)) is control::ident::PAPER_MODEL, the one
        // definition of model (6) as a transfer function.
        let p = MotorProfile::paper000();
        let (num, den) = crate::control::ident::PAPER_MODEL;
        let [a, b] = p.lag_poles_rad_per_s[..] else {
            panic!("two lags")
        };
        assert!((p.k_rad_per_s_per_v * a * b - num[0]).abs() < 1e-9);
        assert_eq!(den, [1.0, a + b, a * b, 0.0]);
    }

    #[test]
    fn exact_core_matches_model_6_without_quantisation() {
        let mut sim = SimBrick::new(SimConfig::default()).unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(100)).unwrap();
        for k in 1..=2000 {
            let t = k as f64 * 0.005;
            sim.advance_to(t).unwrap();
            let want = model6_rad(t, 8.28).to_degrees();
            let got = sim.true_angle_deg(Port::A);
            // Exact discretisation: agreement to rounding error, not to a few percent.
            assert!(
                (got - want).abs() < 1e-6 * want.abs().max(1.0),
                "t={t}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn firmware_regulator_first_period_by_hand() {
        // From rest, target 50: err = 0 - 0 + 50 = 50; pv = min(150, 100) = 100;
        // dv = (50 - 0) * 1 = 50; acc = (0 + 50) / 4 = 12; iv = 12;
        // out = (100 + 12 + 50) / 2 = 81.
        let mut r = FirmwareRegulator::default();
        assert_eq!(r.regulate(0, 50), (81, false));
        // Next period the motor did 40 counts: err = 50 - 40 + 50 = 60; pv = 100;
        // dv = 10; acc = (36 + 60) / 4 = 24; iv = 24; out = 134 / 2 = 67.
        assert_eq!(r.regulate(40, 50), (67, false));
    }

    #[test]
    fn firmware_regulator_clamps_and_flags_overload() {
        let mut r = FirmwareRegulator::default();
        // Wheel blocked: the error grows until it is clamped at 32000/96 = 333 (the
        // firmware divides by the raw RegP). While it grows, D pushes the sum past 100 and
        // the output is flagged overloaded; once clamped, P = I = 100 and D = 0 give
        // exactly (100 + 100 + 0)/2 = 100, which the firmware does not flag.
        let outs: Vec<(i8, bool)> = (0..20).map(|_| r.regulate(0, 50)).collect();
        assert_eq!(r.old_err, 333);
        // err 50: (100 + 12 + 50)/2 = 81; err 100: acc (36 + 100)/4 = 34, (100 + 34 + 50)/2
        // = 92; err 150: acc (102 + 150)/4 = 63, (100 + 63 + 50)/2 = 106 -> 100, overloaded.
        assert_eq!(&outs[..3], &[(81, false), (92, false), (100, true)]);
        assert_eq!(outs[19], (100, false));
        assert!(outs[2..].iter().all(|o| o.0 == 100));
    }

    #[test]
    fn hold_interval_parsing() {
        let h: HoldInterval = "3..3.5".parse().unwrap();
        assert_eq!(
            h,
            HoldInterval {
                start_s: 3.0,
                end_s: 3.5
            }
        );
        assert!(h.contains(3.0) && h.contains(3.499) && !h.contains(3.5));
        let e = "3.5..3".parse::<HoldInterval>().unwrap_err();
        assert!(e.to_string().contains("END must be later"), "{e}");
        assert!("x..3".parse::<HoldInterval>().is_err());
        assert!("3".parse::<HoldInterval>().is_err());
    }

    #[test]
    fn friction_sticks_below_breakaway_and_moves_above() {
        let cfg = SimConfig {
            friction: true,
            ..SimConfig::default()
        };
        let mut sim = SimBrick::new(cfg).unwrap();
        // Port A: 25 rad/s² of friction; 1 % PWM drives 45·1.9358·0.0828 = 7.2 rad/s² at
        // rest, 3 % drives 21.6, 4 % drives 28.9 rad/s².
        sim.set_output(Port::A, &OutputCommand::pwm(3)).unwrap();
        sim.advance_to(1.0).unwrap();
        assert_eq!(sim.true_angle_deg(Port::A), 0.0);
        sim.set_output(Port::A, &OutputCommand::pwm(4)).unwrap();
        sim.advance_to(2.0).unwrap();
        assert!(sim.true_angle_deg(Port::A) > 1.0);
    }

    #[test]
    fn a_link_delay_holds_each_command_back_and_a_stop_is_at_once() {
        let mut sim = SimBrick::new(SimConfig {
            actuation_delay_ms: 30,
            ..SimConfig::default()
        })
        .unwrap();
        sim.set_output(Port::A, &OutputCommand::pwm(100)).unwrap();
        sim.advance_to(0.030).unwrap();
        // For 30 ms the command is on its way: nothing applied, the motor still.
        assert_eq!(sim.read_port(Port::A).unwrap().actual_pwm_pct, 0);
        assert_eq!(sim.true_angle_deg(Port::A), 0.0);
        sim.advance_to(0.031).unwrap();
        assert_eq!(sim.read_port(Port::A).unwrap().actual_pwm_pct, 100);
        let mut undelayed = SimBrick::new(SimConfig::default()).unwrap();
        undelayed
            .set_output(Port::A, &OutputCommand::pwm(100))
            .unwrap();
        undelayed.advance_to(0.100).unwrap();
        sim.advance_to(0.130).unwrap();
        // Shifted by exactly 30 ms, the same motion.
        assert!((sim.true_angle_deg(Port::A) - undelayed.true_angle_deg(Port::A)).abs() < 1e-9);
        // A command still on its way when the motors are stopped never arrives.
        sim.set_output(Port::A, &OutputCommand::pwm(-100)).unwrap();
        sim.stop_all().unwrap();
        sim.advance_to(0.200).unwrap();
        let st = sim.read_port(Port::A).unwrap();
        assert_eq!(st.command, OutputCommand::COAST);
    }
}
