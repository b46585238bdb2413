//! A real NXT brick: the direct-command protocol codec ([`codec`], pure), the transports
//! ([`usb`]: libusb; [`serial`]: Bluetooth serial or a pseudo-terminal; [`usb_fake`]: a
//! fake NXT on USB for tests), the client and the [`Backend`] on top of any transport
//! ([`brick`]), the dead-man stop built on the tacho limit ([`deadman`]), `nxtscope
//! probe` ([`probe`]), the stock firmware's output module as a pure state machine
//! ([`firmware`]), and the virtual brick that speaks the protocol with that firmware and
//! the simulated motors behind it ([`emulate`]).
//!
//! [`Backend`]: crate::backend::Backend

pub mod brick;
pub mod codec;
pub mod deadman;
pub mod emulate;
pub mod firmware;
pub mod probe;
pub mod serial;
pub mod usb;
pub mod usb_fake;
