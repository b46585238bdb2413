//! The USB transport: an NXT brick (vendor `0x0694`, product `0x0002`) through libusb,
//! compiled in. Opening one resets it (as nxt-python does), selects configuration 1 and
//! claims interface 0; then every telegram is one bulk transfer to endpoint `0x01` and
//! every reply one bulk transfer of at most 64 bytes from `0x82`, with no framing. A
//! private libusb context is used, never the global one, so that a machine without
//! `/dev/bus/usb` (a container) gets [`UsbError::Unavailable`] instead of a panic; and
//! the classic "brick not found, but it works under sudo" is reported as
//! [`UsbError::PermissionDenied`], which names the udev rule in [`UDEV_RULE_FILE`] and
//! how to install it.
//!
//! The bulk endpoints are behind [`BulkEndpoints`], so that everything above them (no
//! framing, the 64-byte reply buffer, short writes, libusb errors as typed
//! [`LinkError`]s) runs in tests without a brick: [`UsbTransport::with_endpoints`] takes
//! any implementation, e.g. the fake brick of [`super::usb_fake`].

use std::io;
use std::path::PathBuf;
use std::time::Duration;

use rusb::UsbContext;

use super::serial::{LinkError, Transport};

/// LEGO's USB vendor id.
pub const VENDOR_ID: u16 = 0x0694;
/// The NXT's product id (running the standard firmware).
pub const PRODUCT_ID: u16 = 0x0002;
/// The udev rule that lets a logged-in user open the brick, relative to the source tree.
pub const UDEV_RULE_FILE: &str = "contrib/60-nxtscope.rules";

/// The configuration the brick is used in.
pub const CONFIGURATION: u8 = 1;
/// The interface that carries the telegrams.
pub const INTERFACE: u8 = 0;
/// Bulk OUT endpoint (host to brick).
pub const ENDPOINT_OUT: u8 = 0x01;
/// Bulk IN endpoint (brick to host).
pub const ENDPOINT_IN: u8 = 0x82;
/// A telegram, and a reply, fit in one packet of this many bytes.
pub const PACKET_LEN: usize = 64;
/// Time-out of a transfer, as the mature clients use.
pub const TIMEOUT: Duration = Duration::from_millis(1000);

/// How long a brick that re-enumerated after the reset is given to come back.
const REENUMERATE_WAIT: Duration = Duration::from_millis(1500);

/// What can go wrong finding and opening a brick on USB.
#[derive(Debug, thiserror::Error)]
pub enum UsbError {
    #[error("libusb unavailable: {0} (no /dev/bus/usb? in a container, pass the USB bus through)")]
    Unavailable(String),
    #[error(
        "no NXT brick on USB (vendor 0694, product 0002): is it switched on and plugged in? \
         (if it is found under sudo, the udev rule {UDEV_RULE_FILE} is missing: see contrib/README.md)"
    )]
    NotFound,
    #[error(
        "permission denied opening the NXT on bus {bus} device {address}: install the udev rule: \
         sudo cp {UDEV_RULE_FILE} /etc/udev/rules.d/ && sudo udevadm control --reload && \
         sudo udevadm trigger, then re-plug the brick (it works under sudo because root may \
         open any device)"
    )]
    PermissionDenied { bus: u8, address: u8 },
    #[error(
        "the NXT on bus {bus} device {address} is busy: another program (NeXTTool, nxt-python, \
         a second nxtscope) has it"
    )]
    Busy { bus: u8, address: u8 },
    #[error("USB: {what}: {source}")]
    Usb {
        what: &'static str,
        #[source]
        source: rusb::Error,
    },
}

/// Map a rusb error while opening/claiming to the typed error (Access → PermissionDenied,
/// Busy → Busy, others → Usb).
pub fn classify(e: rusb::Error, what: &'static str, bus: u8, address: u8) -> UsbError {
    match e {
        rusb::Error::Access => UsbError::PermissionDenied { bus, address },
        rusb::Error::Busy => UsbError::Busy { bus, address },
        source => UsbError::Usb { what, source },
    }
}

/// The `std::io` kind closest to a libusb error, for [`LinkError`]'s sources.
fn io_kind(e: rusb::Error) -> io::ErrorKind {
    match e {
        rusb::Error::Access => io::ErrorKind::PermissionDenied,
        rusb::Error::NoDevice => io::ErrorKind::NotConnected,
        rusb::Error::NotFound => io::ErrorKind::NotFound,
        rusb::Error::Busy => io::ErrorKind::ResourceBusy,
        rusb::Error::Timeout => io::ErrorKind::TimedOut,
        rusb::Error::Pipe => io::ErrorKind::BrokenPipe,
        rusb::Error::Interrupted => io::ErrorKind::Interrupted,
        rusb::Error::NoMem => io::ErrorKind::OutOfMemory,
        rusb::Error::InvalidParam => io::ErrorKind::InvalidInput,
        rusb::Error::NotSupported => io::ErrorKind::Unsupported,
        rusb::Error::Overflow | rusb::Error::BadDescriptor => io::ErrorKind::InvalidData,
        rusb::Error::Io | rusb::Error::Other => io::ErrorKind::Other,
    }
}

/// A libusb error as an `std::io::Error` (the message stays libusb's).
fn to_io(e: rusb::Error) -> io::Error {
    io::Error::new(io_kind(e), e)
}

/// What went wrong in a transfer, beyond libusb's one-word name: the source of the
/// [`LinkError::Read`]/[`LinkError::Write`] a stall, an unplug or an oversized reply gives
/// (`io::Error::get_ref` and `downcast_ref` find it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TransferFault {
    #[error("the brick was unplugged or switched off (libusb: no such device)")]
    Unplugged,
    #[error(
        "endpoint {endpoint:#04x} stalled (libusb: pipe error): the brick refused the \
         transfer; if it keeps happening, unplug the brick and plug it in again"
    )]
    Stalled { endpoint: u8 },
    #[error(
        "the brick sent more than the {PACKET_LEN} bytes asked for (libusb: overflow): \
         no NXT reply is longer than one packet"
    )]
    Overflow,
}

/// A libusb error during a transfer as a [`LinkError`]: a time-out is
/// [`LinkError::Timeout`] (naming `timeout`); the rest is a read or a write failure whose
/// source has the closest `io` kind and, for an unplug (`NoDevice`), a stall (`Pipe`) or
/// an oversized reply (`Overflow`), a [`TransferFault`] that says what happened.
fn link_error(e: rusb::Error, path: PathBuf, timeout: Duration, reading: bool) -> LinkError {
    if e == rusb::Error::Timeout {
        return LinkError::Timeout {
            path,
            timeout_ms: u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX),
        };
    }
    let fault = match e {
        rusb::Error::NoDevice => Some(TransferFault::Unplugged),
        rusb::Error::Pipe => Some(TransferFault::Stalled {
            endpoint: if reading { ENDPOINT_IN } else { ENDPOINT_OUT },
        }),
        rusb::Error::Overflow => Some(TransferFault::Overflow),
        _ => None,
    };
    let source = match fault {
        Some(f) => io::Error::new(io_kind(e), f),
        None => to_io(e),
    };
    if reading {
        LinkError::Read { path, source }
    } else {
        LinkError::Write { path, source }
    }
}

/// libusb waits for ever on a time-out of 0 ms: never pass less than 1 ms.
fn at_least_1ms(timeout: Duration) -> Duration {
    timeout.max(Duration::from_millis(1))
}

/// A new private libusb context.
fn context() -> Result<rusb::Context, UsbError> {
    rusb::Context::new().map_err(|e| UsbError::Unavailable(e.to_string()))
}

/// The NXTs `ctx` sees, with their bus and address, in bus order.
fn nxt_devices(
    ctx: &rusb::Context,
) -> Result<Vec<(rusb::Device<rusb::Context>, u8, u8)>, UsbError> {
    let list = ctx.devices().map_err(|source| UsbError::Usb {
        what: "listing the USB devices",
        source,
    })?;
    let mut found: Vec<_> = list
        .iter()
        .filter(|d| {
            // A device whose descriptor cannot be read is not one we know.
            d.device_descriptor()
                .is_ok_and(|desc| desc.vendor_id() == VENDOR_ID && desc.product_id() == PRODUCT_ID)
        })
        .map(|d| {
            let (bus, address) = (d.bus_number(), d.address());
            (d, bus, address)
        })
        .collect();
    found.sort_by_key(|&(_, bus, address)| (bus, address));
    Ok(found)
}

/// The two bulk endpoints of a brick, as libusb gives them: what [`UsbTransport`] needs
/// of a device. The real one is a libusb handle with interface 0 claimed (released when it
/// is dropped); [`super::usb_fake::FakeUsbNxt`] is a test double.
pub trait BulkEndpoints: Send {
    /// Write `data` to `endpoint` in one bulk transfer, waiting at most `timeout`
    /// (libusb: 0 means for ever); the number of bytes written.
    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error>;
    /// Read one bulk transfer of at most `buf.len()` bytes from `endpoint` into `buf`,
    /// waiting at most `timeout`; the number of bytes read.
    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error>;
    /// A short name for messages, e.g. "usb bus 1 dev 5".
    fn describe(&self) -> String;
}

/// A brick's libusb handle with interface 0 claimed; the interface is released on drop.
struct ClaimedNxt {
    handle: rusb::DeviceHandle<rusb::Context>,
    bus: u8,
    address: u8,
}

impl BulkEndpoints for ClaimedNxt {
    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error> {
        self.handle.write_bulk(endpoint, data, timeout)
    }

    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error> {
        self.handle.read_bulk(endpoint, buf, timeout)
    }

    fn describe(&self) -> String {
        format!("usb bus {} dev {}", self.bus, self.address)
    }
}

impl Drop for ClaimedNxt {
    fn drop(&mut self) {
        // The brick may be gone already: nothing to do about an error here.
        let _ = self.handle.release_interface(INTERFACE);
    }
}

/// A brick on USB: telegrams as bulk transfers on its [`BulkEndpoints`] (a real brick,
/// opened and with its interface claimed, or a test double).
pub struct UsbTransport {
    endpoints: Box<dyn BulkEndpoints>,
    bus: u8,
    address: u8,
    timeout: Duration,
}

impl std::fmt::Debug for UsbTransport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UsbTransport")
            .field("endpoints", &self.endpoints.describe())
            .field("bus", &self.bus)
            .field("address", &self.address)
            .field("timeout", &self.timeout)
            .finish()
    }
}

impl UsbTransport {
    /// A transport on any bulk endpoints (a test double, or a device opened elsewhere),
    /// with the default time-out [`TIMEOUT`]. Its [`UsbTransport::bus`] and
    /// [`UsbTransport::address`] are 0 (no bus: real USB numbers both from 1).
    pub fn with_endpoints(endpoints: impl BulkEndpoints + 'static) -> UsbTransport {
        UsbTransport {
            endpoints: Box::new(endpoints),
            bus: 0,
            address: 0,
            timeout: TIMEOUT,
        }
    }

    /// Every NXT on the bus, opened (reset, configuration 1, claim interface 0), in bus
    /// order. Bricks that cannot be opened are left out as long as one can; when none
    /// can, the first brick's error is returned ([`UsbError::NotFound`] when there is
    /// none at all). [`UsbTransport::open_each`] tells every brick's outcome.
    pub fn open_all() -> Result<Vec<UsbTransport>, UsbError> {
        let mut opened = Vec::new();
        let mut first_error = None;
        for r in UsbTransport::open_each()? {
            match r {
                Ok(t) => opened.push(t),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match first_error {
            Some(e) if opened.is_empty() => Err(e),
            _ => Ok(opened),
        }
    }

    /// The first NXT found (in bus order) that can be opened.
    pub fn open_first() -> Result<UsbTransport, UsbError> {
        let mut first_error = None;
        for r in open_devices(true)? {
            match r {
                Ok(t) => return Ok(t),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        Err(first_error.unwrap_or(UsbError::NotFound))
    }

    /// Every NXT on the bus, in bus order, each opened or with the reason it could not
    /// be (permission denied, busy, ...). The whole fails only when libusb cannot start
    /// or list the devices, or no NXT is plugged in ([`UsbError::NotFound`]).
    pub fn open_each() -> Result<Vec<Result<UsbTransport, UsbError>>, UsbError> {
        open_devices(false)
    }

    /// The bus number (0 for [`UsbTransport::with_endpoints`]).
    pub fn bus(&self) -> u8 {
        self.bus
    }

    /// The device address on the bus (0 for [`UsbTransport::with_endpoints`]).
    pub fn address(&self) -> u8 {
        self.address
    }

    /// Set the transfer time-out (default [`TIMEOUT`]); `recv` uses the one it is given.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }
}

/// Open the NXTs in bus order, each with its outcome; with `first_only`, stop at the
/// first one that opens (the others are not touched).
fn open_devices(first_only: bool) -> Result<Vec<Result<UsbTransport, UsbError>>, UsbError> {
    let ctx = context()?;
    let devices = nxt_devices(&ctx)?;
    if devices.is_empty() {
        return Err(UsbError::NotFound);
    }
    let mut results = Vec::with_capacity(devices.len());
    let mut reenumerated = false;
    for (device, bus, address) in &devices {
        if first_only && results.iter().any(Result::is_ok) {
            return Ok(results);
        }
        match open_device(device, *bus, *address, true) {
            // The reset made the brick re-enumerate: it comes back at a new address.
            Err(UsbError::Usb {
                source: rusb::Error::NotFound,
                what: WHAT_RESET,
            }) => reenumerated = true,
            r => results.push(r),
        }
    }
    if reenumerated && !(first_only && results.iter().any(Result::is_ok)) {
        std::thread::sleep(REENUMERATE_WAIT);
        let known: Vec<(u8, u8)> = devices.iter().map(|&(_, b, a)| (b, a)).collect();
        for (device, bus, address) in nxt_devices(&ctx)? {
            if !known.contains(&(bus, address)) {
                results.push(open_device(&device, bus, address, false));
                if first_only && results.iter().any(Result::is_ok) {
                    break;
                }
            }
        }
        results.sort_by_key(|r| match r {
            Ok(t) => (t.bus, t.address),
            Err(UsbError::PermissionDenied { bus, address } | UsbError::Busy { bus, address }) => {
                (*bus, *address)
            }
            Err(_) => (u8::MAX, u8::MAX),
        });
        if results.is_empty() {
            return Err(UsbError::Usb {
                what: "the NXT did not come back after its reset",
                source: rusb::Error::NotFound,
            });
        }
    }
    Ok(results)
}

const WHAT_RESET: &str = "resetting the NXT";

/// Open one brick: reset it (when `reset`), select configuration 1, claim interface 0.
fn open_device(
    device: &rusb::Device<rusb::Context>,
    bus: u8,
    address: u8,
    reset: bool,
) -> Result<UsbTransport, UsbError> {
    let handle = device
        .open()
        .map_err(|e| classify(e, "opening the NXT", bus, address))?;
    if reset {
        handle
            .reset()
            .map_err(|e| classify(e, WHAT_RESET, bus, address))?;
    }
    // The NXT's interface has no kernel driver on Linux; where one is bound, let libusb
    // detach it (not every platform can: then there is nothing to detach either).
    let _ = handle.set_auto_detach_kernel_driver(true);
    handle
        .set_active_configuration(CONFIGURATION)
        .map_err(|e| classify(e, "selecting configuration 1", bus, address))?;
    handle
        .claim_interface(INTERFACE)
        .map_err(|e| classify(e, "claiming interface 0", bus, address))?;
    Ok(UsbTransport {
        endpoints: Box::new(ClaimedNxt {
            handle,
            bus,
            address,
        }),
        bus,
        address,
        timeout: TIMEOUT,
    })
}

impl Transport for UsbTransport {
    fn name(&self) -> String {
        self.endpoints.describe()
    }

    fn send(&mut self, telegram: &[u8]) -> Result<(), LinkError> {
        if telegram.len() > PACKET_LEN {
            return Err(LinkError::Write {
                path: PathBuf::from(self.name()),
                source: io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!(
                        "a telegram of {} bytes does not fit in one {PACKET_LEN}-byte USB packet",
                        telegram.len()
                    ),
                ),
            });
        }
        let timeout = at_least_1ms(self.timeout);
        let written = self
            .endpoints
            .write_bulk(ENDPOINT_OUT, telegram, timeout)
            .map_err(|e| link_error(e, PathBuf::from(self.name()), timeout, false))?;
        if written != telegram.len() {
            return Err(LinkError::Write {
                path: PathBuf::from(self.name()),
                source: io::Error::new(
                    io::ErrorKind::WriteZero,
                    format!("short write: {written} of {} bytes", telegram.len()),
                ),
            });
        }
        Ok(())
    }

    fn recv(&mut self, timeout: Duration) -> Result<Vec<u8>, LinkError> {
        let timeout = at_least_1ms(timeout);
        let mut buf = vec![0u8; PACKET_LEN];
        let n = self
            .endpoints
            .read_bulk(ENDPOINT_IN, &mut buf, timeout)
            .map_err(|e| link_error(e, PathBuf::from(self.name()), timeout, true))?;
        buf.truncate(n);
        Ok(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: &str = include_str!("../../../contrib/60-nxtscope.rules");

    #[test]
    fn classify_maps_access_busy_and_the_rest() {
        assert!(matches!(
            classify(rusb::Error::Access, "opening the NXT", 1, 5),
            UsbError::PermissionDenied { bus: 1, address: 5 }
        ));
        assert!(matches!(
            classify(rusb::Error::Busy, "claiming interface 0", 2, 7),
            UsbError::Busy { bus: 2, address: 7 }
        ));
        assert!(matches!(
            classify(rusb::Error::NoDevice, "opening the NXT", 1, 5),
            UsbError::Usb {
                what: "opening the NXT",
                source: rusb::Error::NoDevice
            }
        ));
        assert!(matches!(
            classify(rusb::Error::Io, "claiming interface 0", 1, 5),
            UsbError::Usb {
                source: rusb::Error::Io,
                ..
            }
        ));
    }

    #[test]
    fn permission_denied_says_why_sudo_works_and_how_to_install_the_rule() {
        let msg = classify(rusb::Error::Access, "opening the NXT", 3, 12).to_string();
        assert!(msg.contains("bus 3 device 12"), "{msg}");
        assert!(msg.contains("60-nxtscope.rules"), "{msg}");
        assert!(msg.contains(UDEV_RULE_FILE), "{msg}");
        assert!(msg.contains("/etc/udev/rules.d/"), "{msg}");
        assert!(msg.contains("udevadm control --reload"), "{msg}");
        assert!(msg.contains("udevadm trigger"), "{msg}");
        assert!(msg.contains("sudo"), "{msg}");
        assert!(msg.contains("re-plug"), "{msg}");
    }

    #[test]
    fn other_messages_are_clear() {
        let busy = UsbError::Busy { bus: 1, address: 4 }.to_string();
        assert!(busy.contains("bus 1 device 4 is busy"), "{busy}");
        assert!(busy.contains("nxt-python"), "{busy}");
        let nf = UsbError::NotFound.to_string();
        assert!(nf.contains("vendor 0694, product 0002"), "{nf}");
        assert!(nf.contains("switched on"), "{nf}");
        assert!(
            nf.contains("sudo") && nf.contains("60-nxtscope.rules"),
            "{nf}"
        );
        let un = UsbError::Unavailable("Other error".into()).to_string();
        assert!(un.starts_with("libusb unavailable: Other error"), "{un}");
        assert!(un.contains("/dev/bus/usb"), "{un}");
        let usb = classify(rusb::Error::Pipe, "selecting configuration 1", 1, 1).to_string();
        assert!(usb.contains("selecting configuration 1"), "{usb}");
        assert!(usb.contains("Pipe error"), "{usb}");
    }

    #[test]
    fn transfer_errors_map_to_link_errors() {
        let p = || PathBuf::from("usb bus 1 dev 5");
        let t = Duration::from_millis(1000);
        assert!(matches!(
            link_error(rusb::Error::Timeout, p(), t, true),
            LinkError::Timeout {
                timeout_ms: 1000,
                ..
            }
        ));
        assert!(matches!(
            link_error(rusb::Error::Timeout, p(), t, false),
            LinkError::Timeout { .. }
        ));
        // An unplug, a stall and an oversized reply say what happened, as a typed source.
        let fault = |e: &LinkError| match e {
            LinkError::Read { source, .. } | LinkError::Write { source, .. } => source
                .get_ref()
                .and_then(|s| s.downcast_ref::<TransferFault>())
                .copied(),
            _ => None,
        };
        for reading in [true, false] {
            let e = link_error(rusb::Error::NoDevice, p(), t, reading);
            assert_eq!(fault(&e), Some(TransferFault::Unplugged), "{e:?}");
            assert!(e.to_string().contains("the brick was unplugged"), "{e}");
        }
        match link_error(rusb::Error::Pipe, p(), t, true) {
            LinkError::Read { path, source } => {
                assert_eq!(path, p());
                assert_eq!(source.kind(), io::ErrorKind::BrokenPipe);
            }
            other => panic!("{other:?}"),
        }
        let stall = link_error(rusb::Error::Pipe, p(), t, false);
        assert_eq!(
            fault(&stall),
            Some(TransferFault::Stalled { endpoint: 0x01 }),
            "{stall:?}"
        );
        assert!(
            stall.to_string().contains("endpoint 0x01 stalled"),
            "{stall}"
        );
        let over = link_error(rusb::Error::Overflow, p(), t, true);
        assert_eq!(fault(&over), Some(TransferFault::Overflow), "{over:?}");
        assert!(fault(&link_error(rusb::Error::Io, p(), t, true)).is_none());
        match link_error(rusb::Error::Io, p(), t, false) {
            LinkError::Write { path, .. } => assert_eq!(path, p()),
            other => panic!("{other:?}"),
        }
        let msg = link_error(rusb::Error::Timeout, p(), t, true).to_string();
        assert!(
            msg.starts_with("usb bus 1 dev 5: no reply within 1000 ms"),
            "{msg}"
        );
    }

    #[test]
    fn a_zero_timeout_never_means_for_ever() {
        assert_eq!(at_least_1ms(Duration::ZERO), Duration::from_millis(1));
        assert_eq!(at_least_1ms(TIMEOUT), TIMEOUT);
    }

    #[test]
    fn the_udev_rule_matches_the_brick() {
        let rule: Vec<&str> = RULES
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .collect();
        assert_eq!(rule.len(), 1, "{rule:?}");
        let rule = rule[0];
        assert!(rule.contains(r#"SUBSYSTEM=="usb""#), "{rule}");
        assert!(
            rule.contains(&format!(r#"ATTR{{idVendor}}=="{VENDOR_ID:04x}""#)),
            "{rule}"
        );
        assert!(
            rule.contains(&format!(r#"ATTR{{idProduct}}=="{PRODUCT_ID:04x}""#)),
            "{rule}"
        );
        assert!(rule.contains(r#"MODE="0660""#), "{rule}");
        assert!(rule.contains(r#"GROUP="plugdev""#), "{rule}");
        assert!(rule.contains(r#"TAG+="uaccess""#), "{rule}");
        // The header says how to install it, as the error message does.
        assert!(RULES.contains("/etc/udev/rules.d/"));
        assert!(RULES.contains("udevadm control --reload"));
        assert!(UDEV_RULE_FILE.ends_with("60-nxtscope.rules"));
    }

    #[test]
    fn opening_without_a_brick_gives_a_typed_error() {
        // Whatever this machine has: no libusb (a container), no brick, or a real brick.
        match UsbTransport::open_first() {
            Ok(t) => assert!(t.name().starts_with("usb bus ")),
            Err(e) => {
                let msg = e.to_string();
                assert!(!msg.is_empty());
                assert!(
                    matches!(
                        e,
                        UsbError::Unavailable(_)
                            | UsbError::NotFound
                            | UsbError::PermissionDenied { .. }
                            | UsbError::Busy { .. }
                            | UsbError::Usb { .. }
                    ),
                    "{msg}"
                );
            }
        }
        match UsbTransport::open_all() {
            Ok(all) => assert!(all.iter().all(|t| t.name().starts_with("usb bus "))),
            Err(e) => assert!(!e.to_string().is_empty()),
        }
    }
}
