//! A test double: a fake NXT on USB. [`FakeUsbNxt`] implements [`BulkEndpoints`] with a
//! [`VirtualBrick`] behind it, so that [`UsbTransport`] (its framing and its error
//! mapping) and everything on top of it (the client, [`NxtBackend`], the engine) run
//! without a brick and without libusb:
//!
//! - a write to bulk OUT `0x01` is one telegram, handed as it is to
//!   [`VirtualBrick::handle`], whatever command it holds; the reply, if any, is queued;
//! - a read from bulk IN `0x82` returns the oldest queued reply. A reply longer than the
//!   reader's buffer is `rusb::Error::Overflow`, as libusb reports a device that sends
//!   more than was asked for (the reply is lost). With nothing queued the read waits up to
//!   its time-out and gives `rusb::Error::Timeout`;
//! - any other endpoint is `rusb::Error::InvalidParam` (rusb's own answer to an endpoint
//!   of the wrong direction). So is a time-out of 0, for which libusb would wait for ever
//!   (the fake fails instead of hanging a test), and a write of more than one 64-byte
//!   packet (no telegram is longer: the transport refuses one before it reaches USB).
//!
//! Fault switches ([`FakeFaults`]) make the brick stop answering, stall a transfer, be
//! unplugged or take a short write. Every transfer is recorded ([`FakeUsbNxt::transfers`]).
//! Clones of a [`FakeUsbNxt`] are the same device: give one to the transport and keep
//! another to look at the transfers, unplug the brick or read its motors.
//!
//! The [`EmulatorConfig`] link faults (latency, drop,
//! garbage, truncate) belong to the pseudo-terminal server and are not applied here.
//!
//! [`UsbTransport`]: super::usb::UsbTransport
//! [`NxtBackend`]: super::brick::NxtBackend

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use super::emulate::{EmulateError, EmulatorConfig, VirtualBrick};
use super::usb::{BulkEndpoints, ENDPOINT_IN, ENDPOINT_OUT, PACKET_LEN};

/// The most transfers [`FakeUsbNxt::transfers`] keeps (the oldest are forgotten).
pub const MAX_RECORDED: usize = 1 << 16;

/// What the fake brick does wrong, counted in transfers (writes and reads together, the
/// first being 1) or in telegrams (writes to `0x01` that reached the brick).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FakeFaults {
    /// Take every telegram after this many but answer none: reads then time out (a brick
    /// that hangs). `Some(0)`: no reply at all.
    pub timeout_after: Option<u64>,
    /// Transfer number N stalls: `rusb::Error::Pipe`, nothing written or read. Only that
    /// one: later transfers go through (as after the host cleared the halt).
    pub stall_at: Option<u64>,
    /// From transfer number N on the brick is gone: `rusb::Error::NoDevice`, for every
    /// transfer after it too (also [`FakeUsbNxt::unplug`]).
    pub unplug_at: Option<u64>,
    /// Transfer number N, if it is a write, writes only the first half of the telegram
    /// (which the brick then gets, as it would); a read there is not affected.
    pub short_write_at: Option<u64>,
}

/// One bulk transfer the host made, as the fake saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transfer {
    /// Its number, from 1, writes and reads together.
    pub number: u64,
    /// The endpoint asked for.
    pub endpoint: u8,
    /// A write: the bytes offered. A read: the bytes returned.
    pub data: Vec<u8>,
    /// A read: the size of the host's buffer. A write: the number of bytes offered.
    pub requested: usize,
    /// What the transfer returned.
    pub outcome: Result<usize, rusb::Error>,
}

impl Transfer {
    /// A write to the bulk OUT endpoint.
    pub fn is_out(&self) -> bool {
        self.endpoint == ENDPOINT_OUT
    }

    /// A read from the bulk IN endpoint.
    pub fn is_in(&self) -> bool {
        self.endpoint == ENDPOINT_IN
    }
}

/// A fake NXT on USB, served by a [`VirtualBrick`]: a test double (see the module's
/// documentation). Clones share the one device.
#[derive(Clone)]
pub struct FakeUsbNxt {
    shared: Arc<Shared>,
}

struct Shared {
    state: Mutex<State>,
    /// Signalled when a reply is queued or the brick is unplugged.
    changed: Condvar,
}

struct State {
    brick: VirtualBrick,
    faults: FakeFaults,
    transfers: u64,
    telegrams: u64,
    replies: VecDeque<Vec<u8>>,
    unplugged: bool,
    recorded: VecDeque<Transfer>,
}

impl State {
    fn record(
        &mut self,
        endpoint: u8,
        data: &[u8],
        requested: usize,
        outcome: Result<usize, rusb::Error>,
    ) {
        if self.recorded.len() >= MAX_RECORDED {
            self.recorded.pop_front();
        }
        self.recorded.push_back(Transfer {
            number: self.transfers,
            endpoint,
            data: data.to_vec(),
            requested,
            outcome,
        });
    }

    /// Count a transfer and say whether it fails before touching any data: unplugged,
    /// a wrong endpoint, a time-out of 0, a stall.
    fn begin(&mut self, endpoint: u8, wanted: u8, timeout: Duration) -> Result<(), rusb::Error> {
        self.transfers += 1;
        if self.faults.unplug_at.is_some_and(|n| self.transfers >= n) {
            self.unplugged = true;
        }
        if self.unplugged {
            return Err(rusb::Error::NoDevice);
        }
        if endpoint != wanted || timeout.is_zero() {
            return Err(rusb::Error::InvalidParam);
        }
        if self.faults.stall_at == Some(self.transfers) {
            return Err(rusb::Error::Pipe);
        }
        Ok(())
    }
}

impl std::fmt::Debug for FakeUsbNxt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.lock();
        f.debug_struct("FakeUsbNxt")
            .field("faults", &s.faults)
            .field("transfers", &s.transfers)
            .field("telegrams", &s.telegrams)
            .field("queued_replies", &s.replies.len())
            .field("unplugged", &s.unplugged)
            .finish()
    }
}

impl FakeUsbNxt {
    /// A fake brick on USB with `brick` behind it and no faults.
    pub fn new(brick: VirtualBrick) -> FakeUsbNxt {
        FakeUsbNxt::with_faults(brick, FakeFaults::default())
    }

    /// A fake brick on USB with `brick` behind it and `faults`.
    pub fn with_faults(brick: VirtualBrick, faults: FakeFaults) -> FakeUsbNxt {
        FakeUsbNxt {
            shared: Arc::new(Shared {
                state: Mutex::new(State {
                    brick,
                    faults,
                    transfers: 0,
                    telegrams: 0,
                    replies: VecDeque::new(),
                    unplugged: false,
                    recorded: VecDeque::new(),
                }),
                changed: Condvar::new(),
            }),
        }
    }

    /// A fake brick on USB with a new [`VirtualBrick`] of `config` behind it (its clock
    /// starts now) and `faults`.
    pub fn open(config: EmulatorConfig, faults: FakeFaults) -> Result<FakeUsbNxt, EmulateError> {
        Ok(FakeUsbNxt::with_faults(VirtualBrick::new(config)?, faults))
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A test that panicked while holding the lock must not hide its own failure.
        self.shared
            .state
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Every transfer so far (the latest [`MAX_RECORDED`]), oldest first.
    pub fn transfers(&self) -> Vec<Transfer> {
        self.lock().recorded.iter().cloned().collect()
    }

    /// How many telegrams reached the brick.
    pub fn telegrams(&self) -> u64 {
        self.lock().telegrams
    }

    /// The fault switches now.
    pub fn faults(&self) -> FakeFaults {
        self.lock().faults
    }

    /// Change the fault switches (transfer and telegram numbers count from the start).
    pub fn set_faults(&self, faults: FakeFaults) {
        self.lock().faults = faults;
    }

    /// Pull the plug: every transfer from now on, and a read waiting now, gives
    /// `rusb::Error::NoDevice`.
    pub fn unplug(&self) {
        self.lock().unplugged = true;
        self.shared.changed.notify_all();
    }

    /// Whether the brick has been unplugged.
    pub fn is_unplugged(&self) -> bool {
        self.lock().unplugged
    }

    /// Queue `reply` as if the brick had sent it (e.g. one longer than a packet, which the
    /// virtual brick never sends).
    pub fn push_reply(&self, reply: Vec<u8>) {
        self.lock().replies.push_back(reply);
        self.shared.changed.notify_all();
    }

    /// Look at or change the virtual brick (its simulated motors), under the device's lock.
    pub fn with_brick<R>(&self, f: impl FnOnce(&mut VirtualBrick) -> R) -> R {
        f(&mut self.lock().brick)
    }
}

impl BulkEndpoints for FakeUsbNxt {
    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error> {
        let mut s = self.lock();
        let outcome = s.begin(endpoint, ENDPOINT_OUT, timeout).and_then(|()| {
            if data.len() > PACKET_LEN {
                return Err(rusb::Error::InvalidParam);
            }
            let written = if s.faults.short_write_at == Some(s.transfers) {
                data.len() / 2
            } else {
                data.len()
            };
            s.telegrams += 1;
            let answers = s.faults.timeout_after.is_none_or(|n| s.telegrams <= n);
            // The brick gets what was written, whatever command it is.
            if let Some(reply) = s.brick.handle(&data[..written])
                && answers
            {
                s.replies.push_back(reply);
            }
            Ok(written)
        });
        s.record(endpoint, data, data.len(), outcome);
        drop(s);
        self.shared.changed.notify_all();
        outcome
    }

    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, rusb::Error> {
        let mut s = self.lock();
        let result = s.begin(endpoint, ENDPOINT_IN, timeout);
        let outcome = match result {
            Err(e) => Err(e),
            Ok(()) => {
                let deadline = Instant::now() + timeout;
                loop {
                    if s.unplugged {
                        break Err(rusb::Error::NoDevice);
                    }
                    if let Some(reply) = s.replies.pop_front() {
                        if reply.len() > buf.len() {
                            // libusb: the device sent more than the buffer holds.
                            break Err(rusb::Error::Overflow);
                        }
                        buf[..reply.len()].copy_from_slice(&reply);
                        break Ok(reply.len());
                    }
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        break Err(rusb::Error::Timeout);
                    }
                    s = self
                        .shared
                        .changed
                        .wait_timeout(s, left)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0;
                }
            }
        };
        let n = outcome.unwrap_or(0);
        s.record(endpoint, &buf[..n], buf.len(), outcome);
        outcome
    }

    fn describe(&self) -> String {
        "usb fake NXT".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEEPALIVE: [u8; 2] = [0x00, 0x0D];
    const T: Duration = Duration::from_millis(100);

    fn fake(faults: FakeFaults) -> FakeUsbNxt {
        FakeUsbNxt::open(EmulatorConfig::default(), faults).unwrap()
    }

    #[test]
    fn a_telegram_in_gives_its_reply_out() {
        let mut f = fake(FakeFaults::default());
        assert_eq!(f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T), Ok(2));
        let mut buf = [0u8; 64];
        let n = f.read_bulk(ENDPOINT_IN, &mut buf, T).unwrap();
        // KEEPALIVE's reply: type, opcode, status, sleep time-out u32.
        assert_eq!(n, 7);
        assert_eq!(&buf[..3], &[0x02, 0x0D, 0x00]);
        assert_eq!(f.telegrams(), 1);
        let log = f.transfers();
        assert_eq!(log.len(), 2);
        assert!(log[0].is_out() && log[0].data == KEEPALIVE && log[0].outcome == Ok(2));
        assert!(log[1].is_in() && log[1].requested == 64 && log[1].outcome == Ok(7));
        assert_eq!(log[1].data, buf[..7].to_vec());
    }

    #[test]
    fn a_no_reply_telegram_queues_nothing_and_a_read_times_out() {
        let mut f = fake(FakeFaults::default());
        // KEEPALIVE without a reply.
        assert_eq!(f.write_bulk(ENDPOINT_OUT, &[0x80, 0x0D], T), Ok(2));
        let mut buf = [0u8; 64];
        let start = Instant::now();
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::Timeout)
        );
        assert!(start.elapsed() >= T, "{:?}", start.elapsed());
    }

    #[test]
    fn wrong_endpoints_and_a_zero_timeout_are_invalid() {
        let mut f = fake(FakeFaults::default());
        let mut buf = [0u8; 64];
        assert_eq!(
            f.write_bulk(ENDPOINT_IN, &KEEPALIVE, T),
            Err(rusb::Error::InvalidParam)
        );
        assert_eq!(
            f.read_bulk(ENDPOINT_OUT, &mut buf, T),
            Err(rusb::Error::InvalidParam)
        );
        assert_eq!(
            f.write_bulk(0x02, &KEEPALIVE, T),
            Err(rusb::Error::InvalidParam)
        );
        assert_eq!(
            f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, Duration::ZERO),
            Err(rusb::Error::InvalidParam)
        );
        assert_eq!(
            f.write_bulk(ENDPOINT_OUT, &[0x80; 65], T),
            Err(rusb::Error::InvalidParam)
        );
        assert_eq!(f.telegrams(), 0);
    }

    #[test]
    fn a_reply_longer_than_the_buffer_overflows() {
        let mut f = fake(FakeFaults::default());
        f.push_reply(vec![0x02; 65]);
        let mut buf = [0u8; 64];
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::Overflow)
        );
        // The reply is lost, as on the wire.
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::Timeout)
        );
    }

    #[test]
    fn the_fault_switches() {
        let mut buf = [0u8; 64];
        let mut f = fake(FakeFaults {
            timeout_after: Some(1),
            ..FakeFaults::default()
        });
        f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T).unwrap();
        assert!(f.read_bulk(ENDPOINT_IN, &mut buf, T).is_ok());
        f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T).unwrap();
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::Timeout)
        );
        assert_eq!(f.telegrams(), 2);

        let mut f = fake(FakeFaults {
            stall_at: Some(2),
            ..FakeFaults::default()
        });
        f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T).unwrap();
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::Pipe)
        );
        // Only that transfer: the reply is still there.
        assert_eq!(f.read_bulk(ENDPOINT_IN, &mut buf, T), Ok(7));

        let mut f = fake(FakeFaults {
            unplug_at: Some(2),
            ..FakeFaults::default()
        });
        f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T).unwrap();
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, T),
            Err(rusb::Error::NoDevice)
        );
        assert_eq!(
            f.write_bulk(ENDPOINT_OUT, &KEEPALIVE, T),
            Err(rusb::Error::NoDevice)
        );
        assert!(f.is_unplugged());

        let mut f = fake(FakeFaults {
            short_write_at: Some(1),
            ..FakeFaults::default()
        });
        assert_eq!(
            f.write_bulk(ENDPOINT_OUT, &[0x80, 0x03, 1, 2, 3, 4], T),
            Ok(3)
        );
    }

    #[test]
    fn an_unplug_ends_a_waiting_read() {
        let mut f = fake(FakeFaults::default());
        let other = f.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            other.unplug();
        });
        let mut buf = [0u8; 64];
        let start = Instant::now();
        assert_eq!(
            f.read_bulk(ENDPOINT_IN, &mut buf, Duration::from_secs(5)),
            Err(rusb::Error::NoDevice)
        );
        assert!(start.elapsed() < Duration::from_secs(4));
        t.join().unwrap();
    }
}
