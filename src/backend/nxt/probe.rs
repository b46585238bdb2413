//! `nxtscope probe`: find the bricks on every link — every NXT on USB and the given
//! Bluetooth serial ports (by default the `/dev/rfcomm*` that exist) — and ask each for
//! its name, firmware and battery. It never fails as a whole: whatever went wrong
//! (libusb unavailable, permission denied with the udev advice, a busy brick, a serial
//! port that does not answer) becomes one clear message in the report's `problems`.

use std::path::{Path, PathBuf};

use super::brick::{NxtClient, NxtError};
use super::codec::{Command, Reply};
use super::serial::{SerialTransport, Transport};
use super::usb::UsbTransport;

/// One brick that answered.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BrickInfo {
    /// The link it answered on: "usb bus 1 dev 5" or "serial:/dev/rfcomm0".
    pub link: String,
    pub name: String,
    /// Firmware version, "1.29".
    pub firmware: String,
    /// Protocol version, "1.124".
    pub protocol: String,
    pub battery_v: f64,
    /// "00:16:53:0A:1B:2C".
    pub bt_address: String,
}

/// What a probe found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProbeReport {
    pub bricks: Vec<BrickInfo>,
    /// One clear message per thing that failed.
    pub problems: Vec<String>,
}

/// A Bluetooth address, "00:16:53:0A:1B:2C".
fn bt_address(bytes: &[u8; 6]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(":")
}

fn unexpected(command: &'static str, reply: &Reply) -> NxtError {
    NxtError::Unexpected {
        command,
        reply: format!("{reply:?}"),
    }
}

/// Ask one transport's brick for name, firmware and battery (GETDEVICEINFO,
/// GETFIRMWAREVERSION, GETBATTERYLEVEL) through `NxtClient`.
pub fn describe(transport: Box<dyn Transport>) -> Result<BrickInfo, NxtError> {
    let mut client = NxtClient::new(transport);
    let link = client.name();
    let info = match client.call(&Command::GetDeviceInfo)? {
        Reply::DeviceInfo(d) => d,
        other => return Err(unexpected("GETDEVICEINFO", &other)),
    };
    let (protocol, firmware) = match client.call(&Command::GetFirmwareVersion)? {
        Reply::FirmwareVersion { protocol, firmware } => (protocol, firmware),
        other => return Err(unexpected("GETFIRMWAREVERSION", &other)),
    };
    let versions = crate::backend::FirmwareVersion::from_reply(firmware, protocol);
    let millivolts = match client.call(&Command::GetBatteryLevel)? {
        Reply::Battery { millivolts } => millivolts,
        other => return Err(unexpected("GETBATTERYLEVEL", &other)),
    };
    Ok(BrickInfo {
        link,
        name: info.name,
        firmware: versions.firmware,
        protocol: versions.protocol,
        battery_v: f64::from(millivolts) / 1000.0,
        bt_address: bt_address(&info.bt_address),
    })
}

/// Probe USB (all NXTs) and the given serial paths (default: /dev/rfcomm* that exist).
/// Never panics; never fails as a whole — what went wrong goes into `problems`.
pub fn probe(serial_paths: &[PathBuf]) -> ProbeReport {
    let mut report = ProbeReport {
        bricks: Vec::new(),
        problems: Vec::new(),
    };
    probe_usb(&mut report);
    let defaults;
    let paths = if serial_paths.is_empty() {
        defaults = rfcomm_paths();
        &defaults[..]
    } else {
        serial_paths
    };
    for path in paths {
        probe_serial(path, &mut report);
    }
    report
}

fn probe_usb(report: &mut ProbeReport) {
    let each = match UsbTransport::open_each() {
        Ok(each) => each,
        Err(e) => {
            report.problems.push(e.to_string());
            return;
        }
    };
    for opened in each {
        match opened {
            Ok(t) => {
                let link = t.name();
                match describe(Box::new(t)) {
                    Ok(info) => report.bricks.push(info),
                    Err(e) => report
                        .problems
                        .push(format!("{link}: the brick did not answer: {e}")),
                }
            }
            Err(e) => report.problems.push(e.to_string()),
        }
    }
}

fn probe_serial(path: &Path, report: &mut ProbeReport) {
    match SerialTransport::open(path) {
        Ok(t) => {
            let link = t.name();
            match describe(Box::new(t)) {
                Ok(info) => report.bricks.push(info),
                // Nothing came back at all: the brick is not there.
                Err(
                    e @ NxtError::Link {
                        source: super::serial::LinkError::Timeout { .. },
                        ..
                    },
                ) => report.problems.push(format!(
                    "{link}: no brick answered (is it switched on, paired and in range?): {e}"
                )),
                // Something answered, but not as an NXT does.
                Err(e) => report.problems.push(format!(
                    "{link}: something answered, but not as an NXT brick does (another device \
                     on this port, or a link that garbles): {e}"
                )),
            }
        }
        Err(e) => report.problems.push(e.to_string()),
    }
}

/// The rfcomm number of a `/dev` entry's name: `rfcomm0` → 0.
fn rfcomm_number(name: &str) -> Option<u32> {
    let digits = name.strip_prefix("rfcomm")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The /dev/rfcomm* device files that exist.
pub fn rfcomm_paths() -> Vec<PathBuf> {
    let Ok(dir) = std::fs::read_dir("/dev") else {
        return Vec::new();
    };
    let mut found: Vec<(u32, PathBuf)> = dir
        .filter_map(Result::ok)
        .filter_map(|e| {
            let n = rfcomm_number(e.file_name().to_str()?)?;
            Some((n, e.path()))
        })
        .collect();
    found.sort();
    found.into_iter().map(|(_, p)| p).collect()
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;
    use crate::backend::nxt::emulate::{Emulator, EmulatorConfig};

    #[test]
    fn versions_and_addresses_are_formatted_as_the_nxt_tools_do() {
        let v = crate::backend::FirmwareVersion::from_reply((1, 29), (1, 124));
        assert_eq!(
            (v.firmware.as_str(), v.protocol.as_str()),
            ("1.29", "1.124")
        );
        let v = crate::backend::FirmwareVersion::from_reply((1, 5), (0, 0));
        assert_eq!((v.firmware.as_str(), v.protocol.as_str()), ("1.05", "0.00"));
        assert_eq!(
            bt_address(&[0x00, 0x16, 0x53, 0x0a, 0x1b, 0x2c]),
            "00:16:53:0A:1B:2C"
        );
    }

    #[test]
    fn rfcomm_names() {
        assert_eq!(rfcomm_number("rfcomm0"), Some(0));
        assert_eq!(rfcomm_number("rfcomm12"), Some(12));
        assert_eq!(rfcomm_number("rfcomm"), None);
        assert_eq!(rfcomm_number("rfcommx"), None);
        assert_eq!(rfcomm_number("ttyS0"), None);
        // rfcomm_paths against a listing of /dev made here without rfcomm_number: every
        // "rfcomm" + digits entry, in numeric order. On a machine without Bluetooth
        // serial ports both are empty, and an rfcomm_paths that let anything else through
        // (ttyS0, rfcommx, …) fails.
        let mut expected: Vec<(u32, PathBuf)> = std::fs::read_dir("/dev")
            .unwrap()
            .filter_map(Result::ok)
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                let digits = name.strip_prefix("rfcomm")?;
                if digits.is_empty() || !digits.chars().all(|c| c.is_ascii_digit()) {
                    return None;
                }
                Some((digits.parse().ok()?, e.path()))
            })
            .collect();
        expected.sort();
        let expected: Vec<PathBuf> = expected.into_iter().map(|(_, p)| p).collect();
        assert_eq!(rfcomm_paths(), expected);
        // The order is numeric, not by name: rfcomm2 before rfcomm10.
        assert!(rfcomm_number("rfcomm2") < rfcomm_number("rfcomm10"));
        assert!("rfcomm10" < "rfcomm2", "so a sort by name would be wrong");
    }

    /// Whether `p` is one of the messages [`probe_usb`] gives when it finds no brick
    /// it can use.
    fn is_usb_problem(p: &str) -> bool {
        p.starts_with("libusb unavailable: ")
            || p.starts_with("no NXT brick on USB")
            || p.contains("permission denied")
            || p.contains("busy")
            || p.starts_with("USB: ")
            || p.starts_with("usb ")
    }

    #[test]
    fn every_link_probed_is_accounted_for_once() {
        // Two serial ports that do not exist, given explicitly (so /dev/rfcomm* plays no
        // part): each is exactly one problem naming it, in the order given, after what USB
        // said. USB says something on every machine: a brick per NXT found, else one
        // problem (libusb missing, or no NXT on USB).
        let missing = [
            PathBuf::from("/dev/nxtscope-missing-1"),
            PathBuf::from("/dev/nxtscope-missing-2"),
        ];
        let report = probe(&missing);
        println!("probe of two missing ports on this machine: {report:#?}");
        let names_missing = |p: &str| p.contains("nxtscope-missing-");
        let serial: Vec<&String> = report
            .problems
            .iter()
            .filter(|p| names_missing(p))
            .collect();
        assert_eq!(serial.len(), 2, "{report:?}");
        assert!(serial[0].contains("/dev/nxtscope-missing-1") && serial[0].contains("cannot open"));
        assert!(serial[1].contains("/dev/nxtscope-missing-2") && serial[1].contains("cannot open"));
        // The serial problems come last, after USB's.
        let n = report.problems.len();
        assert!(names_missing(&report.problems[n - 1]) && names_missing(&report.problems[n - 2]));
        let usb_problems = &report.problems[..n - 2];
        assert!(usb_problems.iter().all(|p| is_usb_problem(p)), "{report:?}");
        assert!(
            report.bricks.iter().all(|b| b.link.starts_with("usb")),
            "{report:?}"
        );
        assert!(
            usb_problems.len() + report.bricks.len() >= 1,
            "USB said nothing: {report:?}"
        );
    }

    #[test]
    fn probe_without_bricks_explains_why() {
        let report = probe(&[]);
        println!("probe(&[]) on this machine: {report:#?}");
        // USB first: a brick, or a message saying why there is none. (Was: only checked
        // when no brick answered, so a machine with a brick skipped it.)
        let usb_bricks = report
            .bricks
            .iter()
            .filter(|b| b.link.starts_with("usb"))
            .count();
        assert!(
            usb_bricks > 0 || report.problems.first().is_some_and(|p| is_usb_problem(p)),
            "{report:?}"
        );
        // With no serial path given, the /dev/rfcomm* that exist are probed: each one is a
        // brick or a problem naming it, and nothing else is there.
        let rfcomm = rfcomm_paths();
        for path in &rfcomm {
            let shown = path.display().to_string();
            let bricks = report.bricks.iter().filter(|b| b.link.contains(&shown));
            let problems = report.problems.iter().filter(|p| p.contains(&shown));
            assert_eq!(bricks.count() + problems.count(), 1, "{shown}: {report:?}");
        }
        // Everything else in the report is USB's.
        let names_rfcomm = |s: &str| rfcomm.iter().any(|p| s.contains(&p.display().to_string()));
        let rest: Vec<&String> = report
            .problems
            .iter()
            .filter(|p| !names_rfcomm(p))
            .collect();
        assert!(rest.iter().all(|p| is_usb_problem(p)), "{report:?}");
        assert!(
            report
                .bricks
                .iter()
                .all(|b| b.link.starts_with("usb") || names_rfcomm(&b.link)),
            "{report:?}"
        );
        for p in &report.problems {
            assert!(!p.is_empty());
        }
        // It serialises (for `nxtscope probe --json`).
        let json = serde_json::to_string(&report).unwrap();
        assert!(json.contains("\"problems\""));
    }

    #[test]
    fn a_serial_port_that_does_not_exist_is_a_problem_not_a_failure() {
        let missing = PathBuf::from("/dev/nxtscope-no-such-port");
        let report = probe(std::slice::from_ref(&missing));
        assert!(
            report
                .problems
                .iter()
                .any(|p| p.contains("/dev/nxtscope-no-such-port") && p.contains("cannot open")),
            "{report:?}"
        );
        assert!(
            !report
                .bricks
                .iter()
                .any(|b| b.link.contains("nxtscope-no-such-port"))
        );
    }

    #[test]
    fn describe_and_probe_the_virtual_brick() {
        let mut emu = Emulator::open(EmulatorConfig::default()).unwrap();
        let path = emu.path().to_path_buf();
        let stop = Arc::new(AtomicBool::new(false));
        let server = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || emu.serve(&stop))
        };

        let t = SerialTransport::open(&path).unwrap();
        let info = describe(Box::new(t));
        let report = probe(std::slice::from_ref(&path));

        stop.store(true, Ordering::Relaxed);
        let served = server.join().expect("the virtual brick's thread panicked");
        served.unwrap();

        let info = info.unwrap();
        assert_eq!(info.link, format!("serial:{}", path.display()));
        assert_eq!(info.name, "nxtscope-sim");
        assert_eq!(info.firmware, "1.29");
        assert_eq!(info.protocol, "1.124");
        assert!((info.battery_v - 8.28).abs() < 1e-9, "{}", info.battery_v);
        assert!(
            info.bt_address.starts_with("00:16:53:"),
            "{}",
            info.bt_address
        );

        let listed: Vec<_> = report
            .bricks
            .iter()
            .filter(|b| b.link == info.link)
            .collect();
        assert_eq!(listed.len(), 1, "{report:?}");
        assert_eq!(listed[0].name, "nxtscope-sim");
        assert_eq!(listed[0].firmware, "1.29");
        assert!(
            !report.problems.iter().any(|p| p.contains("serial:")),
            "{report:?}"
        );
    }

    #[test]
    fn a_port_that_answers_garbage_is_not_called_silent() {
        for (config, says) in [
            (
                EmulatorConfig {
                    garbage_after: Some(0),
                    ..EmulatorConfig::default()
                },
                "something answered, but not as an NXT brick does",
            ),
            (
                EmulatorConfig {
                    drop_after: Some(0),
                    ..EmulatorConfig::default()
                },
                "no brick answered (is it switched on, paired and in range?)",
            ),
        ] {
            let mut emu = Emulator::open(config).unwrap();
            let path = emu.path().to_path_buf();
            let stop = Arc::new(AtomicBool::new(false));
            let server = {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || emu.serve(&stop))
            };
            let report = probe(std::slice::from_ref(&path));
            stop.store(true, Ordering::Relaxed);
            let _ = server.join();
            let link = format!("serial:{}: ", path.display());
            assert!(
                report
                    .problems
                    .iter()
                    .any(|p| p.starts_with(&link) && p.contains(says)),
                "{says}: {report:?}"
            );
        }
    }
}
