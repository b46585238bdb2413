//! The dead-man stop: a brick with the stock firmware (1.29) keeps a motor at its last
//! power for ever when the host goes silent (killed, unplugged, a laptop lid closed,
//! Bluetooth out of range): nothing in its output or command modules times a host out.
//! What the firmware does offer is the tacho limit, and that is what this builds on.
//!
//! With every command nxtscope sends a motor (once a tick, whether the power changed or
//! not), it writes the motor's IO-map block in one no-reply WRITE IO MAP with
//! `UPDATE_RESET_COUNT | UPDATE_SPEED | UPDATE_TACHO_LIMIT | UPDATE_MODE` in Flags and a
//! small tacho limit `L`. The firmware's `cOutputCtrl` (c_output.c) applies those flags
//! at its next 1 ms cycle in that order (stock 1.29 sets the limit before the mode;
//! later community firmware swaps the two, which changes nothing here):
//! - `dOutputResetTachoLimit` (d_output.c) zeroes TachoCount (`CurrentCaptureCount`) and
//!   the count to run. It leaves RotationCount, which is the angle nxtscope reads, and
//!   `DeltaCaptureCount`, which the firmware's speed regulation runs on
//!   (`dOutputCalculateMotorPosition`): neither the host's position loop nor lab 1's
//!   firmware regulation sees the reset.
//! - `dOutputSetSpeed` changes nothing when power, run state and turn ratio are as
//!   before (the same command again), so resending it every tick does not restart the
//!   motor or its regulation.
//! - `dOutputSetTachoLimit` sets the count to run to ±`L`, with the sign of the power
//!   just set (from the zero just made: the limits do not accumulate, as repeated
//!   SETOUTPUTSTATEs with a limit would).
//! - The mode's `dOutputEnableRegulation` resets the regulator's state only for a set
//!   speed of 0, so lab 1's regulation goes on undisturbed.
//! - Then every ms `dOutputTachoLimitControl` sets the run state (and the regulation) to
//!   IDLE once TachoCount passes `L` in the direction of the power, and
//!   `dOutputMotorIdleControl` coasts the motor.
//!
//! So while the host keeps talking, each tick re-arms the limit before the motor gets
//! there; when it goes silent, the motor coasts after at most `L` degrees. `L` is worked
//! out here from the power, the measured speed and the control period ([`travel_deg`]),
//! so that a healthy loop never reaches it (not even with a tick or two late) and a
//! silent host's motor stops within about 0.3–0.7 s, inside 1 s.
//!
//! What it cannot cover, said in the README and in the TUI's help:
//! - a stalled or held motor, or one that creeps slower than `L` per second: the limit
//!   is never reached, so it keeps its last power (a low power near a position loop's
//!   set-point, or a wheel held against it);
//! - a motor turned backwards by hand against its power (the count runs away from the
//!   limit);
//! - a motor commanded by someone else (a program on the brick, another client) or before
//!   nxtscope's first command;
//! - the stop is a coast, not a brake.

/// The smallest tacho limit, in degrees: the encoder's few degrees of play.
pub const MIN_TRAVEL_DEG: u32 = 5;

/// The motor's speed per volt, in deg/s/V: paper 000's fitted K = 1.9356 rad/s/V.
const K_DPS_PER_V: f64 = 1.9356 * 180.0 / std::f64::consts::PI;

/// A motor may be this much faster than the paper's (another motor, a fresh battery).
const SPEED_MARGIN: f64 = 1.25;

/// The motor's mechanical time constant, in s: paper 000's double pole at 45 rad/s gives
/// 2/45 = 0.044 s; 0.1 s, twice that, is the time over which a motor that is faster than its power
/// holds slows to that power's speed.
const SLOW_DOWN_S: f64 = 0.1;

/// How the motor is driven, for the speed its power leads to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Unregulated PWM at this power, in % (the PID's output).
    Pwm { power_pct: f64, battery_v: f64 },
    /// The firmware's speed regulation at this set-point, in % (10 deg/s per %).
    Regulated { speed_pct: f64 },
}

impl Drive {
    /// The speed this drive leads to, with the margin, in deg/s.
    pub fn speed_dps(self) -> f64 {
        match self {
            Drive::Pwm {
                power_pct,
                battery_v,
            } => power_pct.abs() / 100.0 * battery_v * K_DPS_PER_V * SPEED_MARGIN,
            // `dOutputCalculateMotorPosition`: the target is the set-point in counts per
            // 100 ms, i.e. 10 deg/s per %.
            Drive::Regulated { speed_pct } => speed_pct.abs() * 10.0 * SPEED_MARGIN,
        }
    }
}

/// The dead-man window for a control period: ten periods, at least 0.3 s and at most
/// 0.6 s. A motor that keeps the speed its power gives covers its limit in this time, so
/// it stops within about 0.7 s of the last command, and a healthy loop must stall for
/// 0.3 s (a machine that is very busy) before the limit is reached.
pub fn window_s(period_s: f64) -> f64 {
    (10.0 * period_s).clamp(0.3, 0.6)
}

/// The tacho limit for one command, in degrees:
/// `L = 5° + W·ω_P + max(0.1 s, 3T)·max(0, |ω| − ω_P)`, where `W` is
/// [`window_s`], `ω_P` the speed the drive leads to (with a 25 % margin) and `ω` the
/// measured speed. The first term covers the power's own travel for `W`, the second the
/// extra travel of a motor that is faster than its new power (braking from full speed)
/// while it slows down. A healthy loop travels `|ω|·T` between commands, far short of
/// `L` even with two ticks late.
pub fn travel_deg(drive: Drive, measured_dps: f64, period_s: f64) -> u32 {
    let w_p = drive.speed_dps();
    let w = measured_dps.abs();
    let slow = SLOW_DOWN_S.max(3.0 * period_s);
    let l = f64::from(MIN_TRAVEL_DEG) + window_s(period_s) * w_p + slow * (w - w_p).max(0.0);
    // The brick takes whole degrees; a limit too large to mean anything is capped at a
    // turn every 0.5 s of the fastest motor (no NaN or infinity reaches the brick).
    if l.is_finite() {
        l.ceil().clamp(f64::from(MIN_TRAVEL_DEG), 2_000.0) as u32
    } else {
        2_000
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: f64 = 8.28;

    #[test]
    fn full_power_at_20_ms_stops_within_four_tenths_of_a_second() {
        // ω_P = 8.28 V × 110.90 deg/s/V × 1.25 = 1147.8 deg/s; W = 0.3 s.
        let d = Drive::Pwm {
            power_pct: 100.0,
            battery_v: V,
        };
        assert!((d.speed_dps() - 1147.8).abs() < 0.1, "{}", d.speed_dps());
        let l = travel_deg(d, 900.0, 0.020);
        assert_eq!(l, 350); // 5 + 344.3 → 350
        // At the motor's 918 deg/s the limit is reached 0.38 s after the last command…
        assert!(f64::from(l) / 918.0 < 0.39);
        // …and a healthy loop travels 18° a tick: it must stall for 0.3 s to reach it.
        assert!(15.0 * 918.0 * 0.020 < f64::from(l));
    }

    #[test]
    fn braking_from_full_speed_allows_for_the_slow_down() {
        // Power 5 % at 900 deg/s: ω_P = 57.4; 5 + 17.2 + 0.1 × 842.6 = 106.5 → 107.
        let l = travel_deg(
            Drive::Pwm {
                power_pct: 5.0,
                battery_v: V,
            },
            900.0,
            0.020,
        );
        assert_eq!(l, 107);
        // One tick at 900 deg/s is 18°, two 36°: a late tick does not trip it.
        assert!(2.0 * 900.0 * 0.020 < f64::from(l));
    }

    #[test]
    fn at_rest_the_limit_is_the_minimum_travel() {
        let l = travel_deg(
            Drive::Pwm {
                power_pct: 0.0,
                battery_v: V,
            },
            0.0,
            0.020,
        );
        assert_eq!(l, MIN_TRAVEL_DEG);
    }

    #[test]
    fn lab_1_regulation_at_50_percent() {
        // Target 500 deg/s, ×1.25 = 625 deg/s; W = 0.3 s → 5 + 187.5 = 192.5 → 193.
        let l = travel_deg(Drive::Regulated { speed_pct: 50.0 }, 500.0, 0.020);
        assert_eq!(l, 193);
        // A host that stops at 500 deg/s leaves a motor that coasts after 0.39 s.
        assert!(f64::from(l) / 500.0 < 0.39);
    }

    #[test]
    fn a_slow_bluetooth_loop_gets_a_longer_window_but_still_stops_well_within_a_second() {
        assert_eq!(window_s(0.040), 0.4);
        assert_eq!(window_s(0.200), 0.6);
        assert_eq!(window_s(0.005), 0.3);
        let l = travel_deg(
            Drive::Pwm {
                power_pct: 100.0,
                battery_v: V,
            },
            918.0,
            0.040,
        );
        // 5 + 0.4 × 1147.8 = 464.1 → 465°: 0.51 s at 918 deg/s.
        assert_eq!(l, 465);
        assert!(f64::from(l) / 918.0 < 0.51);
    }

    #[test]
    fn nonsense_never_reaches_the_brick() {
        let d = Drive::Pwm {
            power_pct: f64::NAN,
            battery_v: V,
        };
        assert_eq!(travel_deg(d, 0.0, 0.02), 2_000);
        assert_eq!(travel_deg(d, f64::INFINITY, 0.02), 2_000);
    }
}
